//! The vehicle's mechanical energy: kinetic, gravitational, and every
//! spring's (bushings, pins, torsion bars, stops, contacts, the oil column).
//! With damping, friction and drive switched off and the valves locked, it
//! is conserved; the tests use it to check the force model and the
//! integrators.

use std::f64::consts::TAU;

use nalgebra::Vector2;

use super::data::Data;
use super::forces::frame::HullFrame;
use super::layout::{HULL_PITCH, HULL_Z};
use super::{SIDES, Vehicle};
use crate::running_gear::ROAD_WHEELS;

type V2 = Vector2<f64>;

/// Energy split by kind (J).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// ½ Σ m v² over every coordinate.
    pub kinetic: f64,
    /// Σ m g z.
    pub gravity: f64,
    /// Track bushings, radial and torsional.
    pub bushings: f64,
    /// Arm pins, torsion bars and stops.
    pub suspension: f64,
    /// The oil column: Vt p_L² / (8 βe) a side.
    pub oil: f64,
    /// Penalty contacts: wheels, teeth, ground.
    pub contacts: f64,
    /// The compliant drive line's final-drive springs, ½ k δ² a side (the
    /// engine sides' ½ J_e ψ̇² is in `kinetic`); 0 with the rigid line.
    pub final_drive: f64,
}

impl Energy {
    /// The sum of all parts (J).
    pub fn total(&self) -> f64 {
        self.kinetic
            + self.gravity
            + self.bushings
            + self.suspension
            + self.oil
            + self.contacts
            + self.final_drive
    }
}

impl Vehicle {
    /// The energy of `data`'s state on its road. It probes `data`
    /// ([`Vehicle::probe`]) for the contacts' energy, summed over the
    /// probe's candidate pairs as the forces are.
    pub fn energy(&self, data: &mut Data) -> Energy {
        self.probe(data);
        let y = data.state();
        let layout = self.layout();
        let nq = layout.nq();
        let (q, v) = (&y[..nq], &y[nq..2 * nq]);
        let p = self.params();
        let g = p.hull.gravity;
        let mut e = Energy {
            kinetic: 0.5 * (0..nq).map(|i| self.mass[i] * v[i] * v[i]).sum::<f64>(),
            gravity: self.mass[HULL_Z] * g * q[HULL_Z],
            ..Energy::default()
        };
        // Contact springs: the force kernels sum their ½ k δ² as they go.
        e.contacts = data.probe().contact_energy;
        let tr = &p.track;
        let half_pitch = 0.5 * tr.pitch;
        for side in SIDES {
            let [sx, sz, sa] = layout.shoes(side);
            let n = layout.shoes;
            for i in 0..n {
                e.gravity += self.mass[sz + i] * g * q[sz + i];
                let j = (i + 1) % n;
                let front = V2::new(q[sx + i], q[sz + i])
                    + half_pitch * V2::new(q[sa + i].cos(), q[sa + i].sin());
                let rear = V2::new(q[sx + j], q[sz + j])
                    - half_pitch * V2::new(q[sa + j].cos(), q[sa + j].sin());
                e.bushings += 0.5 * tr.bushing_stiffness * (rear - front).norm_squared();
                let turn = if j == 0 { TAU } else { 0.0 };
                let rel = q[sa + j] + turn - q[sa + i];
                e.bushings += 0.5 * tr.bushing_torsion_stiffness * rel * rel;
            }
            let frame = HullFrame::new(self, q, v, side);
            let pin = |c: V2, r: V2, pivot: V2| {
                let d = (frame.origin + frame.rotate(pivot)) - (c + r);
                0.5 * p.suspension.pivot_stiffness * d.norm_squared()
            };
            let [ax, az, aa] = layout.arms(side);
            let sus = &p.suspension;
            for k in 0..ROAD_WHEELS {
                let dir = V2::new(q[aa + k].cos(), q[aa + k].sin());
                e.suspension += pin(
                    V2::new(q[ax + k], q[az + k]),
                    -self.road_arm.pivot_to_cm * dir,
                    self.arm_pivots[k],
                );
                e.gravity += self.mass[az + k] * g * q[az + k];
                let rel = q[aa + k] - q[HULL_PITCH] - self.arm_design_angle;
                e.suspension +=
                    0.5 * sus.torsion_stiffness * rel * rel - sus.torsion_preload[k] * rel;
                let travel = self.road_arm.length
                    * ((q[aa + k] - q[HULL_PITCH]).sin() - self.arm_design_angle.sin());
                let over =
                    (travel - sus.bump_travel).max(0.0) + (travel + sus.rebound_travel).min(0.0);
                e.suspension += 0.5 * sus.stop_stiffness * over * over;
            }
            let [ix, iz, ia] = layout.idler(side);
            e.gravity += self.mass[iz] * g * q[iz];
            let dir = V2::new(q[ia].cos(), q[ia].sin());
            e.suspension += pin(
                V2::new(q[ix], q[iz]),
                -self.idler_arm.pivot_to_cm * dir,
                self.idler_pivot,
            );
            let theta = q[ia] - q[HULL_PITCH];
            let (lo, hi) = p.tensioner.theta_range();
            let over = (theta - hi).max(0.0) + (theta - lo).min(0.0);
            e.suspension += 0.5 * p.idler_arm.stop_stiffness * over * over;
            let pressure = p.hydraulics.load_pressure(y[layout.oil_column(side)]);
            e.oil += p.hydraulics.oil_energy(pressure);
            if layout.compliant_drive {
                let (twist, _) = super::drive_line::twist(layout, q, v, side);
                e.final_drive += 0.5 * p.drive.final_drive.stiffness * twist * twist;
            }
        }
        e
    }
}
