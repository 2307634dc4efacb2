//! The vehicle's equations of motion: every force element, summed into
//! generalised forces and divided by the diagonal mass. Every evaluation is
//! a stage `(&Vehicle, &mut Data)`: [`Vehicle::derivative`] for the
//! integrators, [`Vehicle::probe`] to report at the current state. One file
//! per force element:
//!
//! - `bushings`: the track's rubber bushings;
//! - `suspension`: road arms, torsion bars, shocks, stops;
//! - `idler`: the idler arm, the cylinder torque (eq. 18) and the hydraulic
//!   rates (eqs 3, 5–8);
//! - `wheels`: wheel–, idler– and roller–shoe contact;
//! - `sprocket`: drive torque and tooth–pin contact;
//! - `final_drive`: the drive torque through the rigid or compliant drive
//!   line, called by `sprocket`;
//! - `tooth_profile`: the arc tooth profile and a pin on it;
//! - `ground`: shoe–ground contact with friction;
//! - `candidates`: the broad phase that lists the pairs each evaluation
//!   tests;
//! - `frame`: the hull's pose per side, the penalty law and the force
//!   scatter they share.
//!
//! Per side the elements run in a fixed order (bushings, road arms, idler,
//! wheels, sprocket, ground): floating-point sums depend on it.

mod bushings;
mod candidates;
mod final_drive;
pub(super) mod frame;
mod ground;
mod idler;
mod sprocket;
mod suspension;
mod tooth_profile;
mod wheels;

pub use candidates::Candidates;
use frame::HullFrame;
pub(super) use ground::GroundPoint;
pub use tooth_profile::{ArcContact, ArcGeometry, Feature, ToothArcs, ToothProfile};

use super::data::{Data, Probe, Scratch};
use super::layout::HULL_X;
use super::params::FrictionUpdate;
use super::{Inputs, SIDES, Vehicle};
use crate::Side;
use crate::hydraulics::HydraulicState;
use crate::road::Road;
use crate::running_gear::{ROAD_WHEELS, ROLLERS};

/// Circles a shoe can touch: road wheels 1 … 6, the idler, rollers 1 … 4.
pub const CIRCLES: usize = ROAD_WHEELS + 1 + ROLLERS;
/// Index of the idler among [`CIRCLES`].
pub const IDLER_CIRCLE: usize = ROAD_WHEELS;

/// Fraction of the settling damping applied to the hull's x.
const HULL_X_SETTLING_FRACTION: f64 = 0.15;

/// What every force element of one side reads: the state, the inputs, the
/// road, the contact candidates to test, and what the evaluation derived
/// for the side before the elements run.
pub(super) struct SideView<'a> {
    pub(super) side: Side,
    /// The hull's pose in the side's plane.
    pub(super) frame: HullFrame,
    /// Positions and velocities, [`super::Layout`]'s q and v.
    pub(super) q: &'a [f64],
    pub(super) v: &'a [f64],
    /// The side's tensioner unit.
    pub(super) hydraulic: HydraulicState,
    pub(super) inputs: &'a Inputs,
    pub(super) road: &'a Road,
    pub(super) candidates: &'a Candidates,
    /// cos and sin of each of the side's shoe angles.
    pub(super) cos: &'a [f64],
    pub(super) sin: &'a [f64],
    /// The side's ground-point deflections ([`Data::bristles`]).
    pub(super) bristles: &'a [f64],
}

/// Where the force elements add their results: the generalised forces and,
/// when probing, the report.
pub(super) struct Output<'a> {
    pub(super) force: &'a mut [f64],
    pub(super) probe: Option<&'a mut Probe>,
    /// The side's ground points as the stepping evaluated them, for the
    /// elastic friction's update; none when probing.
    pub(super) ground_points: Option<&'a mut [GroundPoint]>,
}

impl Vehicle {
    /// dy/dt at `data`'s state into its rates, holding its inputs, testing
    /// the stepping's contact candidates: the stage every integrator step
    /// calls. While settling, the data's settling damping adds −c m v to
    /// every coordinate (less on the hull's x).
    pub fn derivative(&self, data: &mut Data) {
        self.evaluate(data, false);
    }

