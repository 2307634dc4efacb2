//! The vehicle laid out in its design position: hull level, arms at their
//! design angles, the idler at θ0, and the chain's pins spaced evenly along
//! the pin-line loop around the wheels. Settling starts from here.

use std::f64::consts::{PI, TAU};

use nalgebra::Vector2;

use super::layout::{HULL_X, HULL_Z};
use super::{SIDES, Vehicle};
use crate::envelope::{self, Circle, Contact, Envelope, EnvelopeError};
use crate::running_gear::{ROAD_WHEELS, loop_index};

type V2 = Vector2<f64>;

/// `count` points evenly spaced by arc length along the loop of `env`
/// (built from `circles`), starting where span 0 leaves its circle.
pub fn points_along(env: &Envelope, circles: &[Circle], count: usize) -> Vec<V2> {
    // The loop as pieces: each span, then the arc it arrives on.
    enum Piece {
        Line(V2, V2),
        Arc {
            centre: V2,
            radius: f64,
            from: f64,
            to: f64,
        },
    }
    let mut pieces = Vec::new();
    for span in &env.spans {
        pieces.push(Piece::Line(span.start, span.end));
        if let Contact::Wrapped {
            entry_angle,
            exit_angle,
            ..
        } = env.contacts[span.to]
        {
            let c = &circles[span.to];
            pieces.push(Piece::Arc {
                centre: c.centre,
                radius: c.radius,
                from: entry_angle,
                to: exit_angle,
            });
        }
    }
    let length_of = |p: &Piece| match p {
        Piece::Line(a, b) => (b - a).norm(),
        Piece::Arc {
            radius, from, to, ..
        } => radius * (to - from),
    };
    let step = env.length / count as f64;
    let mut points = Vec::with_capacity(count);
    let (mut piece, mut start) = (0, 0.0);
    for k in 0..count {
        let s = k as f64 * step;
        while piece + 1 < pieces.len() && s > start + length_of(&pieces[piece]) {
            start += length_of(&pieces[piece]);
            piece += 1;
        }
        let u = s - start;
        points.push(match &pieces[piece] {
            Piece::Line(a, b) => a + (b - a) * (u / (b - a).norm()),
            Piece::Arc {
                centre,
                radius,
                from,
                ..
            } => {
                let angle = from + u / radius;
                centre + *radius * V2::new(angle.cos(), angle.sin())
            }
        });
    }
    points
}

/// The loop of the chain's pin line in the design position (hull frame at
/// the design side-frame coordinates): wheels and rollers grown by e, the
/// sprocket at its pitch radius, where the pins seat. (Shoes wrapped round a
/// wheel are chords and start slightly pressed into it; settling relaxes
/// that.)
pub fn pin_loop(vehicle: &Vehicle) -> Result<(Envelope, Vec<Circle>), EnvelopeError> {
    let p = vehicle.params();
    let gear = &p.running_gear;
    let mut circles = gear
        .loop_circles(
            &gear.design_road_wheels(),
            p.tensioner.idler_centre(p.tensioner.theta0),
        )
        .to_vec();
    for (i, c) in circles.iter_mut().enumerate() {
        if i != loop_index::SPROCKET {
            c.radius += p.track.running_offset;
        }
    }
    Ok((envelope::envelope(&circles)?, circles))
}

/// The design-position state with the hull's centre of mass at world
/// x = `x`, resting on flat ground at the design height, with load
/// pressure `load_pressure` (Pa) in both cylinders.
pub fn design_state(
    vehicle: &Vehicle,
    x: f64,
    load_pressure: f64,
) -> Result<Vec<f64>, EnvelopeError> {
    let layout = vehicle.layout();
    let p = vehicle.params();
    let nq = layout.nq();
    let mut y = vec![0.0; layout.state_len()];
    let com = V2::new(p.hull.centre_of_mass[0], p.hull.centre_of_mass[1]);
    // World = design side frame shifted by x; the hull is level.
    let shift = V2::new(x, 0.0);
    y[HULL_X] = x + com.x;
    y[HULL_Z] = com.y;
    let (pins_loop, circles) = pin_loop(vehicle)?;
    let n = layout.shoes;
    let pins: Vec<V2> = points_along(&pins_loop, &circles, n)
        .into_iter()
        .map(|p| p + shift)
        .collect();
    for side in SIDES {
        let [sx, sz, sa] = layout.shoes(side);
        let mut previous = f64::NAN;
        for i in 0..n {
            let (a, b) = (pins[i], pins[(i + 1) % n]);
            let c = 0.5 * (a + b);
            let mut angle = (b.y - a.y).atan2(b.x - a.x);
            // Unwrap so that angles grow continuously round the loop.
            if previous.is_finite() {
                while angle < previous - PI {
                    angle += TAU;
                }
                while angle > previous + PI {
                    angle -= TAU;
                }
            }
            previous = angle;
            y[sx + i] = c.x;
            y[sz + i] = c.y;
            y[sa + i] = angle;
        }
        let [ax, az, aa] = layout.arms(side);
        let arm = &vehicle.road_arm;
        let dir = V2::new(
            vehicle.arm_design_angle.cos(),
            vehicle.arm_design_angle.sin(),
        );
        for k in 0..ROAD_WHEELS {
            let c = com + vehicle.arm_pivots[k] + arm.pivot_to_cm * dir + shift;
            y[ax + k] = c.x;
            y[az + k] = c.y;
            y[aa + k] = vehicle.arm_design_angle;
        }
        let [ix, iz, ia] = layout.idler(side);
        let theta0 = p.tensioner.theta0;
        let c = com
            + vehicle.idler_pivot
            + vehicle.idler_arm.pivot_to_cm * V2::new(theta0.cos(), theta0.sin())
            + shift;
        y[ix] = c.x;
        y[iz] = c.y;
        y[ia] = theta0;
        // Seat a tooth gap on the pin nearest the sprocket's bottom.
        let hub = com + vehicle.sprocket_centre + shift;
        let bottom = pins
            .iter()
            .min_by(|a, b| {
                let da = (*a - hub).norm() + (a.y - hub.y);
                let db = (*b - hub).norm() + (b.y - hub.y);
                da.total_cmp(&db)
            })
            .map_or(0.0, |pin| (pin.y - hub.y).atan2(pin.x - hub.x));
        y[layout.sprocket(side)] = bottom;
        y[layout.oil_column(side)] = vehicle.params().hydraulics.column(load_pressure);
    }
    if layout.compliant_drive {
        super::drive_line::untwist(layout, &mut y);
    }
    debug_assert_eq!(y.len(), 2 * nq + 4);
    Ok(y)
}
