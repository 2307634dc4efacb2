//! The controllers the env's `setpoint` and `residual` modes need, built by
//! baselines for env-core.

use env_core::control::{ActionController, ControllerFactory};
use env_core::env::ActionMode;
use env_core::vehicle::Vehicle;

use crate::envelope_pid::{EnvelopePid, Preset, Residual};
use crate::pid::PidGains;
use crate::servo::{IdlerServo, Setpoint, TUNED};

/// Builds a servo PID for `setpoint` and an envelope PID for `residual`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controllers {
    /// Gains of the `setpoint` servo (both sides).
    pub servo: PidGains,
    /// Gains of the envelope PID under `residual`.
    pub envelope: Preset,
}

impl Default for Controllers {
    fn default() -> Self {
        Self {
            servo: TUNED,
            envelope: Preset::Tuned,
        }
    }
}

impl ControllerFactory for Controllers {
    fn action_controller(
        &self,
        mode: ActionMode,
        vehicle: &Vehicle,
    ) -> Result<Box<dyn ActionController>, String> {
        match mode {
            ActionMode::Setpoint => Ok(Box::new(Setpoint {
                servo: IdlerServo::new(vehicle, [self.servo; 2]),
            })),
            ActionMode::Residual => Ok(Box::new(Residual {
                pid: EnvelopePid::preset(vehicle, self.envelope),
            })),
            ActionMode::Valve => {
                Err("`valve` mode drives the spool directly; it has no controller".into())
            }
        }
    }
}
