//! tensiongym's baseline tensioner controllers and the `tensiongym-sim`
//! tools.
//!
//! - [`pid`]: the paper's discrete PID (eq. 32).

pub mod pid;
