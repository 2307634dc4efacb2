//! What every step reports besides the observation: a fixed schema, so that
//! a batch can lay it out as flat f64 columns.

use serde::{Deserialize, Serialize};

use super::reward::RewardTerms;
use crate::vehicle::measure::{Measurements, UPPER_SPANS};

/// The info of one step (or reset), in SI units.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepInfo {
    /// The reward's terms (zero on a reset).
    pub reward_terms: RewardTerms,
    /// L − L0 per side (m).
    pub envelope_error: [f64; 2],
    /// θref per side (rad; NaN where no angle restores L0).
    pub theta_ref: [f64; 2],
    /// θ, the idler-arm angle, per side (rad).
    pub idler_angle: [f64; 2],
    /// Upper-span tensions per side, sprocket → idler (N).
    pub span_tensions: [[f64; UPPER_SPANS]; 2],
    /// Lower-run tension per side (N).
    pub lower_tension: [f64; 2],
    /// Spool displacement acting per side (m).
    pub spool: [f64; 2],
    /// p_L per side (Pa).
    pub load_pressure: [f64; 2],
    /// Road wheels out of contact with the track, per side.
    pub wheels_off: [u32; 2],
    /// Pins riding on sprocket tooth tips (tooth disengagement), per side.
    pub pins_on_tips: [u32; 2],
    /// A track derailed (see [`crate::vehicle::measure::SideMeasurements::derailed`]).
    pub derailed: bool,
    /// The state became non-finite; the episode is terminated and the state
    /// is the last finite one.
    pub non_finite: bool,
    /// Observation features that could not be measured (NaN) and read 0.
    pub invalid_features: u32,
    /// Simulated time in the episode (s).
    pub time: f64,
    /// Agent steps taken in the episode.
    pub episode_step: u64,
    /// Hull centre-of-mass x (m).
    pub x: f64,
    /// Hull forward speed (m/s).
    pub speed: f64,
    /// Heave from design height (m).
    pub heave: f64,
    /// Vertical acceleration of the hull's centre of mass (m/s²).
    pub vertical_acceleration: f64,
}

/// Columns of the flat info layout: (name, unit), in [`StepInfo::write`]
/// order.
pub fn info_columns() -> Vec<(String, &'static str)> {
    let mut c: Vec<(String, &'static str)> = RewardTerms::NAMES
        .iter()
        .map(|n| (format!("reward_{n}"), "1"))
        .collect();
    let sides = ["left", "right"];
    let per_side = |c: &mut Vec<(String, &'static str)>, name: &str, unit: &'static str| {
        for s in sides {
            c.push((format!("{name}_{s}"), unit));
        }
    };
    per_side(&mut c, "envelope_error", "m");
    per_side(&mut c, "theta_ref", "rad");
    per_side(&mut c, "idler_angle", "rad");
    for s in sides {
        for span in super::observation::SPAN_NAMES {
            c.push((format!("span_tension_{s}_{span}"), "N"));
        }
    }
    per_side(&mut c, "lower_tension", "N");
    per_side(&mut c, "spool", "m");
    per_side(&mut c, "load_pressure", "Pa");
    per_side(&mut c, "wheels_off", "1");
    per_side(&mut c, "pins_on_tips", "1");
    for (name, unit) in [
        ("derailed", "bool"),
        ("non_finite", "bool"),
        ("invalid_features", "1"),
        ("time", "s"),
        ("episode_step", "1"),
        ("x", "m"),
        ("speed", "m/s"),
        ("heave", "m"),
        ("vertical_acceleration", "m/s^2"),
    ] {
        c.push((name.into(), unit));
    }
    c
}

/// Number of info columns.
pub const INFO_LEN: usize = RewardTerms::NAMES.len() + 2 * 3 + 2 * UPPER_SPANS + 2 * 5 + 9;

impl StepInfo {
    /// The info for measurements `m`.
    pub fn from_measurements(m: &Measurements) -> Self {
        let [l, r] = &m.sides;
        let pair = |f: fn(&crate::vehicle::measure::SideMeasurements) -> f64| [f(l), f(r)];
        let count = |s: &crate::vehicle::measure::SideMeasurements| {
            s.wheel_contact.iter().filter(|c| !**c).count() as u32
        };
        Self {
            envelope_error: pair(|s| s.envelope_error),
            theta_ref: pair(|s| s.theta_ref),
            idler_angle: pair(|s| s.idler_angle),
            span_tensions: [l.span_tensions, r.span_tensions],
            lower_tension: pair(|s| s.lower_tension),
            spool: pair(|s| s.spool),
            load_pressure: pair(|s| s.load_pressure),
            wheels_off: [count(l), count(r)],
            pins_on_tips: [l.pins_on_tips as u32, r.pins_on_tips as u32],
            derailed: l.derailed || r.derailed,
            x: m.x,
            speed: m.speed,
            heave: m.heave,
            vertical_acceleration: m.vertical_acceleration,
            ..Self::default()
        }
    }

    /// Writes the info as [`INFO_LEN`] numbers in [`info_columns`] order
    /// (flags as 0 or 1).
    pub fn write(&self, out: &mut [f64]) {
        assert_eq!(out.len(), INFO_LEN, "info row length");
        let mut v = Vec::with_capacity(INFO_LEN);
        v.extend(self.reward_terms.values());
        v.extend(self.envelope_error);
        v.extend(self.theta_ref);
        v.extend(self.idler_angle);
        v.extend(self.span_tensions[0]);
        v.extend(self.span_tensions[1]);
        v.extend(self.lower_tension);
        v.extend(self.spool);
        v.extend(self.load_pressure);
        v.extend(self.wheels_off.map(f64::from));
        v.extend(self.pins_on_tips.map(f64::from));
        v.extend([
            f64::from(u8::from(self.derailed)),
            f64::from(u8::from(self.non_finite)),
            f64::from(self.invalid_features),
            self.time,
            self.episode_step as f64,
            self.x,
            self.speed,
            self.heave,
            self.vertical_acceleration,
        ]);
        out.copy_from_slice(&v);
    }
}
