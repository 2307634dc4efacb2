//! The idler arm and the tensioner cylinder: the arm pinned to the hull at
//! P0, its stroke stops, the cylinder's torque on it, and the hydraulic
//! states' rates.
//!
//! Frame: world side plane; θ is the arm's angle relative to the hull
//! (a − pitch). The cylinder force is F_p = p_L A (eq. 7), acting on the arm
//! as the torque m_d = F_p l_ef (eq. 18, through dL1/dθ of eq. 1), less a
//! stiff penalty k_stop (θ − θ_limit) beyond the arm's travel; its
//! reaction goes to the hull. The oil column and the spool follow eqs 3
//! and 5–8 ([`crate::hydraulics`]), driven by the cylinder's velocity
//! dL1/dt from the arm's rate.

use nalgebra::Vector2;

use super::suspension::PinnedPoint;
use super::{Inputs, SideView};
use crate::vehicle::layout::HULL_PITCH;
use crate::vehicle::{SIDES, Vehicle};

type V2 = Vector2<f64>;

impl Vehicle {
    /// The idler arm: its pin, stroke stops and the cylinder torque (eq. 18).
    pub(super) fn idler_forces(
        &self,
        at: &SideView,
        &(ia_sin, ia_cos): &(f64, f64),
        force: &mut [f64],
    ) {
        let (side, frame, q, v, hydraulic) = (at.side, &at.frame, at.q, at.v, &at.hydraulic);
        let layout = self.layout();
        let p = self.params();
        let t = &p.tensioner;
        let body = layout.idler(side);
        let [ix, iz, ia] = body;
        let c = V2::new(q[ix], q[iz]);
        let cv = V2::new(v[ix], v[iz]);
        let dir = V2::new(ia_cos, ia_sin);
        let pinned = PinnedPoint {
            body,
            centre: c,
            velocity: cv,
            rate: v[ia],
            offset: -self.idler_arm.pivot_to_cm * dir,
        };
        self.pin_to_hull(frame, &pinned, self.idler_pivot, force);
        let theta = q[ia] - q[HULL_PITCH];
        let (lo, hi) = t.theta_range();
        let over = if theta > hi {
            theta - hi
        } else if theta < lo {
            theta - lo
        } else {
            0.0
        };
        // eqs 7 and 18: F_p = p_L A, torque F_p dL1/dθ on the arm.
        let torque = t.arm_torque(theta, p.hydraulics.cylinder_force(hydraulic.load_pressure))
            - p.idler_arm.stop_stiffness * over;
        force[ia] += torque;
        force[HULL_PITCH] -= torque;
    }

    /// The hydraulic states' rates for state `y` (eqs 3, 5–8), into `out`
    /// (the oil column's and the spool's rates per side, left then right).
    pub fn hydraulic_rates(&self, y: &[f64], inputs: &Inputs, out: &mut [f64]) {
        let layout = self.layout();
        let nq = layout.nq();
        let p = self.params();
        for (s, side) in SIDES.into_iter().enumerate() {
            let ia = layout.idler(side)[2];
            let theta = y[ia] - y[HULL_PITCH];
            let theta_rate = y[nq + ia] - y[nq + HULL_PITCH];
            let state = p
                .hydraulics
                .state(y[layout.oil_column(side)], y[layout.spool(side)]);
            let rates = p.hydraulics.rates(
                &state,
                inputs.valve[s],
                p.tensioner.cylinder_velocity(theta, theta_rate),
            );
            out[2 * s] = rates.column;
            out[2 * s + 1] = rates.spool;
        }
    }
}
