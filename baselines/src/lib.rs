//! tensiongym's baseline tensioner controllers and the `tensiongym-sim`
//! tools.
//!
//! - [`pid`]: the paper's discrete PID (eq. 32), with saturation and
//!   anti-windup.
//! - [`servo`]: the idler-arm servo PID, and the env's `setpoint` mode.
//! - [`envelope_pid`]: the paper's envelope PID, and the env's `residual`
//!   mode.
//! - [`road_wheel`]: the road-wheel link and the Huh-style estimated-tension
//!   controller, which see only the first road wheel.
//! - [`factory`]: the controllers handed to env-core's envs.
//! - [`bench`]: the evaluation harness behind `tensiongym-sim bench`.
//! - [`plot`]: PNG charts for its figures.
//! - [`tune`]: the genetic-algorithm gain search.

pub mod bench;
pub mod envelope_pid;
pub mod factory;
pub mod pid;
pub mod plot;
pub mod road_wheel;
pub mod servo;
pub mod tune;
