//! The idler-arm servo: a PID (eq. 32) at the physics rate that drives each
//! side's spool so that the idler-arm angle θ tracks a reference, with a
//! leakage feed-forward, output saturation and anti-windup. The envelope
//! PID and the env's `setpoint` mode are built on it.

use super::pid::{DiscretePid, PidGains};
use super::{ActionController, ControlContext};
use crate::Side;
use crate::hydraulics::{HydraulicModel, OrificeParams, Valve};
use crate::vehicle::{SIDES, Vehicle};

/// Opening the spool (positive) fills the cylinder, which extends it, and a
/// longer cylinder turns the arm to a smaller θ (dL1/dθ < 0 over the whole
/// travel): the plant's sign is negative.
pub const PLANT_SIGN: f64 = -1.0;

/// Gains for this vehicle, u in metres of spool per radian of θ error:
/// the genetic-algorithm search of baselines' `tune`,
/// `tensiongym-sim tune --seed 1 --out baselines/gains/tuned.toml` (16
/// candidates, 10 generations, 128 s on this project's 2-core machine;
/// the record is in `baselines/gains/tuned.toml`), rounded to 4 digits,
/// re-run for model version 3 (version 2's search gave Kp 0.05768, Ki
/// 0.002518, Kd 3.877e-4). For scale: the open valve makes the arm an
/// integrator, dθ/dt ≈ −Kq x_v / (A |dL1/dθ|) ≈ −2.7e3 rad/s per metre at
/// θ0, so Kp = 0.0513 puts the crossover near 140 rad/s; the derivative
/// term damps the loop that closes through the suspension (see the README).
pub const TUNED: PidGains = PidGains {
    kp: 0.05132,
    ki: 0.03285,
    kd: 1.806e-4,
};

/// The servo's state for both sides.
#[derive(Debug, Clone, PartialEq)]
pub struct IdlerServo {
    pids: [DiscretePid; 2],
    /// Valve range (m).
    spool_max: f64,
    /// (Kc + Ctc) / Kq of the nominal vehicle: spool per pascal that
    /// resupplies the leakage (m/Pa, eqs 5, 6), in the paper's model.
    leakage_per_pressure: f64,
    /// The nominal orifice valve, whose holding spool is the feed-forward
    /// instead when the vehicle uses that model.
    orifice: Option<OrificeParams>,
}

impl IdlerServo {
    /// A servo for `vehicle` (its nominal hydraulics give the feed-forward;
    /// its physics step is the PID's sample time), gains left then right.
    pub fn new(vehicle: &Vehicle, gains: [PidGains; 2]) -> Self {
        let p = vehicle.params();
        let h = &p.hydraulics;
        let t = p.integration.step;
        Self {
            pids: gains.map(|g| DiscretePid::new(g, t)),
            spool_max: h.spool_max,
            leakage_per_pressure: (h.flow_pressure_coeff + h.leakage_coeff) / h.flow_gain,
            orifice: match &h.model {
                HydraulicModel::Paper => None,
                HydraulicModel::Orifice(o) => Some(o.clone()),
            },
        }
    }

    /// The spool command (m) for `side` to track `reference` (rad), plus
    /// `offset` (m) outside the loop.
    pub fn spool(
        &mut self,
        context: &ControlContext<'_>,
        side: Side,
        reference: f64,
        offset: f64,
    ) -> f64 {
        let error = reference - context.idler_angle(side);
        let pressure = context.load_pressure(side);
        let feed_forward = match &self.orifice {
            None => self.leakage_per_pressure * pressure,
            Some(o) => o
                .holding_spool(pressure)
                .clamp(-self.spool_max, self.spool_max),
        };
        self.pids[side as usize].update_limited(
            error,
            feed_forward + offset,
            PLANT_SIGN,
            self.spool_max,
        )
    }

    /// Zeroes the PIDs' history.
    pub fn reset(&mut self) {
        for pid in &mut self.pids {
            pid.set_state([0.0; 2]);
        }
    }

    /// The history of both PIDs.
    pub fn state(&self) -> [f64; 4] {
        let [a, b] = self.pids.each_ref().map(DiscretePid::state);
        [a[0], a[1], b[0], b[1]]
    }

    /// Restores [`IdlerServo::state`].
    pub fn set_state(&mut self, s: [f64; 4]) {
        self.pids[0].set_state([s[0], s[1]]);
        self.pids[1].set_state([s[2], s[3]]);
    }
}

/// Reads exactly `N` finite numbers of a controller state: a restored
/// state comes from bytes anyone can forge, and a non-finite integrator
/// would make the spool command NaN.
pub(crate) fn fixed<const N: usize>(state: &[f64], what: &str) -> Result<[f64; N], String> {
    let numbers: [f64; N] = state
        .try_into()
        .map_err(|_| format!("{what} state has {} numbers, expected {N}", state.len()))?;
    match numbers.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(format!(
            "{what} state[{i}] = {}: must be finite",
            numbers[i]
        )),
        None => Ok(numbers),
    }
}

/// The env's `setpoint` mode: the agent's command is the idler-arm
/// reference θ* (rad) per side, tracked by the servo.
#[derive(Debug, Clone)]
pub struct Setpoint {
    /// The servo.
    pub servo: IdlerServo,
}

impl ActionController for Setpoint {
    fn reset(&mut self, _: &ControlContext<'_>) {
        self.servo.reset();
    }

    fn valves(&mut self, context: &ControlContext<'_>, command: [f64; 2]) -> [Valve; 2] {
        SIDES.map(|side| Valve::Open {
            spool_command: self.servo.spool(context, side, command[side as usize], 0.0),
        })
    }

    fn state(&self) -> Vec<f64> {
        self.servo.state().to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), String> {
        self.servo.set_state(fixed(state, "setpoint servo")?);
        Ok(())
    }
}
