//! The env's configuration: one serde tree, loadable from TOML or JSON, whose
//! every field has a default, so a file names only what it changes.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::{self, ParamError};
use crate::params::{LoadError, VehicleParams};
use crate::scenario::{ScenarioSpec, range};

pub use crate::scenario::{MAX_BUMP_BASE, MAX_BUMPS, TrainMix};

/// How the agent's action `[left, right]` ∈ [−1, 1]² drives the tensioners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    /// The spool command: a · `hydraulics.spool_max` (m).
    Valve,
    /// The idler-arm angle reference θ0 + a · `tensioner.travel` (rad),
    /// tracked by a servo PID at the physics rate. The default.
    #[default]
    Setpoint,
    /// A spool offset a · `residual_scale` · `hydraulics.spool_max` (m)
    /// added to the paper's envelope PID's command.
    Residual,
}

impl fmt::Display for ActionMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ActionMode::Valve => "valve",
            ActionMode::Setpoint => "setpoint",
            ActionMode::Residual => "residual",
        })
    }
}

/// Optional observation extras and noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationConfig {
    /// Append a road preview: per side, the road height ahead of the front
    /// road wheel relative to the height under it.
    pub road_preview: bool,
    /// Preview samples per side.
    pub preview_points: usize,
    /// Distance between preview samples (m); the first is this far ahead.
    pub preview_spacing: f64,
    /// Standard deviation of Gaussian noise added to every normalised
    /// feature (dimensionless, in the features' normalised units); 0 is off.
    pub noise_std: f64,
    /// Append the privileged features (randomised parameters and hidden
    /// state) for asymmetric critics.
    pub privileged: bool,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            road_preview: false,
            preview_points: 8,
            preview_spacing: 0.25,
            noise_std: 0.0,
            privileged: false,
        }
    }
}

/// Reward weights and scales; see [`crate::env::Env`]'s "Rewards".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Weight of the envelope term (per side, per squared normalised error).
    pub envelope_weight: f64,
    /// Envelope error that costs one unit (m).
    pub envelope_scale: f64,
    /// Weight of the tension-band term.
    pub tension_weight: f64,
    /// The band [low, high] the upper-span tensions should stay in (N).
    pub tension_band: [f64; 2],
    /// Tension excess outside the band that costs one unit (N).
    pub tension_scale: f64,
    /// Weight of the valve-effort term (per side, per (spool / spool_max)²).
    pub effort_weight: f64,
    /// Weight of the valve-rate term (per side, per (Δspool / spool_max)²
    /// between agent steps).
    pub effort_rate_weight: f64,
    /// Penalty on the step a track derails.
    pub derailment_penalty: f64,
    /// Weight of the peak-tension term (per side, per squared excess of the
    /// highest upper-span tension over `peak_threshold`, in tension_scale
    /// units). 0 (off) by default.
    pub peak_weight: f64,
    /// Upper-span tension above which the peak-tension term counts (N).
    pub peak_threshold: f64,
    /// Weight of the wheel-lift term (per road wheel out of contact with the
    /// track, per agent step). 0 (off) by default.
    pub wheel_lift_weight: f64,
    /// Weight of the ride term (per squared normalised vertical acceleration
    /// of the hull's centre of mass). 0 (off) by default.
    pub ride_weight: f64,
    /// Vertical acceleration that costs one unit in the ride term (m/s²).
    pub ride_scale: f64,
    /// What the ride term reads; [`RideSignal::Sample`] (today's) by
    /// default.
    pub ride_signal: RideSignal,
}

/// The hull vertical acceleration a_z that the ride term penalises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RideSignal {
    /// |a_z| of the centre of mass at the end of the agent step (m/s²),
    /// unweighted: one sample per control period, so content above half
    /// the control rate folds down.
    Sample,
    /// The RMS over the agent step of the ISO 2631-1 W_k-weighted a_z,
    /// from every physics step (m/s², [`crate::ride`]): what the
    /// `ride_wk_rms_m_s2` metric averages, free of aliasing. The default
    /// from model version 3.
    #[default]
    Weighted,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            envelope_weight: 1.0,
            envelope_scale: 0.01,
            tension_weight: 0.1,
            tension_band: [10e3, 80e3],
            tension_scale: 10e3,
            effort_weight: 0.01,
            effort_rate_weight: 0.01,
            derailment_penalty: 100.0,
            peak_weight: 0.0,
            peak_threshold: 50e3,
            wheel_lift_weight: 0.0,
            ride_weight: 0.0,
            ride_scale: 1.0,
            ride_signal: RideSignal::Sample,
        }
    }
}

