//! Settled starts and the static solve.
//!
//! [`settle_flat`] lets the design-position vehicle come to rest on flat
//! ground with the tensioner holding θ0; the model keeps the result as its
//! rest state ([`Vehicle::rest_state`]). [`place`] puts a settled vehicle
//! anywhere on a road. [`tune`] is the static
//! solve of vehicle.md that fixes the *tune* values (torsion-bar preloads and
//! the running offset e) so that the rest state meets the design targets.

use std::sync::Arc;

use serde::Serialize;
use thiserror::Error;

use super::drive::Brake;
use super::layout::{HULL_PITCH, HULL_X, HULL_Z};
use super::measure::Measurements;
use super::{Data, SIDES, SimError, Vehicle};
use crate::envelope::EnvelopeError;
use crate::hydraulics::Valve;
use crate::params::VehicleParams;
use crate::road::{self, Road};

/// Why a vehicle could not be settled.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SettleError {
    #[error("cannot lay the chain round the wheels: {0}")]
    Envelope(#[from] EnvelopeError),
    #[error("settling failed: {0}")]
    Sim(#[from] SimError),
    #[error("invalid parameters: {0}")]
    Param(#[from] crate::ParamError),
    #[error(
        "the vehicle did not come to rest within {seconds} s (fastest coordinate still at {speed:.3e})"
    )]
    NotAtRest { seconds: f64, speed: f64 },
    #[error(
        "the chain is {by:.4} m {what} for the wheels: {shoes} shoes of pitch {pitch} m make {chain:.4} m, \
         the pin-line loop round the wheels is {pin_loop:.4} m"
    )]
    ChainLength {
        what: &'static str,
        by: f64,
        shoes: usize,
        pitch: f64,
        chain: f64,
        pin_loop: f64,
    },
}

/// Outer iterations of the static solve before it reports what it has.
const MAX_TUNE_ITERATIONS: usize = 12;
/// The static solve stops when every arm is this close to design (rad) …
const ARM_TOLERANCE: f64 = 0.2f64 * std::f64::consts::PI / 180.0;
/// … and the upper-span tension this close to its target (fraction).
const TENSION_TOLERANCE: f64 = 0.01;
/// Mass-proportional damping while settling (1/s): about critical for the
/// hull's 1.7 Hz bounce.
const SETTLING_DAMPING: f64 = 20.0;
/// Settling is done when no coordinate moves faster than this (m/s or rad/s).
const REST_SPEED: f64 = 1e-5;
/// Settling gives up after this much simulated time (s).
const MAX_SETTLE: f64 = 15.0;
/// Idler-holding servo gain while settling (m of spool per rad of error).
const HOLD_GAIN: f64 = 5e-3;
/// The chain may be stretched by at most this fraction onto the wheels.
const MAX_STRETCH: f64 = 0.02;

/// Checks the chain fits the pin-line loop: not shorter than the loop by
/// more than [`MAX_STRETCH`], not longer at all.
fn check_chain(vehicle: &Vehicle) -> Result<(), SettleError> {
    let p = vehicle.params();
    let (pin_loop, _) = super::placement::pin_loop(vehicle)?;
    let chain = p.track.shoes as f64 * p.track.pitch;
    let base = SettleError::ChainLength {
        what: "",
        by: 0.0,
        shoes: p.track.shoes,
        pitch: p.track.pitch,
        chain,
        pin_loop: pin_loop.length,
    };
    let with = |what, by| match base.clone() {
        SettleError::ChainLength {
            shoes,
            pitch,
            chain,
            pin_loop,
            ..
        } => SettleError::ChainLength {
            what,
            by,
            shoes,
            pitch,
            chain,
            pin_loop,
        },
        other => other,
    };
    if chain > pin_loop.length {
        return Err(with("too long", chain - pin_loop.length));
    }
    if pin_loop.length > chain * (1.0 + MAX_STRETCH) {
        return Err(with("too short", pin_loop.length - chain));
    }
    Ok(())
}

