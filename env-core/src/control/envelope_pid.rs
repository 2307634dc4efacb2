//! The paper's envelope PID (section 3.2): every `reference_period` (0.02 s)
//! θref is recomputed from the positions of all the wheels, so that
//! L(θref) = L0 (eq. 17); every physics step the idler servo (eq. 32 with a
//! leakage feed-forward, saturation and anti-windup) drives the spool so
//! that θ tracks it.

use std::fmt;
use std::str::FromStr;

use super::pid::PidGains;
use super::servo::{IdlerServo, TUNED, fixed};
use super::{ActionController, ControlContext, TensionerController};
use crate::hydraulics::Valve;
use crate::vehicle::{SIDES, Vehicle};

/// θref is recomputed this often (s). Paper: 2e-2.
pub const REFERENCE_PERIOD: f64 = 0.02;

/// 2⁵³: the largest count that f64 holds exactly, and so the largest step
/// count a state can carry.
const MAX_EXACT: f64 = 9_007_199_254_740_992.0;

/// Which gains the envelope PID runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Preset {
    /// The paper's printed gains (right and left differ), for the record:
    /// they were found for the paper's plant, whose input unit is not
    /// stated, so on this vehicle's spool in metres they act differently.
    Paper,
    /// Gains for this vehicle ([`super::servo::TUNED`]).
    #[default]
    Tuned,
}

impl Preset {
    /// The gains, left then right.
    pub fn gains(self) -> [PidGains; 2] {
        match self {
            Preset::Paper => [PidGains::PAPER_LEFT, PidGains::PAPER_RIGHT],
            Preset::Tuned => [TUNED; 2],
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Preset::Paper => "paper",
            Preset::Tuned => "tuned",
        })
    }
}

impl FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Preset::Paper),
            "tuned" => Ok(Preset::Tuned),
            other => Err(format!(
                "unknown envelope-PID preset `{other}`: use paper or tuned"
            )),
        }
    }
}

/// The envelope PID of both sides.
#[derive(Debug, Clone)]
pub struct EnvelopePid {
    servo: IdlerServo,
    /// θref held per side (rad).
    theta_ref: [f64; 2],
    /// The tensioner's travel, [θ0 − Δθmax, θ0 + Δθmax] (rad): where θref
    /// is sought.
    travel: (f64, f64),
    /// Physics steps between θref updates.
    every: u64,
    /// Physics steps taken.
    steps: u64,
}

impl EnvelopePid {
    /// An envelope PID for `vehicle` with `gains` (left, right). θref starts
    /// at θ0 until the first update, at the first step.
    pub fn new(vehicle: &Vehicle, gains: [PidGains; 2]) -> Self {
        let p = vehicle.params();
        Self {
            servo: IdlerServo::new(vehicle, gains),
            theta_ref: [p.tensioner.theta0; 2],
            travel: p.tensioner.theta_range(),
            every: (REFERENCE_PERIOD / p.integration.step).round().max(1.0) as u64,
            steps: 0,
        }
    }

    /// With a preset's gains.
    pub fn preset(vehicle: &Vehicle, preset: Preset) -> Self {
        Self::new(vehicle, preset.gains())
    }

    /// The θref held now, left then right (rad).
    pub fn theta_ref(&self) -> [f64; 2] {
        self.theta_ref
    }

    /// The spool commands for this step, with `offsets` added outside the
    /// loop (m).
    fn spools(&mut self, context: &ControlContext<'_>, offsets: [f64; 2]) -> [Valve; 2] {
        if self.steps.is_multiple_of(self.every) {
            for side in SIDES {
                // Where no angle in the travel restores L0 (a wheel far out
                // of place), the last reference is held.
                if let Ok(theta) = context.theta_ref(side) {
                    self.theta_ref[side as usize] = theta;
                }
            }
        }
        self.steps += 1;
        SIDES.map(|side| {
            let s = side as usize;
            Valve::Open {
                spool_command: self
                    .servo
                    .spool(context, side, self.theta_ref[s], offsets[s]),
            }
        })
    }

    fn reset_to(&mut self, context: &ControlContext<'_>) {
        self.servo.reset();
        self.theta_ref = [context.vehicle.params().tensioner.theta0; 2];
        self.steps = 0;
    }

    fn state(&self) -> Vec<f64> {
        let mut s = self.servo.state().to_vec();
        s.extend(self.theta_ref);
        s.push(self.steps as f64);
        s
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), String> {
        let s: [f64; 7] = fixed(state, "envelope PID")?;
        // θref is θ0 or a root found within the travel, to the solver's
        // rounding (its regula falsi may step an ulp outside).
        let (lo, hi) = self.travel;
        for (side, &theta) in s[4..6].iter().enumerate() {
            if !(lo - 1e-9..=hi + 1e-9).contains(&theta) {
                return Err(format!(
                    "envelope PID θref[{side}] = {theta} rad: outside the tensioner's travel [{lo}, {hi}] rad"
                ));
            }
        }
        // Whole, and exact in f64 (so below 2⁵³, far from u64 overflow).
        if !(0.0..=MAX_EXACT).contains(&s[6]) || s[6].fract() != 0.0 {
            return Err(format!(
                "envelope PID step count {}: not a whole number in [0, 2^53]",
                s[6]
            ));
        }
        self.servo.set_state([s[0], s[1], s[2], s[3]]);
        self.theta_ref = [s[4], s[5]];
        self.steps = s[6] as u64;
        Ok(())
    }
}

impl TensionerController for EnvelopePid {
    fn valves(&mut self, context: &ControlContext<'_>) -> [Valve; 2] {
        self.spools(context, [0.0; 2])
    }
}

/// The env's `residual` mode: the agent's command (m of spool per side) is
/// added to the envelope PID's spool command.
#[derive(Debug, Clone)]
pub struct Residual {
    /// The envelope PID underneath.
    pub pid: EnvelopePid,
}

impl ActionController for Residual {
    fn reset(&mut self, context: &ControlContext<'_>) {
        self.pid.reset_to(context);
    }

    fn valves(&mut self, context: &ControlContext<'_>, command: [f64; 2]) -> [Valve; 2] {
        self.pid.spools(context, command)
    }

    fn state(&self) -> Vec<f64> {
        self.pid.state()
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), String> {
        self.pid.set_state(state)
    }
}
