//! The drive line between the speed controller and each sprocket (issue 18).
//!
//! `drive.line = "rigid"` (the default) applies the controller's torque to
//! the sprocket itself. `drive.line = "compliant"` puts, per side, the
//! powerpack's inertia reflected to the sprocket on an engine-side
//! coordinate ψ, coupled to the sprocket through the final drive's
//! torsional stiffness and damping; the controller's torque turns ψ.
//!
//! Frame and coordinates: ψ is the engine side's angle relative to the hull,
//! reflected to the sprocket (rad of sprocket rotation, the sprocket's sense:
//! forward drive turns it negatively), so the twist of the final drive is
//! δ = ψ − (α − θ), α the sprocket's absolute angle and θ the hull's pitch.
//! The final drive's torque on the sprocket is T = k δ + c δ̇; its reaction
//! goes to the engine side (−T) and, through the gear housings, to the hull
//! (−T on the pitch), so that T enters exactly as the rigid line's drive
//! torque does. With a gear reduction of N ≫ 1 the engine shaft's own
//! angular momentum, J N ψ̇ against the reflected J N² ψ̇, is neglected:
//! the mass matrix stays diagonal, the energy ½ J_e ψ̇² + ½ k δ² is exact for
//! the model, and the angular momentum of the absolute coordinates (hull,
//! sprockets, shoes, arms) is unchanged by the drive line.

use serde::{Deserialize, Serialize};

use super::SIDES;
use super::drive::BRAKE_DAMPING;
use super::layout::{HULL_PITCH, Layout};
use crate::Side;
use crate::error::{self, ParamError};

/// Which drive line joins the speed controller to the sprockets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DriveLine {
    /// The controller's torque acts on the sprocket (the state has no
    /// engine-side coordinates). The default up to model version 2.
    Rigid,
    /// Reflected powerpack inertia and a final-drive spring–damper per side
    /// ([`FinalDriveParams`]); adds ψ and ψ̇ per side to the state. The
    /// default from model version 3.
    #[default]
    Compliant,
}

/// The compliant drive line's parameters, used when `drive.line =
/// "compliant"`.
///
/// Inertias and ratios are Chrono::Vehicle's M113 shaft-based powertrain
/// (projectchrono/chrono, `src/chrono_models/vehicle/m113/powertrain/
/// M113_EngineShafts.cpp`, `M113_AutomaticTransmissionShafts.cpp`, and
/// `driveline/M113_DrivelineBDS.cpp`), the only published set of a tracked
/// vehicle's driveline inertias found. The M113's 6V53T is a 212 kW engine;
/// a 735 kW powerpack has more rotating inertia, so these values are a lower
/// bound for the reference vehicle. One powerpack drives both sprockets: each
/// side carries half of its reflected inertia.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FinalDriveParams {
    /// Inertia turning at engine speed (kg m²): Chrono M113 crankshaft
    /// (`m_motorshaft_inertia` = 1.1) plus the transmission's input shaft
    /// (`m_motorshaft_inertia` = 0.5).
    pub engine_inertia: f64,
    /// Inertia turning at the transmission's output speed (kg m²): Chrono
    /// M113 in-gear shaft (0.3), transmission driveshaft (0.5) and
    /// driveline driveshaft (0.5).
    pub output_inertia: f64,
    /// Transmission speed ratio, output / engine (1). Chrono M113 1st gear:
    /// 0.240 (at 10 km/h on the 0.327 m sprocket the engine then turns at
    /// 8.5 rad/s / 0.12 = 71 rad/s, 680 rpm; 2nd gear would be below idle).
    pub gear_ratio: f64,
    /// Speed ratio sprocket / transmission output (1): Chrono M113
    /// `m_conicalgear_ratio` = 0.5.
    pub output_ratio: f64,
    /// Final drive torsional stiffness at the sprocket (N m/rad). Derived
    /// from shaft geometry: the output shaft carries the sprocket's 40 kN m
    /// limit divided by the 1 / `output_ratio` = 2 reduction, 20 kN m; a
    /// solid steel shaft sized to 300 MPa shear at that torque has
    /// d = (16 T / (π τ))^⅓ = 0.0697 m; with G = 79.3 GPa and a 0.5 m length
    /// (transmission to final drive at the hull side) k = G π d⁴ / (32 L) =
    /// 3.68e5 N m/rad on the shaft, × 2² = 1.47e6 N m/rad at the sprocket.
    /// Gear-mesh and spline compliance, left out, would soften it.
    pub stiffness: f64,
    /// Final-drive damping as a fraction of critical for the two-inertia
    /// mode, c = 2 ζ √(k J_e J_s / (J_e + J_s)) (1). A chosen value, 0.05
    /// (no published figure found). `tests/drive_line.rs` checks that the
    /// sprocket speed's ripple moves little when it is doubled or the step
    /// halved; the share of time with the track's torque below 100 N m
    /// does not converge so (0.43–0.56 over ζ = 0.025–0.5 and at half the
    /// step, README).
    pub damping_ratio: f64,
}

impl Default for FinalDriveParams {
    fn default() -> Self {
        Self {
            engine_inertia: 1.1 + 0.5,
            output_inertia: 0.3 + 0.5 + 0.5,
            gear_ratio: 0.240,
            output_ratio: 0.5,
            stiffness: 1.47e6,
            damping_ratio: 0.05,
        }
    }
}

/// The largest ω h accepted for the final-drive mode: semi-implicit Euler
/// is stable to ω h = 2, RK4 to 2.8; at 0.5 semi-implicit Euler's period is
/// (ω h)² / 24 ≈ 1 % short.
pub const MAX_OMEGA_H: f64 = 0.5;