/// The model a vehicle settles with: itself, or with the elastic ground
/// friction the same vehicle with the locally implicit (viscous) one. A
/// viscous law carries no force at rest, so the settled state is the
/// equilibrium with no tangential ground load, which is where a run starts
/// its elastic deflections (at zero). Settled with the elastic law, the
/// chain would load the deflections while it settles and, released from
/// them at the start, move a shoe by 1.5 mm.
fn settling_model(vehicle: &Vehicle) -> Result<std::borrow::Cow<'_, Vehicle>, SettleError> {
    use super::params::FrictionUpdate;
    use std::borrow::Cow;
    let p = vehicle.params();
    if p.integration.friction != FrictionUpdate::Elastic {
        return Ok(Cow::Borrowed(vehicle));
    }
    let mut viscous = p.clone();
    viscous.integration.friction = FrictionUpdate::Implicit;
    Ok(Cow::Owned(Vehicle::new(viscous)?))
}

/// Settles `vehicle` on flat ground from its design position, the tensioner
/// servoed to θ0 and no drive, with the hull's centre of mass at x = 0 (see
/// [`settling_model`] for the elastic friction).
pub fn settle_flat(vehicle: &Vehicle) -> Result<Vec<f64>, SettleError> {
    let vehicle = &*settling_model(vehicle)?;
    check_chain(vehicle)?;
    let p = vehicle.params();
    // vehicle.md's estimate of the pressure at 30 kN pretension; the servo
    // finds the real one.
    let y = super::design_state(vehicle, 0.0, 12.6e6)?;
    let road = Arc::new(road::flat(1000.0)?);
    let mut data = Data::new(vehicle, road, y)?;
    data.set_settling_damping(SETTLING_DAMPING);
    let layout = vehicle.layout();
    let nq = layout.nq();
    let h = p.integration.step;
    let check_every = (0.05 / h).ceil() as usize;
    // The brake: without it the vehicle rolls, slowly, towards the bottom of
    // the chain's cogging (its energy varies with the chain's phase round the
    // wheels), resisted only by friction.
    let brake = Brake::set(layout, data.state());
    for step in 0.. {
        for (s, side) in SIDES.into_iter().enumerate() {
            let y = data.state();
            let theta = y[layout.idler(side)[2]] - y[HULL_PITCH];
            let pressure = p.hydraulics.load_pressure(y[layout.oil_column(side)]);
            data.inputs.valve[s] = Valve::Open {
                spool_command: p.hydraulics.holding_spool(pressure)
                    + HOLD_GAIN * (theta - p.tensioner.theta0),
            };
        }
        data.inputs.drive_torque = brake.torques(layout, data.state());
        vehicle.step(&mut data)?;
        if step % check_every == 0 && data.time() > 0.5 {
            let speed = data.state()[nq..2 * nq]
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            if speed < REST_SPEED {
                break;
            }
            if data.time() > MAX_SETTLE {
                return Err(SettleError::NotAtRest {
                    seconds: MAX_SETTLE,
                    speed,
                });
            }
        }
    }
    let mut y = data.state().to_vec();
    y[nq..2 * nq].iter_mut().for_each(|v| *v = 0.0);
    for side in SIDES {
        y[layout.spool(side)] = 0.0;
    }
    Ok(y)
}

/// The settled state moved so that the hull's centre of mass is at world
/// `x` on `road`. Where the road under the vehicle is flat (within 1 mm,
/// as on the lead-in of every scenario), this is exact; elsewhere the
/// vehicle is let settle again on the road itself, with the settling damping
/// and the tensioner locked, before the run begins.
pub fn place(vehicle: &Vehicle, road: &Arc<Road>, x: f64) -> Result<Vec<f64>, SettleError> {
    place_from(vehicle, vehicle.rest_state()?, road, x)
}

