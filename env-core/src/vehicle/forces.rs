//! The vehicle's equations of motion: every force element, summed into
//! generalised forces and divided by the diagonal mass, as one pure function
//! of the state.

use std::f64::consts::TAU;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::layout::{HULL_PITCH, HULL_ROLL, HULL_X, HULL_Z};
use super::{SIDES, Vehicle, side_sign};
use crate::Side;
use crate::error::{self, ParamError};
use crate::fastmath::sin_cos;
use crate::hydraulics::{HydraulicState, Valve};
use crate::road::Road;
use crate::running_gear::{ROAD_WHEELS, ROLLERS};

type V2 = Vector2<f64>;

/// Circles a shoe can touch: road wheels 1 … 6, the idler, rollers 1 … 4.
pub const CIRCLES: usize = ROAD_WHEELS + 1 + ROLLERS;
/// Index of the idler among [`CIRCLES`].
pub const IDLER_CIRCLE: usize = ROAD_WHEELS;

/// What the controllers apply over one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Tensioner valve per side, left then right.
    pub valve: [Valve; 2],
    /// Drive torque per sprocket, positive driving the vehicle forward (N m).
    pub drive_torque: [f64; 2],
}

impl Default for Inputs {
    fn default() -> Self {
        Self {
            valve: [Valve::Locked; 2],
            drive_torque: [0.0; 2],
        }
    }
}

impl Inputs {
    /// Checks restored inputs: finite valves, and drive torques within
    /// ±`max_torque` (N m), as the speed controller clips them.
    pub fn validate(&self, max_torque: f64) -> Result<(), ParamError> {
        for (s, valve) in self.valve.iter().enumerate() {
            check_valve(&format!("inputs.valve[{s}]"), valve)?;
        }
        for (s, &torque) in self.drive_torque.iter().enumerate() {
            let field = format!("inputs.drive_torque[{s}]");
            error::finite(&field, torque)?;
            if torque.abs() > max_torque {
                return Err(error::out_of_range(
                    &field,
                    torque,
                    format!("beyond the drive's ±{max_torque} N m"),
                ));
            }
        }
        Ok(())
    }
}

/// Checks that a restored valve's spool command (m) is finite; any finite
/// command is clipped to the valve's range.
pub(crate) fn check_valve(field: &str, valve: &Valve) -> Result<(), ParamError> {
    match *valve {
        Valve::Open { spool_command } => {
            error::finite(&format!("{field}.spool_command"), spool_command)
        }
        Valve::Locked => Ok(()),
    }
}

/// Pairs close enough to touch, found from the state every few steps so that
/// each force evaluation tests only those.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Candidates {
    /// Per side: (circle, shoe) pairs for wheel–shoe contact.
    pub wheel_pairs: [Vec<(u8, u16)>; 2],
    /// Per side: joints (the pin joining shoe k to shoe k+1) near the sprocket.
    pub pins: [Vec<u16>; 2],
    /// Per side: shoes near the ground.
    pub ground_shoes: [Vec<u16>; 2],
}

impl Candidates {
    /// Checks restored lists against a vehicle with `shoes` shoes a side:
    /// every circle and shoe exists, and each list is strictly increasing,
    /// as [`Candidates::refresh`] builds them (so none is longer than the
    /// pairs there are, and none counts a contact twice).
    pub fn validate(&self, shoes: usize) -> Result<(), ParamError> {
        for (s, side) in ["left", "right"].into_iter().enumerate() {
            let pairs = self.wheel_pairs[s]
                .iter()
                .map(|&(k, i)| (usize::from(k), usize::from(i)));
            increasing(
                &format!("candidates.wheel_pairs.{side}"),
                pairs,
                (CIRCLES, shoes),
            )?;
            for (name, list) in [
                ("pins", &self.pins[s]),
                ("ground_shoes", &self.ground_shoes[s]),
            ] {
                let shoes_only = list.iter().map(|&i| (0, usize::from(i)));
                increasing(&format!("candidates.{name}.{side}"), shoes_only, (1, shoes))?;
            }
        }
        Ok(())
    }
}

/// Checks that (circle, shoe) `items` are strictly increasing, with every
/// circle below `circles` and every shoe below `shoes`.
fn increasing(
    field: &str,
    items: impl Iterator<Item = (usize, usize)>,
    (circles, shoes): (usize, usize),
) -> Result<(), ParamError> {
    let mut previous = None;
    for (j, (k, i)) in items.enumerate() {
        let reason = if k >= circles {
            Some((k, format!("circle index beyond the {circles} circles")))
        } else if i >= shoes {
            Some((i, format!("shoe index beyond the {shoes} shoes a side")))
        } else if previous.is_some_and(|p| p >= (k, i)) {
            Some((
                i,
                "out of order: the list must be strictly increasing".into(),
            ))
        } else {
            None
        };
        if let Some((value, reason)) = reason {
            return Err(error::out_of_range(
                &format!("{field}[{j}]"),
                value as f64,
                reason,
            ));
        }
        previous = Some((k, i));
    }
    Ok(())
}