    /// Evaluates the forces at `data`'s current state with its inputs, on
    /// candidates of the probe's own gathered afresh, and reports internal
    /// forces and contact states ([`Data::probe`]) besides dy/dt
    /// ([`Data::rates`]). Never changes what the stepping uses.
    pub fn probe(&self, data: &mut Data) {
        data.probe_candidates.refresh(self, &data.y, &data.road);
        self.evaluate(data, true);
    }

    fn evaluate(&self, data: &mut Data, probing: bool) {
        let Data {
            road,
            y,
            bristles,
            inputs,
            settling_damping,
            candidates,
            dy,
            probe_candidates,
            probe,
            scratch,
            ..
        } = data;
        let (candidates, mut probe) = if probing {
            probe.contact_energy = 0.0;
            (&*probe_candidates, Some(probe))
        } else {
            (&*candidates, None)
        };
        let settling = *settling_damping;
        let layout = self.layout();
        let nq = layout.nq();
        dy.resize(layout.state_len(), 0.0);
        let (q, rest) = y.split_at(nq);
        let (v, h) = rest.split_at(nq);
        let Scratch {
            cos,
            sin,
            joints,
            force,
            ground_points,
        } = scratch;
        force.clear();
        force.extend_from_slice(&self.gravity_force);
        let n = layout.shoes;
        for b in [&mut *cos, &mut *sin].into_iter().chain(joints.iter_mut()) {
            b.resize(n, 0.0);
        }
        let p = self.params();
        let elastic = p.integration.friction == FrictionUpdate::Elastic;
        if elastic && !probing {
            ground_points.clear();
            ground_points.resize(4 * n, GroundPoint::default());
        }

        for (s, side) in SIDES.into_iter().enumerate() {
            let sa = layout.shoes(side)[2];
            crate::fastmath::sin_cos_slice(&q[sa..sa + n], sin, cos);
            let at = SideView {
                side,
                frame: HullFrame::new(self, q, v, side),
                q,
                v,
                hydraulic: p.hydraulics.state(h[2 * s], h[2 * s + 1]),
                inputs,
                road,
                candidates,
                cos,
                sin,
                bristles: &bristles[2 * n * s..2 * n * (s + 1)],
            };
            let mut out = Output {
                force,
                probe: probe.as_deref_mut(),
                ground_points: (elastic && !probing)
                    .then(|| &mut ground_points[2 * n * s..2 * n * (s + 1)]),
            };
            self.side_forces(&at, joints, &mut out);
        }
        self.hydraulic_rates(y, inputs, &mut dy[2 * nq..]);
        if let Some(pr) = probe {
            for (s, side) in SIDES.into_iter().enumerate() {
                let state = p
                    .hydraulics
                    .state(y[layout.oil_column(side)], y[layout.spool(side)]);
                pr.spool[s] = p.hydraulics.spool(&state, inputs.valve[s]);
            }
        }

        let (dq, dv) = dy[..2 * nq].split_at_mut(nq);
        dq.copy_from_slice(v);
        for (((a, f), v), (m, inverse)) in dv
            .iter_mut()
            .zip(force.iter())
            .zip(v)
            .zip(self.mass.iter().zip(&self.inverse_mass))
        {
            *a = (f - settling * m * v) * inverse;
        }
        // The rolling mode (hull forward, chain circulating) has only the
        // weak cogging stiffness of the chain round its wheels: damp it about
        // critically rather than heavily, or settling crawls.
        dy[nq + HULL_X] += (1.0 - HULL_X_SETTLING_FRACTION) * settling * v[HULL_X];
    }

    /// Forces within one side's track system (and its reactions on the
    /// hull), element by element.
    fn side_forces(&self, at: &SideView, joints: &mut [Vec<f64>; 3], out: &mut Output) {
        self.bushing_forces(at, joints, out);
        let arm_trig = self.arm_trig(at.side, at.q);
        self.road_arm_forces(at, &arm_trig, out.force);
        let wheels = self.circles(at.side, &at.frame, at.q, at.v, &arm_trig);
        self.idler_forces(at, &arm_trig[ROAD_WHEELS], out.force);
        self.wheel_contacts(at, &wheels, out);
        self.sprocket_forces(at, out);
        self.ground_forces(at, out);
    }
}