impl FinalDriveParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        error::non_negative("drive.final_drive.engine_inertia", self.engine_inertia)?;
        error::non_negative("drive.final_drive.output_inertia", self.output_inertia)?;
        if self.engine_inertia + self.output_inertia <= 0.0 {
            return Err(error::out_of_range(
                "drive.final_drive.engine_inertia",
                self.engine_inertia,
                "the engine and output inertias must not both be zero",
            ));
        }
        for (field, ratio) in [
            ("drive.final_drive.gear_ratio", self.gear_ratio),
            ("drive.final_drive.output_ratio", self.output_ratio),
        ] {
            error::positive(field, ratio)?;
            if ratio > 10.0 {
                return Err(error::out_of_range(
                    field,
                    ratio,
                    "above 10: a speed ratio, output / input, of a reducing drive",
                ));
            }
        }
        error::positive("drive.final_drive.stiffness", self.stiffness)?;
        error::non_negative("drive.final_drive.damping_ratio", self.damping_ratio)?;
        if self.damping_ratio > 1.0 {
            return Err(error::out_of_range(
                "drive.final_drive.damping_ratio",
                self.damping_ratio,
                "above critical (1)",
            ));
        }
        Ok(())
    }

    /// J_e, one side's share of the powerpack's inertia reflected to the
    /// sprocket (kg m²): ½ (J_engine / (r_g r_o)² + J_output / r_o²).
    pub fn reflected_inertia(&self) -> f64 {
        let r_o = self.output_ratio;
        let r = self.gear_ratio * r_o;
        0.5 * (self.engine_inertia / (r * r) + self.output_inertia / (r_o * r_o))
    }

    /// ω = √(k (1/J_e + 1/J_s)), the final-drive mode with the sprocket of
    /// inertia `sprocket_inertia` (kg m²) free (rad/s).
    pub fn mode_frequency(&self, sprocket_inertia: f64) -> f64 {
        (self.stiffness * (1.0 / self.reflected_inertia() + 1.0 / sprocket_inertia)).sqrt()
    }

    /// c = 2 ζ √(k J_e J_s / (J_e + J_s)) (N m s/rad).
    pub fn damping(&self, sprocket_inertia: f64) -> f64 {
        let j_e = self.reflected_inertia();
        let reduced = j_e * sprocket_inertia / (j_e + sprocket_inertia);
        2.0 * self.damping_ratio * (self.stiffness * reduced).sqrt()
    }

    /// Checks that the integration step `step` (s) resolves the final-drive
    /// mode, ω h ≤ [`MAX_OMEGA_H`] (its damper then has c h / J ≤ 2 ζ ω h ≤
    /// 1), and that the engine side is heavy enough for the parking brake's
    /// damper, which settling applies to it: c_brake h / J_e ≤ 1.
    pub fn check_step(&self, sprocket_inertia: f64, step: f64) -> Result<(), ParamError> {
        let j_e = self.reflected_inertia();
        if BRAKE_DAMPING * step > j_e {
            return Err(error::out_of_range(
                "drive.final_drive.engine_inertia",
                self.engine_inertia,
                format!(
                    "kg m² reflects to {j_e:.3} kg m² a side at the sprocket; the parking brake's \
                     {BRAKE_DAMPING} N m s/rad damper needs at least {:.3} kg m² at the {step} s step",
                    BRAKE_DAMPING * step
                ),
            ));
        }
        let omega = self.mode_frequency(sprocket_inertia);
        if omega * step > MAX_OMEGA_H {
            return Err(error::out_of_range(
                "drive.final_drive.stiffness",
                self.stiffness,
                format!(
                    "N m/rad makes the final-drive mode {omega:.0} rad/s, ω h = {:.2} at the \
                     {step} s step; at most {MAX_OMEGA_H} is resolved",
                    omega * step
                ),
            ));
        }
        Ok(())
    }
}

/// The coordinate of q the drive torque turns: the engine side's ψ with the
/// compliant line, else the sprocket's angle.
pub fn input(layout: Layout, side: Side) -> usize {
    if layout.compliant_drive {
        layout.engine(side)
    } else {
        layout.sprocket(side)
    }
}

/// The angle (rad) of the shaft the drive torque turns, relative to the
/// hull, in state `y`.
pub fn input_angle(layout: Layout, y: &[f64], side: Side) -> f64 {
    if layout.compliant_drive {
        y[layout.engine(side)]
    } else {
        y[layout.sprocket(side)] - y[HULL_PITCH]
    }
}

/// The rate (rad/s) of the shaft the drive torque turns, relative to the
/// hull, in state `y`.
pub fn input_rate(layout: Layout, y: &[f64], side: Side) -> f64 {
    let nq = layout.nq();
    if layout.compliant_drive {
        y[nq + layout.engine(side)]
    } else {
        y[nq + layout.sprocket(side)] - y[nq + HULL_PITCH]
    }
}

/// The final drive's twist δ = ψ − (α − θ) (rad) and its rate (rad/s) on
/// `side`, in positions `q` and velocities `v` of a compliant-line layout.
pub fn twist(layout: Layout, q: &[f64], v: &[f64], side: Side) -> (f64, f64) {
    let (engine, spin) = (layout.engine(side), layout.sprocket(side));
    (
        q[engine] - (q[spin] - q[HULL_PITCH]),
        v[engine] - (v[spin] - v[HULL_PITCH]),
    )
}

/// Sets each side's engine-side angle of a compliant-line state `y` so that
/// the final drive is untwisted: ψ = α − θ.
pub fn untwist(layout: Layout, y: &mut [f64]) {
    for side in SIDES {
        y[layout.engine(side)] = y[layout.sprocket(side)] - y[HULL_PITCH];
    }
}
