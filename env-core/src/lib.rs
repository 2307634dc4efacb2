//! tensiongym's physics: the active track tensioner of Wang, Rui, Yu and Li,
//! "Dynamics modeling and control of active track tensioning system for
//! tracked vehicle", J. Vibration and Control 26 (2020) 989–1000 ("the
//! paper"), on the reference vehicle of `shared/reference/vehicle.md`.
//!
//! All quantities are SI: metres, seconds, kilograms, newtons, pascals,
//! radians. Positions are in a track system's side plane, x forward and z up.
//!
//! - [`vehicle`]: the multibody vehicle as a constant model
//!   ([`vehicle::Vehicle`], with its settled rest state) and its data
//!   ([`vehicle::Data`]); one file per force element under `vehicle/forces`.
//! - [`tensioner`]: the idler arm and cylinder kinematics (eqs 1–4, 18).
//! - [`hydraulics`]: the servo valve and cylinder (eqs 5–8), and the opt-in
//!   orifice valve with cavitation.
//! - [`envelope`]: the wheel envelope perimeter and θref (eqs 10–17).
//! - [`running_gear`]: the wheel layout and its envelope loop.
//! - [`road`]: flat, obstacle-course and ISO 8608 road profiles.
//! - [`params`]: all of the vehicle's parameters, from TOML or JSON.
//! - [`integrate`]: fixed-step integrators.
//! - [`fastmath`]: a vectorisable sine–cosine for arrays of shoe angles,
//!   the same bits on every run.
//! - [`render`]: a side-view picture of both track systems.
//! - [`control`]: physics-rate tensioner controllers: the interface, and
//!   the paper's eq. 32 PID, idler servo and envelope PID that the action
//!   modes use.
//! - [`env`](mod@env): the RL environment, [`env::Env`].
//! - [`scenario`]: what an episode drives, configured or drawn.
//! - [`batch`]: N envs stepped in parallel, with autoreset, writing flat
//!   sections in place; the batch's spec.
//! - [`metrics`]: per-episode metrics of a tensioner.
//! - [`ride`]: the ISO 2631-1 W_k ride weighting at the physics rate, and
//!   the weighted RMS and VDV it gives.
//! - [`error`]: the parameter errors, naming the field and value.

pub mod batch;
pub mod control;
pub mod env;
pub mod envelope;
pub mod error;
pub mod fastmath;
pub mod hydraulics;
pub mod integrate;
pub mod metrics;
pub mod params;
pub mod render;
pub mod ride;
pub mod road;
pub mod running_gear;
pub mod scenario;
pub mod tensioner;
pub mod vehicle;

pub use error::ParamError;
pub use params::VehicleParams;

/// The model's version: bumped by every change that moves a result (the
/// README says which figures moved, and by how much). Servers report it in
/// their handshake and every batch description.
///
/// - 1: the model up to issue 8.
/// - 2: ISO 8608 roads by one FFT (issue 16): the band width is adjusted
///   by at most 1/(2M) so that the harmonic sum is a DFT; the paper's 200 m
///   class-D roads move by 0.13–0.21 % of their RMS height, 1 km roads not
///   at all.
/// - 3: issue 18's revised fast dynamics by default: the arc tooth profile
///   (`contact.tooth_profile = arcs`), rubber tyres and pads
///   (`contact.running_gear = rubber`), the compliant drive line
///   (`drive.line = compliant`), the orifice valve with cavitation and a
///   servo valve's leakage (`hydraulics.model = { orifice = … }`), the
///   elastic ground friction at a 1/3000 s step (`integration`), isotropic
///   left–right road coherence (`road::Coherence::default`), the reward's
///   ride term on the ISO 2631-1 weighted signal (`reward.ride_signal =
///   weighted`), the static tune and the envelope PID's gains re-run on
///   that model. `VehicleParams::model_version_2()` (file
///   `docs/presets/model-version-2.toml`) brings version 2's vehicle back.
///   The README's "Model version 3" section lists the figures that moved.
pub const MODEL_VERSION: u32 = 3;

use serde::{Deserialize, Serialize};

/// A track system: left or right of the hull.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    Left,
    Right,
}