/// Fraction of the settling damping applied to the hull's x.
const ROLLING_RELAX_FRACTION: f64 = 0.15;

/// Extra slack when gathering candidates (m): well over what a shoe moves
/// relative to a wheel between refreshes (at 80 km/h and the default
/// 40-step refresh, 22 m/s × 4 ms = 8.8 cm).
const CANDIDATE_MARGIN: f64 = 0.15;

/// What a force evaluation can report besides the accelerations.
#[derive(Debug, Clone, Default)]
pub struct Probe {
    /// Per side: bushing force on shoe k's front pin, pulling it towards shoe
    /// k+1 (N).
    pub bushing_force: [Vec<V2>; 2],
    /// Per side: smallest gap between each circle and any shoe's running
    /// surface among the candidates (m; negative is penetration; +∞ if none
    /// is near).
    pub wheel_gap: [[f64; CIRCLES]; 2],
    /// Per side: total normal force on each circle from the track (N).
    pub wheel_force: [[f64; CIRCLES]; 2],
    /// Per side: pins in a tooth gap, below the tip.
    pub engaged_pins: [usize; 2],
    /// Per side: pins riding on a tooth's tip instead of in a gap: the
    /// sprocket has lost engagement there.
    pub pins_on_tips: [usize; 2],
    /// Per side: total ground force on the track, (x, z) (N).
    pub ground_force: [V2; 2],
    /// Per side: torque the track puts on the sprocket (N m).
    pub sprocket_torque: [f64; 2],
    /// Energy stored in the penalty contacts, ½ k δ² summed over wheels,
    /// teeth and ground (J).
    pub contact_energy: f64,
    /// Per side: the spool displacement acting over the step (m).
    pub spool: [f64; 2],
}

/// Scratch space, rebuilt on demand; never part of the state.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// Per joint: bushing force x, z (N) and torsional torque (N m).
    joints: [Vec<f64>; 3],
    force: Vec<f64>,
}

/// The hull's pose as seen in one side's plane.
#[derive(Debug, Clone, Copy)]
pub(super) struct HullFrame {
    /// Centre of mass projected into the plane (m).
    pub(super) origin: V2,
    /// Its velocity (m/s).
    velocity: V2,
    cos: f64,
    sin: f64,
    /// Pitch rate (rad/s).
    rate: f64,
    /// ∂(plane height)/∂roll = s g/2 cos(roll) (m/rad).
    roll_lever: f64,
}

impl HullFrame {
    pub(super) fn new(vehicle: &Vehicle, q: &[f64], v: &[f64], side: Side) -> Self {
        let half_gauge = 0.5 * vehicle.params().hull.gauge * side_sign(side);
        let (roll_sin, roll_cos) = q[HULL_ROLL].sin_cos();
        let (sin, cos) = q[HULL_PITCH].sin_cos();
        Self {
            origin: V2::new(q[HULL_X], q[HULL_Z] + half_gauge * roll_sin),
            velocity: V2::new(v[HULL_X], v[HULL_Z] + half_gauge * roll_cos * v[HULL_ROLL]),
            cos,
            sin,
            rate: v[HULL_PITCH],
            roll_lever: half_gauge * roll_cos,
        }
    }
    /// A hull-frame vector turned into the world.
    pub(super) fn rotate(&self, b: V2) -> V2 {
        V2::new(
            self.cos * b.x - self.sin * b.y,
            self.sin * b.x + self.cos * b.y,
        )
    }
    /// Velocity of the hull point at world offset `r` from the origin.
    fn velocity_at(&self, r: V2) -> V2 {
        self.velocity + self.rate * perp(r)
    }
}

/// Penetration over which contact damping ramps up to its full value (m).
const DAMPING_RAMP: f64 = 5e-4;

/// A penalty contact's normal force for penetration `depth` > 0 (m) closing
/// at `rate` (m/s): k δ + c(δ) δ̇, never pulling. The damping grows linearly
/// over the first [`DAMPING_RAMP`] of penetration, so the force starts from
/// zero at first touch instead of jumping to c δ̇.
#[inline]
fn penalty(stiffness: f64, damping: f64, depth: f64, rate: f64) -> f64 {
    let ramp = (depth / DAMPING_RAMP).min(1.0);
    (stiffness * depth + ramp * damping * rate).max(0.0)
}

/// `r` turned by +90°.
#[inline]
fn perp(r: V2) -> V2 {
    V2::new(-r.y, r.x)
}