/// Domain randomisation: every reset draws each factor uniformly from its
/// range `[low, high]` and multiplies the parameter by it. `[1, 1]` (the
/// default) leaves it alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Randomisation {
    /// Factor on Kq, `hydraulics.flow_gain` (with the orifice model, on its
    /// area gradient).
    pub flow_gain: [f64; 2],
    /// Factor on Kc, `hydraulics.flow_pressure_coeff` (the `paper` model
    /// only).
    pub flow_pressure_coeff: [f64; 2],
    /// Factor on Ctc, `hydraulics.leakage_coeff` (with the orifice model, on
    /// its own leakage coefficient).
    pub leakage_coeff: [f64; 2],
    /// Factor on βe, `hydraulics.bulk_modulus`.
    pub bulk_modulus: [f64; 2],
    /// Factor on the hull mass (and its pitch and roll inertia).
    pub hull_mass: [f64; 2],
    /// Factor on the bushings' radial stiffness.
    pub bushing_stiffness: [f64; 2],
    /// Track wear: extra chain length at rest (m), drawn uniformly; it
    /// lowers the running offset e by slack / 2π, which lengthens the chain
    /// relative to its pin loop by `slack`. Limited to [0, 0.03] m: about
    /// 0.05 m of slack takes all of the 30 kN pretension off.
    pub slack: [f64; 2],
}

impl Default for Randomisation {
    fn default() -> Self {
        Self {
            flow_gain: [1.0; 2],
            flow_pressure_coeff: [1.0; 2],
            leakage_coeff: [1.0; 2],
            bulk_modulus: [1.0; 2],
            hull_mass: [1.0; 2],
            bushing_stiffness: [1.0; 2],
            slack: [0.0; 2],
        }
    }
}

/// Most track-wear slack the randomisation may draw (m).
pub const MAX_SLACK: f64 = 0.03;

impl Randomisation {
    /// The factor ranges with their field names, in draw order.
    pub fn factors(&self) -> [(&'static str, [f64; 2]); 6] {
        [
            ("flow_gain", self.flow_gain),
            ("flow_pressure_coeff", self.flow_pressure_coeff),
            ("leakage_coeff", self.leakage_coeff),
            ("bulk_modulus", self.bulk_modulus),
            ("hull_mass", self.hull_mass),
            ("bushing_stiffness", self.bushing_stiffness),
        ]
    }

    /// Whether any parameter that changes the vehicle's rest state (so that
    /// each reset must settle it afresh) is randomised.
    pub fn changes_statics(&self) -> bool {
        let varies = |r: [f64; 2]| r[0] != 1.0 || r[1] != 1.0;
        varies(self.hull_mass) || varies(self.bushing_stiffness) || self.slack != [0.0; 2]
    }
}

/// The random part of every starting state: the hull leaves its settled
/// rest with a small random heave and pitch rate, as if it had just bounced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialConditions {
    /// Standard deviation of the hull's initial vertical velocity (m/s).
    pub heave_rate_std: f64,
    /// Standard deviation of the hull's initial pitch rate (rad/s).
    pub pitch_rate_std: f64,
}

impl Default for InitialConditions {
    fn default() -> Self {
        Self {
            heave_rate_std: 0.02,
            pitch_rate_std: 0.01,
        }
    }
}

/// Everything an env is built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// The vehicle (the reference vehicle by default).
    pub vehicle: VehicleParams,
    /// The road of every episode: its random parts (an ISO 8608 road
    /// without a seed, the training mix) are drawn at every reset.
    pub scenario: ScenarioSpec,
    /// How actions drive the tensioners.
    pub action_mode: ActionMode,
    /// Agent step: the physics takes control_period / integration.step
    /// steps per agent step (s). Default 0.01.
    pub control_period: f64,
    /// In `residual` mode, the largest residual as a fraction of
    /// `hydraulics.spool_max`.
    pub residual_scale: f64,
    /// Time constant τ of a first-order low-pass filter on the agent's
    /// action (s), for a smoother valve than a policy's step-to-step jitter:
    /// each step applies f ← f + α (a − f), α = control_period / (τ +
    /// control_period), f = 0 at reset, and the observation gains f as
    /// `action_filtered_*`. 0 (the default) applies the action as given.
    pub action_time_constant: f64,
    /// Observation extras.
    pub observation: ObservationConfig,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Domain randomisation.
    pub randomisation: Randomisation,
    /// Random initial conditions.
    pub initial: InitialConditions,
}

/// Agent steps of at most this long are accepted (s).
pub const MAX_CONTROL_PERIOD: f64 = 1.0;

impl EnvConfig {
    /// The most points of each side of an episode's road table (see
    /// [`ScenarioSpec::road_points`]).
    pub fn road_points(&self) -> f64 {
        self.scenario.road_points()
    }