/// Like [`place`], from the settled state `base` (another model's
/// [`Vehicle::rest_state`], say) instead of the vehicle's own.
pub fn place_from(
    vehicle: &Vehicle,
    base: &[f64],
    road: &Arc<Road>,
    x: f64,
) -> Result<Vec<f64>, SettleError> {
    let layout = vehicle.layout();
    let mut y = base.to_vec();
    translate(vehicle, &mut y, x - base[HULL_X], 0.0);
    let reach = 4.0; // m either side of the centre of mass: past both ends of the track
    let mut uneven = 0.0f64;
    for side in SIDES {
        let profile = road.side(side);
        for k in 0..=80 {
            let at = x - reach + 2.0 * reach * k as f64 / 80.0;
            uneven = uneven.max(profile.height(at).abs());
        }
    }
    if uneven <= 1e-3 {
        return Ok(y);
    }
    // Lift the vehicle by the highest point under it, then let it settle.
    let lift = (0..=80)
        .flat_map(|k| {
            SIDES.map(|side| {
                road.side(side)
                    .height(x - reach + 2.0 * reach * k as f64 / 80.0)
            })
        })
        .fold(f64::NEG_INFINITY, f64::max)
        .max(0.0);
    translate(vehicle, &mut y, 0.0, lift + 0.01);
    let vehicle = &*settling_model(vehicle)?;
    let mut data = Data::new(vehicle, road.clone(), y)?;
    data.set_settling_damping(SETTLING_DAMPING);
    let nq = layout.nq();
    let steps = (2.0 / vehicle.params().integration.step) as usize;
    for _ in 0..steps {
        vehicle.step(&mut data)?;
    }
    let mut y = data.state().to_vec();
    y[nq..2 * nq].iter_mut().for_each(|v| *v = 0.0);
    Ok(y)
}

/// Moves every body by (`dx`, `dz`) (m).
fn translate(vehicle: &Vehicle, y: &mut [f64], dx: f64, dz: f64) {
    let layout = vehicle.layout();
    y[HULL_X] += dx;
    y[HULL_Z] += dz;
    for side in SIDES {
        let [sx, sz, _] = layout.shoes(side);
        let [ax, az, _] = layout.arms(side);
        let [ix, iz, _] = layout.idler(side);
        let xs = (sx..sx + layout.shoes)
            .chain(ax..ax + crate::running_gear::ROAD_WHEELS)
            .chain([ix]);
        let zs = (sz..sz + layout.shoes)
            .chain(az..az + crate::running_gear::ROAD_WHEELS)
            .chain([iz]);
        for (i, k) in xs.zip(zs) {
            y[i] += dx;
            y[k] += dz;
        }
    }
}

/// The parking brake that holds `vehicle` at the settled state `y` on flat
/// ground: the chain's cogging presses on the sprockets, and the brake takes
/// that torque from the first step.
pub fn parking_brake(vehicle: &Vehicle, y: &[f64]) -> Result<Brake, SettleError> {
    let road = Arc::new(road::flat(1000.0)?);
    let mut data = Data::new(vehicle, road, y.to_vec())?;
    vehicle.probe(&mut data);
    let dy = data.rates();
    let layout = vehicle.layout();
    let nq = layout.nq();
    // With no drive, the driven shaft's net torque is the track's (through
    // the final drive, with the compliant line); the drive must supply its
    // opposite (it enters with a minus sign).
    let torques = SIDES.map(|side| {
        let input = super::drive_line::input(layout, side);
        dy[nq + input] * vehicle.mass[input]
    });
    Ok(Brake::holding(layout, y, torques))
}

/// What the static solve found.
#[derive(Debug, Clone, Serialize)]
pub struct TuneReport {
    /// e, the running offset that gives the target pretension (m).
    pub running_offset: f64,
    /// Torsion-bar preloads that hold the arms at their design angles (N m).
    pub torsion_preload: [f64; 6],
    /// Load pressure at rest (Pa).
    pub load_pressure: f64,
    /// Spool opening that holds it against leakage (m).
    pub holding_spool: f64,
    /// Mean of the five upper-span tensions at rest, left side (N).
    pub upper_tension: f64,
    /// Total ground force (N) and the vehicle's weight (N).
    pub ground_force: f64,
    pub weight: f64,
    /// Largest arm-angle error from design (rad).
    pub worst_arm_error: f64,
    /// L at rest and L0 (m).
    pub envelope_length: f64,
    pub l0: f64,
    /// Outer iterations used.
    pub iterations: usize,
}

/// Measures a settled state.
pub fn measure_state(vehicle: &Vehicle, y: &[f64]) -> Result<Measurements, SettleError> {
    let road = Arc::new(road::flat(1000.0)?);
    let mut data = Data::new(vehicle, road, y.to_vec())?;
    Ok(vehicle.measure(&mut data))
}

