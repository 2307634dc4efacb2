//! Controllers that run at the physics rate, setting the valves before
//! every physics step: the interface ([`TensionerController`],
//! [`ActionController`]) and the paper's controllers that the env's action
//! modes use, so that env-core is a complete env (as MuJoCo keeps its PID
//! actuators in the engine).
//!
//! - [`pid`]: the paper's discrete PID (eq. 32), with saturation and
//!   anti-windup.
//! - [`servo`]: the idler-arm servo PID, and the env's `setpoint` mode.
//! - [`envelope_pid`]: the paper's envelope PID, and the env's `residual`
//!   mode.
//!
//! The rival controllers (locked is here; the road-wheel link and the
//! Huh-style estimator) are in `baselines`.

pub mod envelope_pid;
pub mod pid;
pub mod servo;

use nalgebra::Vector2;

use crate::Side;
use crate::envelope::EnvelopeError;
use crate::hydraulics::Valve;
use crate::running_gear::ROAD_WHEELS;
use crate::vehicle::Vehicle;
use crate::vehicle::layout::HULL_PITCH;

/// What a physics-rate controller sees: the vehicle and its state now.
#[derive(Debug, Clone, Copy)]
pub struct ControlContext<'a> {
    /// The vehicle.
    pub vehicle: &'a Vehicle,
    /// Its state vector (see [`crate::vehicle::Layout`]).
    pub state: &'a [f64],
    /// Simulated time (s).
    pub time: f64,
    /// The physics step the valves will be held for (s).
    pub step: f64,
}

impl ControlContext<'_> {
    /// θ, the idler-arm angle from the hull's +x (rad).
    pub fn idler_angle(&self, side: Side) -> f64 {
        let ia = self.vehicle.layout().idler(side)[2];
        self.state[ia] - self.state[HULL_PITCH]
    }

    /// dθ/dt (rad/s).
    pub fn idler_rate(&self, side: Side) -> f64 {
        let layout = self.vehicle.layout();
        let nq = layout.nq();
        let ia = layout.idler(side)[2];
        self.state[nq + ia] - self.state[nq + HULL_PITCH]
    }

    /// p_L (Pa).
    pub fn load_pressure(&self, side: Side) -> f64 {
        let column = self.state[self.vehicle.layout().oil_column(side)];
        self.vehicle.params().hydraulics.load_pressure(column)
    }

    /// Road-arm angle from its design angle at `station` 1 … 6, positive
    /// with the wheel down (rad); `None` for a station that does not exist.
    pub fn arm_angle(&self, side: Side, station: usize) -> Option<f64> {
        if !(1..=ROAD_WHEELS).contains(&station) {
            return None;
        }
        let aa = self.vehicle.layout().arms(side)[2];
        Some(self.state[aa + station - 1] - self.state[HULL_PITCH] - self.vehicle.arm_design_angle)
    }

    /// Road-wheel centres in the hull frame (design side-frame coordinates,
    /// m), station 1 … 6: what the envelope is computed from.
    pub fn wheel_centres(&self, side: Side) -> [Vector2<f64>; ROAD_WHEELS] {
        self.vehicle.wheel_centres_in_hull_frame(self.state, side)
    }

    /// θref: the idler angle that restores L0 with the wheels where they are
    /// now (rad, eq. 17).
    pub fn theta_ref(&self, side: Side) -> Result<f64, EnvelopeError> {
        let p = self.vehicle.params();
        p.running_gear
            .theta_ref(&p.tensioner, &self.wheel_centres(side), self.vehicle.l0)
    }
}

/// A tensioner controller running at the physics rate.
pub trait TensionerController: Send {
    /// The valves, left then right, to hold over the coming physics step.
    fn valves(&mut self, context: &ControlContext<'_>) -> [Valve; 2];
}

/// The paper's fixed tensioner: both valves closed, no leakage.
#[derive(Debug, Clone, Copy, Default)]
pub struct Locked;

impl TensionerController for Locked {
    fn valves(&mut self, _: &ControlContext<'_>) -> [Valve; 2] {
        [Valve::Locked; 2]
    }
}

/// A physics-rate controller commanded by the agent: what turns an env's
/// action into valves in the `setpoint` and `residual` action modes (see
/// [`crate::env::ActionMode`]). The env converts the action to a physical
/// command, held over the control period, and asks for valves before every
/// physics step.
pub trait ActionController: Send {
    /// Forgets all history: called at every reset, with the starting state.
    fn reset(&mut self, context: &ControlContext<'_>);

    /// The valves, left then right, for the coming physics step, given the
    /// agent's `command` per side: in `setpoint` mode the idler-arm angle
    /// reference θ* (rad, from the hull's +x); in `residual` mode a spool
    /// offset added to the controller's own command (m).
    fn valves(&mut self, context: &ControlContext<'_>, command: [f64; 2]) -> [Valve; 2];

    /// The controller's internal state (integrators, held samples, clocks),
    /// for snapshots. Numbers only, so that any controller can be saved.
    fn state(&self) -> Vec<f64>;

    /// Restores what [`ActionController::state`] returned; an error says
    /// what does not fit. The numbers come from a snapshot, which anyone
    /// can forge (its checksum is no authenticator), so an implementation
    /// must refuse, naming the number and its value, every state it could
    /// not have produced: the wrong count, a non-finite number, a value out
    /// of its range (a count that is not a whole number, a reference outside
    /// the travel), and leave itself unchanged when it does.
    fn set_state(&mut self, state: &[f64]) -> Result<(), String>;
}

/// The controller of action mode `mode` on `vehicle`: the idler servo
/// with [`servo::TUNED`] gains for `setpoint`, the envelope PID with
/// [`envelope_pid::Preset::Tuned`] gains for `residual`; `None` for
/// `valve`, which drives the spools directly.
pub fn action_controller(
    mode: crate::env::ActionMode,
    vehicle: &Vehicle,
) -> Option<Box<dyn ActionController>> {
    use crate::env::ActionMode;
    match mode {
        ActionMode::Setpoint => Some(Box::new(servo::Setpoint {
            servo: servo::IdlerServo::new(vehicle, [servo::TUNED; 2]),
        })),
        ActionMode::Residual => Some(Box::new(envelope_pid::Residual {
            pid: envelope_pid::EnvelopePid::preset(vehicle, envelope_pid::Preset::Tuned),
        })),
        ActionMode::Valve => None,
    }
}