    /// Checks every field (the vehicle's too).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.vehicle.validate()?;
        let h = self.vehicle.integration.step;
        error::positive("control_period", self.control_period)?;
        if self.control_period > MAX_CONTROL_PERIOD {
            return Err(error::out_of_range(
                "control_period",
                self.control_period,
                format!("at most {MAX_CONTROL_PERIOD} s"),
            ));
        }
        let substeps = self.control_period / h;
        if (substeps - substeps.round()).abs() > 1e-6 * substeps || substeps.round() < 1.0 {
            return Err(error::out_of_range(
                "control_period",
                self.control_period,
                format!("must be a whole number of physics steps of {h} s"),
            ));
        }
        error::non_negative("residual_scale", self.residual_scale)?;
        error::non_negative("action_time_constant", self.action_time_constant)?;
        self.scenario.validate()?;
        let kc = self.randomisation.flow_pressure_coeff;
        if !self.vehicle.hydraulics.model.is_paper() && kc != [1.0; 2] {
            return Err(error::out_of_range(
                "randomisation.flow_pressure_coeff",
                kc[0],
                "must be [1, 1] with hydraulics.model = orifice, whose flow–pressure \
                 coefficient follows from its flow",
            ));
        }
        let o = &self.observation;
        if o.road_preview {
            if o.preview_points == 0 || o.preview_points > 64 {
                return Err(error::out_of_range(
                    "observation.preview_points",
                    o.preview_points as f64,
                    "must be 1 … 64",
                ));
            }
            error::positive("observation.preview_spacing", o.preview_spacing)?;
        }
        error::non_negative("observation.noise_std", o.noise_std)?;
        let r = &self.reward;
        for (field, w) in [
            ("reward.envelope_weight", r.envelope_weight),
            ("reward.tension_weight", r.tension_weight),
            ("reward.effort_weight", r.effort_weight),
            ("reward.effort_rate_weight", r.effort_rate_weight),
            ("reward.derailment_penalty", r.derailment_penalty),
            ("reward.peak_weight", r.peak_weight),
            ("reward.peak_threshold", r.peak_threshold),
            ("reward.wheel_lift_weight", r.wheel_lift_weight),
            ("reward.ride_weight", r.ride_weight),
        ] {
            error::non_negative(field, w)?;
        }
        error::positive("reward.envelope_scale", r.envelope_scale)?;
        error::positive("reward.tension_scale", r.tension_scale)?;
        error::positive("reward.ride_scale", r.ride_scale)?;
        range("reward.tension_band", r.tension_band, 0.0)?;
        let d = &self.randomisation;
        for (name, factor) in d.factors() {
            range(&format!("randomisation.{name}"), factor, 0.0)?;
            if factor[0] <= 0.0 {
                return Err(error::out_of_range(
                    &format!("randomisation.{name}[0]"),
                    factor[0],
                    "factors must be positive",
                ));
            }
        }
        range("randomisation.slack", d.slack, 0.0)?;
        if d.slack[1] > MAX_SLACK {
            return Err(error::out_of_range(
                "randomisation.slack[1]",
                d.slack[1],
                format!("at most {MAX_SLACK} m"),
            ));
        }
        let e = self.vehicle.track.running_offset;
        if d.slack[1] / std::f64::consts::TAU > e {
            return Err(error::out_of_range(
                "randomisation.slack[1]",
                d.slack[1],
                format!("would make the running offset e = {e} m negative"),
            ));
        }
        error::non_negative("initial.heave_rate_std", self.initial.heave_rate_std)?;
        error::non_negative("initial.pitch_rate_std", self.initial.pitch_rate_std)?;
        Ok(())
    }

    /// The top-level keys of the config (its sections and fields), as its
    /// serde form names them.
    pub fn keys() -> Vec<String> {
        match serde_json::to_value(Self::default()) {
            Ok(serde_json::Value::Object(map)) => map.keys().cloned().collect(),
            _ => Vec::new(),
        }
    }

    /// Parses and validates TOML.
    pub fn from_toml(text: &str) -> Result<Self, LoadError> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Parses and validates JSON; a parse error names the field's path.
    pub fn from_json(text: &str) -> Result<Self, LoadError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let config: Self = serde_path_to_error::deserialize(de).map_err(|e| LoadError::Json {
            path: e.path().to_string(),
            source: e.into_inner(),
        })?;
        config.validate()?;
        Ok(config)
    }
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            vehicle: VehicleParams::default(),
            scenario: ScenarioSpec::default(),
            action_mode: ActionMode::default(),
            control_period: 0.01,
            residual_scale: 0.2,
            action_time_constant: 0.0,
            observation: ObservationConfig::default(),
            reward: RewardConfig::default(),
            randomisation: Randomisation::default(),
            initial: InitialConditions::default(),
        }
    }
}