/// The static solve: adjusts the torsion-bar preloads (arms at their design
/// angles) and e (upper-span tension at `pretension` N) until both hold,
/// starting from `params`. Returns the tuned parameters and the report.
pub fn tune(
    mut params: VehicleParams,
    pretension: f64,
) -> Result<(VehicleParams, TuneReport), SettleError> {
    let stiffness = params.suspension.torsion_stiffness;
    let mut iteration = 0;
    let mut previous: Option<(f64, f64)> = None;
    loop {
        iteration += 1;
        let vehicle = Vehicle::new(params.clone())?;
        let y = vehicle.rest_state()?;
        let m = measure_state(&vehicle, y)?;
        let left = &m.sides[0];
        let tension = left.span_tensions.iter().sum::<f64>() / left.span_tensions.len() as f64;
        let worst = left.arm_angles.iter().fold(0.0f64, |w, a| w.max(a.abs()));
        let done =
            worst < ARM_TOLERANCE && (tension - pretension).abs() < TENSION_TOLERANCE * pretension;
        if done || iteration == MAX_TUNE_ITERATIONS {
            let pressure = left.load_pressure;
            let report = TuneReport {
                running_offset: params.track.running_offset,
                torsion_preload: params.suspension.torsion_preload,
                load_pressure: pressure,
                holding_spool: params.hydraulics.holding_spool(pressure),
                upper_tension: tension,
                ground_force: m.sides.iter().map(|s| s.ground_force[1]).sum(),
                weight: vehicle.total_mass() * params.hull.gravity,
                worst_arm_error: worst,
                envelope_length: left.envelope_length,
                l0: vehicle.l0,
                iterations: iteration,
            };
            return Ok((params, report));
        }
        // Arm angles are positive with the wheel down: a sagging arm (wheel
        // pushed up, negative angle) needs more preload.
        for (preload, angle) in params
            .suspension
            .torsion_preload
            .iter_mut()
            .zip(left.arm_angles)
        {
            *preload -= stiffness * angle;
        }
        // Tension rises with e. Once the arms are near design, a secant on
        // the last two iterations; before that (the preloads still move the
        // wheels), the estimate k_bushing · 2π / shoes of a chain stretched
        // by 2π Δe. Steps are capped at 2 mm.
        let estimate =
            params.track.bushing_stiffness * std::f64::consts::TAU / params.track.shoes as f64;
        let slope = match previous {
            Some((e, t))
                if worst < 5.0 * ARM_TOLERANCE
                    && (params.track.running_offset - e).abs() > 1e-7 =>
            {
                ((tension - t) / (params.track.running_offset - e))
                    .clamp(0.2 * estimate, 5.0 * estimate)
            }
            _ => estimate,
        };
        previous = Some((params.track.running_offset, tension));
        params.track.running_offset += ((pretension - tension) / slope).clamp(-2e-3, 2e-3);
    }
}

/// Adds a rigid-body motion of the whole vehicle to state `y`: vertical
/// velocity `heave_rate` (m/s) and pitch rate `pitch_rate` (rad/s, nose up)
/// about the hull's centre of mass. Every body gets the velocity of the
/// point of the rigid motion where it is, so nothing inside the vehicle is
/// strained by it.
pub fn add_rigid_motion(vehicle: &Vehicle, y: &mut [f64], heave_rate: f64, pitch_rate: f64) {
    let layout = vehicle.layout();
    let nq = layout.nq();
    let (xc, zc) = (y[HULL_X], y[HULL_Z]);
    y[nq + HULL_Z] += heave_rate;
    y[nq + HULL_PITCH] += pitch_rate;
    for side in SIDES {
        let [sx, sz, sa] = layout.shoes(side);
        let [ax, az, aa] = layout.arms(side);
        let [ix, iz, ia] = layout.idler(side);
        let bodies = (0..layout.shoes)
            .map(|i| (sx + i, sz + i, sa + i))
            .chain((0..crate::running_gear::ROAD_WHEELS).map(|k| (ax + k, az + k, aa + k)))
            .chain([(ix, iz, ia)]);
        for (bx, bz, ba) in bodies {
            let (dx, dz) = (y[bx] - xc, y[bz] - zc);
            y[nq + bx] -= pitch_rate * dz;
            y[nq + bz] += heave_rate + pitch_rate * dx;
            y[nq + ba] += pitch_rate;
        }
        y[nq + layout.sprocket(side)] += pitch_rate;
    }
}
