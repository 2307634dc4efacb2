//! Wheel–shoe contact: the road wheels, the idler and the support rollers
//! (the "circles") on the shoes' running surfaces.
//!
//! Frame: world side plane. A shoe's running surface is the segment from
//! −p/2 to +p/2 along the shoe, e (the running offset) inside its pin line;
//! a circle of radius R touches it where the distance from its centre to
//! the segment is below R. The normal force is a penalty
//! F = k δ + c(δ) δ̇ ([`super::frame::penalty`]) along the contact normal,
//! on the shoe and, in reaction, on the arm carrying the wheel (or on the
//! hull for a roller). Tangentially the contact is frictionless: wheel spin
//! is not modelled ([`crate::vehicle::rubber`] estimates what it would
//! add). The paper uses the same elastic-damping contact (Lee et al. 1998,
//! its section 3); stiffness and damping ratio: vehicle.md, "wheel–shoe
//! normal". With `contact.running_gear = "rubber"` the road wheels instead
//! press a rubber tyre's patch on the shoe ([`crate::vehicle::rubber::Tyre`]);
//! idler and rollers keep the penalty.

use nalgebra::Vector2;

use super::frame::{HullFrame, penalty, perp, push_body, push_hull};
use super::suspension::ArmTrig;
use super::{CIRCLES, IDLER_CIRCLE, Output, SideView};
use crate::Side;
use crate::running_gear::ROAD_WHEELS;
use crate::vehicle::{ArmBody, Vehicle};

type V2 = Vector2<f64>;

/// A circle of the running gear as the track sees it now.
#[derive(Debug, Clone, Copy)]
pub(super) struct Wheel {
    pub(super) centre: V2,
    velocity: V2,
    pub(super) radius: f64,
    /// Where its reaction goes: an arm body's (x, z, angle), or the hull.
    body: Option<[usize; 3]>,
    /// Offset of the centre from the body's centre of mass (or from the hull
    /// origin).
    lever: V2,
}

impl Vehicle {
    /// The circles the track can touch, where they are and how fast they move.
    pub(super) fn circles(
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
        let on_arm = |body: [usize; 3], arm: &ArmBody, radius: f64, k: usize| {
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

    /// Every candidate circle–shoe pair of the side in contact: the penalty
    /// force on the shoe and its reaction on the circle's body; when
    /// probing, each circle's smallest gap and total force, and the
    /// contacts' stored energy.
    pub(super) fn wheel_contacts(
        &self,
        at: &SideView,
        wheels: &[Wheel; CIRCLES],
        out: &mut Output,
    ) {
        let (side, frame, q, v) = (at.side, &at.frame, at.q, at.v);
        let (cos, sin, candidates) = (at.cos, at.sin, at.candidates);
        let (force, mut probe) = (&mut *out.force, out.probe.as_deref_mut());
        let s = side as usize;
        let layout = self.layout();
        let p = self.params();
        let [sx, sz, sa] = layout.shoes(side);
        let half_pitch = 0.5 * p.track.pitch;
        let shoe = |i: usize| [sx + i, sz + i, sa + i];
        let centre = |i: usize| V2::new(q[sx + i], q[sz + i]);
        let velocity = |i: usize| V2::new(v[sx + i], v[sz + i]);
        // Velocity of the point at offset r from shoe i's centre.
        let point_velocity = |i: usize, r: V2| velocity(i) + v[sa + i] * perp(r);

        // Wheel and roller on a shoe's running surface: the surface is the
        // segment from −p/2 to +p/2 along the shoe, e inside the pin line.
        let c = &p.contact;
        let e = p.track.running_offset;
        // Past the running surface's end (|u| > p/2, the wheel centre inside
        // the pin line): the offset from the end's corner to the wheel
        // centre, and where the end lies along the shoe.
        let past_end = |rel: V2, t: V2, inward: V2, u: f64| {
            let along = half_pitch.copysign(u);
            (rel - along * t - e * inward, along)
        };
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
            if let (Some(rubber), Some(body)) = (&self.rubber, w.body.filter(|_| k < ROAD_WHEELS)) {
                // Rubber tyre: the part of its patch on this shoe's running
                // surface, x from −p/2 − u to p/2 − u about the foot of the
                // wheel centre ([`crate::vehicle::rubber::Tyre`]).
                let sink = e + w.radius - depth;
                let patch = rubber.tyre.patch(sink, -half_pitch - u, half_pitch - u);
                if let Some(pr) = probe.as_deref_mut() {
                    // A wheel over a joint with no patch on this shoe is
                    // as far from it as from the surface's end, as with
                    // steel; without this it read as infinitely far, i.e.
                    // derailed, while its neighbours rolled on.
                    let gap = if patch.is_some() || u.abs() <= half_pitch {
                        -sink
                    } else if depth > e {
                        past_end(rel, t, inward, u).0.norm() - w.radius
                    } else {
                        f64::INFINITY
                    };
                    pr.wheel_gap[s][k] = pr.wheel_gap[s][k].min(gap);
                }
                let Some(patch) = patch else { continue };
                // δ̇ = −d(rel · inward)/dt: the shoe point under the wheel
                // centre against the centre.
                let closing = (point_velocity(i, rel) - w.velocity).dot(&inward);
                let magnitude = rubber.tyre.force(&patch, closing);
                // Through the wheel centre, on both: −∂E/∂rel.
                let f = magnitude * inward - patch.edge_push * t;
                push_body(force, shoe(i), rel, -f);
                push_body(force, body, w.lever, f);
                if let Some(pr) = probe.as_deref_mut() {
                    pr.wheel_force[s][k] += magnitude;
                    pr.contact_energy += patch.energy;
                }
                continue;
            }
            let (gap, normal, along) = if u.abs() <= half_pitch {
                (depth - e - w.radius, inward, u)
            } else if depth > e {
                let (d, along) = past_end(rel, t, inward, u);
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
    }
}