#[inline]
fn cross(a: V2, b: V2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Adds force `f` at world offset `r` from the hull's origin.
#[inline]
fn push_hull(force: &mut [f64], frame: &HullFrame, r: V2, f: V2) {
    force[HULL_X] += f.x;
    force[HULL_Z] += f.y;
    force[HULL_PITCH] += cross(r, f);
    force[HULL_ROLL] += frame.roll_lever * f.y;
}

/// Adds force `f` at offset `r` from a body's centre, to its (x, z, angle).
#[inline]
fn push_body(force: &mut [f64], [ix, iz, ia]: [usize; 3], r: V2, f: V2) {
    force[ix] += f.x;
    force[iz] += f.y;
    force[ia] += cross(r, f);
}

/// (sin, cos) of each road arm's angle, then the idler arm's.
type ArmTrig = [(f64, f64); ROAD_WHEELS + 1];

/// A circle of the running gear as the track sees it now.
#[derive(Debug, Clone, Copy)]
struct Wheel {
    centre: V2,
    velocity: V2,
    radius: f64,
    /// Where its reaction goes: an arm body's (x, z, angle), or the hull.
    body: Option<[usize; 3]>,
    /// Offset of the centre from the body's centre of mass (or from the hull
    /// origin).
    lever: V2,
}

impl Vehicle {
    /// Computes dy/dt into `dy` for state `y`, holding `inputs`, over `road`.
    ///
    /// `relax` (1/s) adds mass-proportional damping −relax · m · v to every
    /// coordinate; it is zero except when settling. With `probe`, the
    /// evaluation also reports internal forces and contact states.
    #[allow(clippy::too_many_arguments)]
    pub fn derivative(
        &self,
        y: &[f64],
        inputs: &Inputs,
        road: &Road,
        candidates: &Candidates,
        scratch: &mut Scratch,
        dy: &mut [f64],
        relax: f64,
        mut probe: Option<&mut Probe>,
    ) {
        let layout = self.layout();
        let nq = layout.nq();
        let (q, rest) = y.split_at(nq);
        let (v, h) = rest.split_at(nq);
        scratch.force.clear();
        scratch.force.extend_from_slice(&self.gravity_force);
        let force = &mut scratch.force;
        let p = self.params();

        for (s, side) in SIDES.into_iter().enumerate() {
            let frame = HullFrame::new(self, q, v, side);
            let probe = probe.as_deref_mut();
            let hydraulic = HydraulicState {
                load_pressure: h[2 * s],
                spool: h[2 * s + 1],
            };
            self.side_forces(
                side,
                &frame,
                q,
                v,
                &hydraulic,
                inputs,
                road,
                candidates,
                scratch_trig(&mut scratch.cos, &mut scratch.sin, layout.shoes),
                scratch_joints(&mut scratch.joints, layout.shoes),
                force,
                probe,
            );
        }
        self.hydraulic_rates(y, inputs, &mut dy[2 * nq..]);
        if let Some(pr) = probe {
            for (s, side) in SIDES.into_iter().enumerate() {
                let state = HydraulicState {
                    load_pressure: y[layout.load_pressure(side)],
                    spool: y[layout.spool(side)],
                };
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
            *a = (f - relax * m * v) * inverse;
        }
        // The rolling mode (hull forward, chain circulating) has only the
        // weak cogging stiffness of the chain round its wheels: damp it about
        // critically rather than heavily, or settling crawls.
        dy[nq + HULL_X] += (1.0 - ROLLING_RELAX_FRACTION) * relax * v[HULL_X];
    }
}

/// Hands out the per-joint buffers, sized for `n` joints.
fn scratch_joints(joints: &mut [Vec<f64>; 3], n: usize) -> [&mut [f64]; 3] {
    let [x, z, t] = joints;
    for b in [&mut *x, &mut *z, &mut *t] {
        b.resize(n, 0.0);
    }
    [x.as_mut_slice(), z.as_mut_slice(), t.as_mut_slice()]
}

/// Hands out the per-shoe trig buffers, sized for `n` shoes.
fn scratch_trig<'a>(
    cos: &'a mut Vec<f64>,
    sin: &'a mut Vec<f64>,
    n: usize,
) -> (&'a mut [f64], &'a mut [f64]) {
    cos.resize(n, 0.0);
    sin.resize(n, 0.0);
    (cos.as_mut_slice(), sin.as_mut_slice())
}

impl Vehicle {
    /// Forces within one side's track system (and its reactions on the hull).
    #[allow(clippy::too_many_arguments)]
    fn side_forces(
        &self,
        side: Side,
        frame: &HullFrame,
        q: &[f64],
        v: &[f64],
        hydraulic: &HydraulicState,
        inputs: &Inputs,
        road: &Road,
        candidates: &Candidates,
        (cos, sin): (&mut [f64], &mut [f64]),
        joints: [&mut [f64]; 3],
        force: &mut [f64],
        mut probe: Option<&mut Probe>,
    ) {
        let s = side as usize;
        let layout = self.layout();
        let p = self.params();
        let n = layout.shoes;
        let [sx, sz, sa] = layout.shoes(side);
        let half_pitch = 0.5 * p.track.pitch;
        crate::fastmath::sin_cos_slice(&q[sa..sa + n], sin, cos);
        let shoe = |i: usize| [sx + i, sz + i, sa + i];
        let centre = |i: usize| V2::new(q[sx + i], q[sz + i]);
        let velocity = |i: usize| V2::new(v[sx + i], v[sz + i]);
        // Velocity of the point at offset r from shoe i's centre.
        let point_velocity = |i: usize, r: V2| velocity(i) + v[sa + i] * perp(r);

        // Bushings: shoe i's front pin to shoe i+1's rear pin (radial), and
        // their relative angle (torsional). Angles run continuously round
        // the loop, so the closing joint spans one turn more.
        let tr = &p.track;
        // First every joint's force and torque (no scatter, so it
        // vectorises), then each shoe gathers its two joints.
        let [jx, jz, jt] = joints;
        // Per-coordinate slices of length n, so the loops index without
        // bounds checks and vectorise.
        let (x, z, a) = (&q[sx..sx + n], &q[sz..sz + n], &q[sa..sa + n]);
        let (vx, vz, va) = (&v[sx..sx + n], &v[sz..sz + n], &v[sa..sa + n]);
        let (cs, sn) = (&cos[..n], &sin[..n]);
        let (jx, jz, jt) = (&mut jx[..n], &mut jz[..n], &mut jt[..n]);
        let (k_r, c_r) = (tr.bushing_stiffness, tr.bushing_damping);
        let (k_t, c_t) = (tr.bushing_torsion_stiffness, tr.bushing_torsion_damping);
        for i in 0..n {
            let j = if i + 1 == n { 0 } else { i + 1 };
            // Front pin of i at c_i + p/2 t_i, rear pin of j at c_j − p/2 t_j;
            // a point at offset r moves at v + ω perp(r).
            let (rix, riz) = (half_pitch * cs[i], half_pitch * sn[i]);
            let (rjx, rjz) = (half_pitch * cs[j], half_pitch * sn[j]);
            let dx = (x[j] - rjx) - (x[i] + rix);
            let dz = (z[j] - rjz) - (z[i] + riz);
            let dvx = (vx[j] + va[j] * rjz) - (vx[i] - va[i] * riz);
            let dvz = (vz[j] - va[j] * rjx) - (vz[i] + va[i] * rix);
            jx[i] = k_r * dx + c_r * dvx;
            jz[i] = k_r * dz + c_r * dvz;
            let turn = if j == 0 { TAU } else { 0.0 };
            jt[i] = k_t * (a[j] + turn - a[i]) + c_t * (va[j] - va[i]);
        }
        {
            let (head, rest) = force.split_at_mut(sz);
            let fx = &mut head[sx..sx + n];
            let (fz, rest) = rest.split_at_mut(n);
            let fa = &mut rest[sa - sz - n..sa - sz];
            for i in 0..n {
                // Joint i pulls shoe i's front pin; joint i−1 its rear pin back.
                let k = if i == 0 { n - 1 } else { i - 1 };
                fx[i] += jx[i] - jx[k];
                fz[i] += jz[i] - jz[k];
                // Torque about the centre: front pin at +p/2 t, rear at −p/2 t.
                let (sum_x, sum_z) = (jx[i] + jx[k], jz[i] + jz[k]);
                fa[i] += half_pitch * (cs[i] * sum_z - sn[i] * sum_x) + jt[i] - jt[k];
            }
        }
        if let Some(pr) = probe.as_deref_mut() {
            pr.bushing_force[s].clear();
            pr.bushing_force[s].extend(jx.iter().zip(jz.iter()).map(|(x, z)| V2::new(*x, *z)));
        }

        let arm_trig = self.arm_trig(side, q);
        self.road_arm_forces(side, frame, q, v, &arm_trig, force);
        let wheels = self.circles(side, frame, q, v, &arm_trig);
        self.idler_forces(side, frame, q, v, &arm_trig[ROAD_WHEELS], hydraulic, force);

        // Wheel and roller on a shoe's running surface: the surface is the
        // segment from −p/2 to +p/2 along the shoe, e inside the pin line.
        let c = &p.contact;
        let e = tr.running_offset;
        if let Some(pr) = probe.as_deref_mut() {
            pr.wheel_gap[s] = [f64::INFINITY; CIRCLES];
            pr.wheel_force[s] = [0.0; CIRCLES];
        }
        for &(k, i) in &candidates.wheel_pairs[s] {
            let (k, i) = (k as usize, i as usize);
            let w = &wheels[k];
            let t = V2::new(cos[i], sin[i]);
            let inward = perp(t);
            let rel = w.centre - centre(i);
            let (u, depth) = (rel.dot(&t), rel.dot(&inward));
            let (gap, normal, along) = if u.abs() <= half_pitch {
                (depth - e - w.radius, inward, u)
            } else if depth > e {
                let along = half_pitch.copysign(u);
                let d = rel - along * t - e * inward;
                let dist_squared = d.norm_squared();
                // Most candidates miss the surface's end by far: without a
                // probe asking for the gap, skip them before the root.
                if probe.is_none() && dist_squared >= w.radius * w.radius {
                    continue;
                }
                let dist = dist_squared.sqrt();
                (dist - w.radius, d / dist, along)
            } else {
                continue;
            };
            if let Some(pr) = probe.as_deref_mut() {
                pr.wheel_gap[s][k] = pr.wheel_gap[s][k].min(gap);
            }
            if gap >= 0.0 {
                continue;
            }
            let r_shoe = along * t + e * inward;
            let closing = (point_velocity(i, r_shoe) - w.velocity).dot(&normal);
            let magnitude = penalty(c.wheel_stiffness, self.wheel_damping, -gap, closing);
            let f = magnitude * normal;
            push_body(force, shoe(i), r_shoe, -f);
            match w.body {
                Some(body) => push_body(force, body, w.lever, f),
                None => push_hull(force, frame, w.lever, f),
            }
            if let Some(pr) = probe.as_deref_mut() {
                pr.wheel_force[s][k] += magnitude;
                pr.contact_energy += 0.5 * c.wheel_stiffness * gap * gap;
            }
        }

        self.sprocket_forces(
            side,
            frame,
            q,
            v,
            inputs,
            candidates,
            (&*cos, &*sin),
            force,
            probe.as_deref_mut(),
        );
        self.ground_forces(side, q, v, road, candidates, (&*cos, &*sin), force, probe);
    }

    /// (sin, cos) of the road arms' angles, station 1 … 6, then the idler
    /// arm's: each is needed by the arm's forces and by its wheel.
    fn arm_trig(&self, side: Side, q: &[f64]) -> ArmTrig {
        let layout = self.layout();
        let aa = layout.arms(side)[2];
        let mut out = [(0.0, 1.0); ROAD_WHEELS + 1];
        for (k, t) in out.iter_mut().enumerate().take(ROAD_WHEELS) {
            *t = sin_cos(q[aa + k]);
        }
        out[ROAD_WHEELS] = sin_cos(q[layout.idler(side)[2]]);
        out
    }

    /// Road arms: pins, torsion bars, dampers and stops.
    fn road_arm_forces(
        &self,
        side: Side,
        frame: &HullFrame,
        q: &[f64],
        v: &[f64],
        arm_trig: &ArmTrig,
        force: &mut [f64],
    ) {
        let layout = self.layout();
        let sus = &self.params().suspension;
        let (pitch, pitch_rate) = (q[HULL_PITCH], v[HULL_PITCH]);
        let [ax, az, aa] = layout.arms(side);
        let arm = &self.road_arm;
        let design = self.arm_design_angle;
        let design_sin = design.sin();
        for k in 0..ROAD_WHEELS {
            let body = [ax + k, az + k, aa + k];
            let c = V2::new(q[ax + k], q[az + k]);
            let cv = V2::new(v[ax + k], v[az + k]);
            let (angle, rate) = (q[aa + k], v[aa + k]);
            let (angle_sin, angle_cos) = arm_trig[k];
            let dir = V2::new(angle_cos, angle_sin);
            self.pin_to_hull(
                frame,
                body,
                c,
                cv,
                rate,
                -arm.pivot_to_cm * dir,
                self.arm_pivots[k],
                force,
            );
            // All act between arm and hull, on the angle relative to the hull.
            let relative = angle - pitch;
            let (relative_sin, relative_cos) = sin_cos(relative);
            let relative_rate = rate - pitch_rate;
            let mut torque = -sus.torsion_stiffness * (relative - design) + sus.torsion_preload[k]
                - sus.torsion_damping * relative_rate;
            let horizontal_lever = arm.length * relative_cos;
            if sus.shock_stations[k] {
                torque -= sus.shock_damping * horizontal_lever * horizontal_lever * relative_rate;
            }
            // Wheel travel above the design position, in the hull frame; the
            // stop force acts at the wheel, so its torque is force × lever.
            let travel = arm.length * (relative_sin - design_sin);
            let over = if travel > sus.bump_travel {
                travel - sus.bump_travel
            } else if travel < -sus.rebound_travel {
                travel + sus.rebound_travel
            } else {
                0.0
            };
            torque -= sus.stop_stiffness * over * horizontal_lever;
            force[aa + k] += torque;
            force[HULL_PITCH] -= torque;
        }
    }

    /// The circles the track can touch, where they are and how fast they move.
    fn circles(
        &self,
        side: Side,
        frame: &HullFrame,
        q: &[f64],
        v: &[f64],
        arm_trig: &ArmTrig,
    ) -> [Wheel; CIRCLES] {
        let layout = self.layout();
        let p = self.params();
        let [ax, az, aa] = layout.arms(side);
        let on_arm = |body: [usize; 3], arm: &super::ArmBody, radius: f64, k: usize| {
            let [x, z, a] = body;
            let (a_sin, a_cos) = arm_trig[k];
            let lever = (arm.length - arm.pivot_to_cm) * V2::new(a_cos, a_sin);
            Wheel {
                centre: V2::new(q[x], q[z]) + lever,
                velocity: V2::new(v[x], v[z]) + v[a] * perp(lever),
                radius,
                body: Some(body),
                lever,
            }
        };
        let road_wheel = p.running_gear.road_wheel_radius;
        let mut wheels = [on_arm([ax, az, aa], &self.road_arm, road_wheel, 0); CIRCLES];
        for (k, w) in wheels.iter_mut().enumerate().take(ROAD_WHEELS).skip(1) {
            *w = on_arm([ax + k, az + k, aa + k], &self.road_arm, road_wheel, k);
        }
        wheels[IDLER_CIRCLE] = on_arm(
            layout.idler(side),
            &self.idler_arm,
            p.running_gear.idler_radius,
            ROAD_WHEELS,
        );
        for (m, b) in self.roller_centres.iter().enumerate() {
            let r = frame.rotate(*b);
            wheels[IDLER_CIRCLE + 1 + m] = Wheel {
                centre: frame.origin + r,
                velocity: frame.velocity_at(r),
                radius: p.running_gear.roller_radius,
                body: None,
                lever: r,
            };
        }
        wheels
    }

    /// The bushing that pins a body's point (offset `r` from its centre `c`)
    /// to the hull point `pivot` (hull frame).
    #[allow(clippy::too_many_arguments)]
    fn pin_to_hull(
        &self,
        frame: &HullFrame,
        body: [usize; 3],
        c: V2,
        cv: V2,
        rate: f64,
        r: V2,
        pivot: V2,
        force: &mut [f64],
    ) {
        let sus = &self.params().suspension;
        let hull_r = frame.rotate(pivot);
        let d = (frame.origin + hull_r) - (c + r);
        let dv = frame.velocity_at(hull_r) - (cv + rate * perp(r));
        let f = sus.pivot_stiffness * d + sus.pivot_damping * dv;
        push_body(force, body, r, f);
        push_hull(force, frame, hull_r, -f);
    }

    /// The idler arm: its pin, stroke stops and the cylinder torque (eq. 18).
    #[allow(clippy::too_many_arguments)]
    fn idler_forces(
        &self,
        side: Side,
        frame: &HullFrame,
        q: &[f64],
        v: &[f64],
        &(ia_sin, ia_cos): &(f64, f64),
        hydraulic: &HydraulicState,
        force: &mut [f64],
    ) {
        let layout = self.layout();
        let p = self.params();
        let t = &p.tensioner;
        let body = layout.idler(side);
        let [ix, iz, ia] = body;
        let c = V2::new(q[ix], q[iz]);
        let cv = V2::new(v[ix], v[iz]);
        let dir = V2::new(ia_cos, ia_sin);
        self.pin_to_hull(
            frame,
            body,
            c,
            cv,
            v[ia],
            -self.idler_arm.pivot_to_cm * dir,
            self.idler_pivot,
            force,
        );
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
    /// (p_L and spool rates per side, left then right).
    pub fn hydraulic_rates(&self, y: &[f64], inputs: &Inputs, out: &mut [f64]) {
        let layout = self.layout();
        let nq = layout.nq();
        let p = self.params();
        for (s, side) in SIDES.into_iter().enumerate() {
            let ia = layout.idler(side)[2];
            let theta = y[ia] - y[HULL_PITCH];
            let theta_rate = y[nq + ia] - y[nq + HULL_PITCH];
            let state = HydraulicState {
                load_pressure: y[layout.load_pressure(side)],
                spool: y[layout.spool(side)],
            };
            let rates = p.hydraulics.rates(
                &state,
                inputs.valve[s],
                p.tensioner.cylinder_velocity(theta, theta_rate),
            );
            out[2 * s] = rates.load_pressure;
            out[2 * s + 1] = rates.spool;
        }
    }
}

impl Vehicle {
    /// The sprocket: drive torque, and its teeth on the pins.
    ///
    /// Each tooth gap is a V notch seated on the pitch circle: in the gap's
    /// frame (s along the pitch circle, ρ radially out from it) the flanks
    /// are the lines |s| = clearance + ρ tan(flank angle), so the gap's flat
    /// bottom lets a stretched chain's pins seat off-centre, and the teeth between the
    /// notches end in a tip land at ρ = tooth height. A pin is pushed back
    /// along the flank normal by its penetration, out of the root if ρ < 0,
    /// or out radially if it sits on a tip; all are penalty springs with
    /// damping. A pin beyond the tips feels nothing.
    #[allow(clippy::too_many_arguments)]
    fn sprocket_forces(
        &self,
        side: Side,
        frame: &HullFrame,
        q: &[f64],
        v: &[f64],
        inputs: &Inputs,
        candidates: &Candidates,
        (cos, sin): (&[f64], &[f64]),
        force: &mut [f64],
        mut probe: Option<&mut Probe>,
    ) {
        let s = side as usize;
        let layout = self.layout();
        let p = self.params();
        let c = &p.contact;
        let n = layout.shoes;
        let [sx, sz, sa] = layout.shoes(side);
        let half_pitch = 0.5 * p.track.pitch;
        let spin = layout.sprocket(side);
        let (alpha, alpha_rate) = (q[spin], v[spin]);
        // Forward drive turns the rear sprocket clockwise (negative angle).
        force[spin] -= inputs.drive_torque[s];
        force[HULL_PITCH] += inputs.drive_torque[s];

        let hub_r = frame.rotate(self.sprocket_centre);
        let hub = frame.origin + hub_r;
        let hub_velocity = frame.velocity_at(hub_r);
        let pitch_radius = p.running_gear.sprocket_radius;
        let gap_angle = TAU / p.running_gear.sprocket_teeth as f64;
        let (flank_sin, flank_cos) = c.flank_angle.sin_cos();
        let flank_tan = flank_sin / flank_cos;
        let (mut engaged, mut on_tips) = (0, 0);
        let mut track_torque = 0.0;
        for &k in &candidates.pins[s] {
            let i = k as usize;
            let j = if i + 1 == n { 0 } else { i + 1 };
            let ri = half_pitch * V2::new(cos[i], sin[i]);
            let rj = -half_pitch * V2::new(cos[j], sin[j]);
            let pin =
                0.5 * (V2::new(q[sx + i], q[sz + i]) + ri + V2::new(q[sx + j], q[sz + j]) + rj);
            let pin_velocity = 0.5
                * (V2::new(v[sx + i], v[sz + i])
                    + v[sa + i] * perp(ri)
                    + V2::new(v[sx + j], v[sz + j])
                    + v[sa + j] * perp(rj));
            let r = pin - hub;
            let dist = r.norm();
            let rho = dist - pitch_radius;
            if rho >= c.tooth_height || dist == 0.0 {
                continue;
            }
            let radial = r / dist;
            let tangential = perp(radial);
            let relative = pin_velocity - (hub_velocity + alpha_rate * perp(r));
            let (v_rho, v_s) = (relative.dot(&radial), relative.dot(&tangential));
            // s: the pin's offset from the nearest gap, as arc on the pitch
            // circle; ∂s/∂(pin position) = (r_p / dist) along the tangent.
            let turn = r.y.atan2(r.x) - alpha;
            let offset = turn - gap_angle * (turn / gap_angle).round();
            let s_arc = pitch_radius * offset;
            let s_gain = pitch_radius / dist;
            let (mut f_s, mut f_rho) = (0.0, 0.0);
            let mut stored = 0.0;
            if rho < 0.0 {
                f_rho += penalty(c.tooth_stiffness, self.tooth_damping, -rho, -v_rho);
                stored += 0.5 * c.tooth_stiffness * rho * rho;
            }
            // Into the flank, or down onto the tooth's tip land: whichever
            // penetration is smaller is the contact (so a pin arriving off a
            // gap lands on the tip and is pushed out, not slammed sideways).
            let above = if rho > 0.0 { 1.0 } else { 0.0 };
            let flank_depth =
                (s_arc.abs() - c.tooth_clearance - above * rho * flank_tan) * flank_cos;
            let tip_depth = c.tooth_height - rho;
            let on_tip = flank_depth > tip_depth;
            if on_tip {
                let magnitude = penalty(c.tooth_stiffness, self.tooth_damping, tip_depth, -v_rho);
                f_rho += magnitude;
                stored += 0.5 * c.tooth_stiffness * tip_depth * tip_depth;
                on_tips += 1;
            } else {
                engaged += 1;
                if flank_depth > 0.0 {
                    // The force is −k depth ∇depth, ∇depth = (sign s · s_gain cos φ,
                    // −sin φ above the seat) along (tangent, radius).
                    let sign = s_arc.signum();
                    let closing = sign * s_gain * flank_cos * v_s - above * flank_sin * v_rho;
                    let magnitude =
                        penalty(c.tooth_stiffness, self.tooth_damping, flank_depth, closing);
                    f_s -= magnitude * sign * s_gain * flank_cos;
                    f_rho += magnitude * above * flank_sin;
                    stored += 0.5 * c.tooth_stiffness * flank_depth * flank_depth;
                }
            }
            if let Some(pr) = probe.as_deref_mut() {
                pr.contact_energy += stored;
            }
            let f = f_s * tangential + f_rho * radial;
            push_body(force, [sx + i, sz + i, sa + i], ri, 0.5 * f);
            push_body(force, [sx + j, sz + j, sa + j], rj, 0.5 * f);
            force[spin] -= cross(r, f);
            track_torque -= cross(r, f);
            push_hull(force, frame, hub_r, -f);
        }
        if let Some(pr) = probe {
            pr.engaged_pins[s] = engaged;
            pr.pins_on_tips[s] = on_tips;
            pr.sprocket_torque[s] = track_torque;
        }
    }

    /// Shoe ground faces on the road: two penalty points a shoe, normal to
    /// the local road slope, with Coulomb friction regularised linearly over
    /// `friction_regularisation` of sliding speed (widened where the slope
    /// would pass `friction_max_slope`).
    #[allow(clippy::too_many_arguments)]
    fn ground_forces(
        &self,
        side: Side,
        q: &[f64],
        v: &[f64],
        road: &Road,
        candidates: &Candidates,
        (cos, sin): (&[f64], &[f64]),
        force: &mut [f64],
        mut probe: Option<&mut Probe>,
    ) {
        let s = side as usize;
        let layout = self.layout();
        let p = self.params();
        let c = &p.contact;
        let profile = road.side(side);
        let [sx, sz, sa] = layout.shoes(side);
        let mut total = V2::zeros();
        let inverse_regularisation = 1.0 / c.friction_regularisation;
        for &k in &candidates.ground_shoes[s] {
            let i = k as usize;
            let t = V2::new(cos[i], sin[i]);
            let out = -perp(t) * p.track.ground_offset;
            let centre = V2::new(q[sx + i], q[sz + i]);
            let velocity = V2::new(v[sx + i], v[sz + i]);
            for along in [-c.ground_point_offset, c.ground_point_offset] {
                let r = along * t + out;
                let point = centre + r;
                let (height, slope) = profile.sample(point.x);
                let below = height + self.ground_level - point.y;
                if below <= 0.0 {
                    continue;
                }
                let inverse_norm = 1.0 / (1.0 + slope * slope).sqrt();
                let normal = V2::new(-slope, 1.0) * inverse_norm;
                let tangent = V2::new(1.0, slope) * inverse_norm;
                let depth = below * inverse_norm;
                let point_velocity = velocity + v[sa + i] * perp(r);
                let closing = -point_velocity.dot(&normal);
                let f_n = penalty(c.ground_stiffness, self.ground_damping, depth, closing);
                // −μ F_n clamp(v / v_reg), with the slope μ F_n / v_reg capped.
                let coulomb = c.friction * f_n;
                let slope_at_zero = (coulomb * inverse_regularisation).min(c.friction_max_slope);
                let f_t = -(point_velocity.dot(&tangent) * slope_at_zero).clamp(-coulomb, coulomb);
                let f = f_n * normal + f_t * tangent;
                push_body(force, [sx + i, sz + i, sa + i], r, f);
                total += f;
                if let Some(pr) = probe.as_deref_mut() {
                    pr.contact_energy += 0.5 * c.ground_stiffness * depth * depth;
                }
            }
        }
        if let Some(pr) = probe {
            pr.ground_force[s] = total;
        }
    }
}

impl Candidates {
    /// Gathers, for state `y`, every pair that could touch before the next
    /// refresh: shoes within the margin of a circle, pins within the
    /// sprocket's tooth tips, shoes within reach of the ground.
    pub fn refresh(&mut self, vehicle: &Vehicle, y: &[f64], road: &Road) {
        let layout = vehicle.layout();
        let nq = layout.nq();
        let (q, v) = (&y[..nq], &y[nq..2 * nq]);
        let p = vehicle.params();
        let half_pitch = 0.5 * p.track.pitch;
        let e = p.track.running_offset;
        let n = layout.shoes;
        for (s, side) in SIDES.into_iter().enumerate() {
            let frame = HullFrame::new(vehicle, q, v, side);
            let wheels = vehicle.circles(side, &frame, q, v, &vehicle.arm_trig(side, q));
            let [sx, sz, sa] = layout.shoes(side);
            let shoe = |i: usize| V2::new(q[sx + i], q[sz + i]);
            let pairs = &mut self.wheel_pairs[s];
            pairs.clear();
            for (k, w) in wheels.iter().enumerate() {
                let reach = w.radius + e + half_pitch + CANDIDATE_MARGIN;
                for i in 0..n {
                    if (shoe(i) - w.centre).norm_squared() < reach * reach {
                        pairs.push((k as u8, i as u16));
                    }
                }
            }
            let hub = frame.origin + frame.rotate(vehicle.sprocket_centre);
            let reach = p.running_gear.sprocket_radius + p.contact.tooth_height + CANDIDATE_MARGIN;
            self.pins[s].clear();
            for i in 0..n {
                let pin = shoe(i) + half_pitch * V2::new(q[sa + i].cos(), q[sa + i].sin());
                if (pin - hub).norm_squared() < reach * reach {
                    self.pins[s].push(i as u16);
                }
            }
            let profile = road.side(side);
            let reach = p.track.ground_offset + half_pitch + CANDIDATE_MARGIN;
            self.ground_shoes[s].clear();
            for i in 0..n {
                let c = shoe(i);
                if c.y - (profile.height(c.x) + vehicle.ground_level) < reach {
                    self.ground_shoes[s].push(i as u16);
                }
            }
        }
    }
}
