//! tensiongym's baseline tensioner controllers and the `tensiongym-sim`
//! tools.
//!
//! - [`pid`]: the paper's discrete PID (eq. 32), with saturation and
//!   anti-windup.
//! - [`servo`]: the idler-arm servo PID, and the env's `setpoint` mode.
//! - [`envelope_pid`]: the paper's envelope PID, and the env's `residual`
//!   mode.
//! - [`factory`]: the controllers handed to env-core's envs.

pub mod envelope_pid;
pub mod factory;
pub mod pid;
pub mod servo;
