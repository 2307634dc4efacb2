//! The envelope perimeter against independent constructions: the two-circle
//! belt formula, a sampled convex hull, a lifted wheel derived by hand, and
//! the reference vehicle's numbers from vehicle.md.

use env_core::envelope::{self, Circle, Contact, EnvelopeError, Role};
use env_core::running_gear::{RunningGearParams, loop_index};
use env_core::tensioner::TensionerParams;
use nalgebra::Vector2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn guide(x: f64, z: f64, r: f64) -> Circle {
    Circle::new([x, z], r, Role::Guide)
}

#[test]
fn two_circles_match_the_open_belt_formula() {
    // Open belt over two pulleys: 2 sqrt(D² − (R1 − R2)²) + R1 (π + 2φ) +
    // R2 (π − 2φ), φ = asin((R1 − R2) / D).
    for &(r1, r2, x2, z2) in &[
        (0.3f64, 0.3f64, 2.0f64, 0.0f64),
        (0.5, 0.1, 1.5, 0.7),
        (0.12, 0.4, -1.0, 2.5),
    ] {
        let d: f64 = (x2 * x2 + z2 * z2).sqrt();
        let phi = ((r1 - r2) / d).asin();
        let expected = 2.0 * (d * d - (r1 - r2) * (r1 - r2)).sqrt()
            + r1 * (PI + 2.0 * phi)
            + r2 * (PI - 2.0 * phi);
        let env = envelope::envelope(&[guide(0.0, 0.0, r1), guide(x2, z2, r2)]).unwrap();
        assert!(
            (env.length - expected).abs() < 1e-12,
            "{} vs {expected}",
            env.length
        );
        assert!((env.straight_length() + env.wrapped_length() - env.length).abs() < 1e-12);
    }
}

/// Perimeter of the convex hull of points (Andrew's monotone chain).
fn hull_perimeter(mut pts: Vec<[f64; 2]>) -> (f64, Vec<usize>) {
    // Returns the perimeter and, for hull vertices in counter-clockwise
    // order, the tag stored in the point's index order (used to recover
    // which circle each vertex came from).
    let mut tagged: Vec<([f64; 2], usize)> =
        pts.drain(..).enumerate().map(|(i, p)| (p, i)).collect();
    tagged.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<([f64; 2], usize)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &([f64; 2], usize)>> = if pass == 0 {
            Box::new(tagged.iter())
        } else {
            Box::new(tagged.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2].0, hull[hull.len() - 1].0, p.0) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    let n = hull.len();
    let perimeter = (0..n)
        .map(|i| {
            let (a, b) = (hull[i].0, hull[(i + 1) % n].0);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        })
        .sum();
    (perimeter, hull.iter().map(|h| h.1).collect())
}

#[test]
fn without_lifted_wheels_the_envelope_is_the_convex_hull() {
    const SAMPLES: usize = 4000;
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut checked = 0;
    while checked < 200 {
        let k = 3 + (rng.random::<u32>() % 9) as usize;
        // Centres in convex position: sorted angles on an ellipse, jittered.
        let mut angles: Vec<f64> = (0..k).map(|_| 2.0 * PI * rng.random::<f64>()).collect();
        angles.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let circles: Vec<Circle> = angles
            .iter()
            .map(|&a| {
                let r = 0.05 + 0.4 * rng.random::<f64>();
                let (ax, az) = (
                    3.0 + 0.3 * rng.random::<f64>(),
                    1.0 + 0.3 * rng.random::<f64>(),
                );
                let role = if rng.random::<bool>() {
                    Role::RoadWheel
                } else {
                    Role::Guide
                };
                Circle::new([ax * a.cos(), az * a.sin()], r, role)
            })
            .collect();
        // Keep configurations where every circle shows on the hull, in loop
        // order, and no two overlap: there no wheel is lifted.
        let overlap = (0..k).any(|i| {
            (i + 1..k).any(|j| {
                (circles[i].centre - circles[j].centre).norm()
                    <= circles[i].radius + circles[j].radius
            })
        });
        if overlap {
            continue;
        }
        let pts: Vec<[f64; 2]> = circles
            .iter()
            .flat_map(|c| {
                (0..SAMPLES).map(move |s| {
                    let t = 2.0 * PI * s as f64 / SAMPLES as f64;
                    [
                        c.centre.x + c.radius * t.cos(),
                        c.centre.y + c.radius * t.sin(),
                    ]
                })
            })
            .collect();
        let (expected, tags) = hull_perimeter(pts);
        let mut order: Vec<usize> = tags.iter().map(|t| t / SAMPLES).collect();
        order.dedup();
        if order.len() > 1 && order[0] == order[order.len() - 1] {
            order.pop();
        }
        let start = order.iter().position(|&c| c == 0);
        let in_loop_order =
            order.len() == k && start.is_some_and(|s| (0..k).all(|i| order[(s + i) % k] == i));
        if !in_loop_order {
            continue;
        }
        let env = envelope::envelope(&circles).unwrap();
        assert!(
            (env.length - expected).abs() < 1e-4,
            "k = {k}: envelope {} vs hull {expected}",
            env.length
        );
        assert!(
            env.contacts
                .iter()
                .all(|c| matches!(c, Contact::Wrapped { .. }))
        );
        checked += 1;
    }
}

/// The loop of the hand-derived lifted-wheel case: guides at (−d, 0) and
/// (d, 0), a road wheel at (0, h) between them, a guide on top at (0, H), all
/// of radius R.
fn lifted_case(h: f64) -> Vec<Circle> {
    let (d, r, big_h) = (1.0, 0.3, 1.5);
    vec![
        guide(-d, 0.0, r),
        Circle::new([0.0, h], r, Role::RoadWheel),
        guide(d, 0.0, r),
        guide(0.0, big_h, r),
    ]
}

#[test]
fn a_lifted_road_wheel_is_touched_at_one_point() {
    // d = 1, R = 0.3, h = 0.1, H = 1.5. The neighbours' lower tangent is
    // z = −R and the middle wheel's rim bottom is at h − R > −R: lifted. B is
    // its rim point straight down, (0, h − R) = (0, −0.2).
    //
    // Span (−d, 0) → B: from B the tangent to a circle at distance
    // D = sqrt(d² + (R − h)²) = 1.019804 has length sqrt(D² − R²) = 0.974679,
    // and leaves at direction u = atan2(h − R, d) + asin(R / D) = 0.101196 rad
    // (the band climbs into B). By symmetry B → (d, 0) is as long, at −u.
    // The two side spans to the top circle join equal radii: length
    // sqrt(d² + H²) = 1.802776. The tangent direction turns by 2π in all; at
    // B it turns by −2u, so the three wrapped arcs turn by 2π + 2u:
    // L = 2 · 0.974679 + 2 · 1.802776 + 0.3 (2π + 0.202392) = 7.500583 m.
    let (d, r, h, big_h) = (1.0f64, 0.3f64, 0.1f64, 1.5f64);
    let dist = (d * d + (r - h) * (r - h)).sqrt();
    let u = (h - r).atan2(d) + (r / dist).asin();
    let expected = 2.0 * (dist * dist - r * r).sqrt()
        + 2.0 * (d * d + big_h * big_h).sqrt()
        + r * (2.0 * PI + 2.0 * u);
    assert!((expected - 7.500583).abs() < 1e-6);

    let env = envelope::envelope(&lifted_case(h)).unwrap();
    assert!(
        (env.length - expected).abs() < 1e-12,
        "{} vs {expected}",
        env.length
    );
    match env.contacts[1] {
        Contact::Point { point, angle } => {
            assert!((point - Vector2::new(0.0, h - r)).norm() < 1e-15);
            assert!((angle + PI / 2.0).abs() < 1e-15);
        }
        other => panic!("expected a point contact, got {other:?}"),
    }
}

#[test]
fn the_envelope_is_continuous_between_subsided_and_lifted() {
    // At h = 0 the middle wheel just touches its neighbours' tangent line:
    // both constructions give the same band, so L is continuous there.
    let at = |h: f64| envelope::envelope(&lifted_case(h)).unwrap();
    assert!(matches!(at(1e-9).contacts[1], Contact::Point { .. }));
    assert!(matches!(at(-1e-9).contacts[1], Contact::Wrapped { .. }));
    assert!((at(1e-9).length - at(-1e-9).length).abs() < 1e-8);
    // and a subsided wheel lengthens the band as it sinks: with h < 0 the
    // band wraps it (convex), longer than the flat line.
    assert!(at(-0.05).length > at(0.0).length);
}

#[test]
fn a_guide_inside_the_band_is_not_touched() {
    // A roller pushed inside the band between its neighbours drops out, and
    // L is the envelope without it.
    let with = vec![
        guide(-1.0, 0.0, 0.3),
        guide(1.0, 0.0, 0.3),
        guide(0.0, 1.0, 0.2),
        guide(0.0, 1.5, 0.3),
    ];
    let without = vec![
        guide(-1.0, 0.0, 0.3),
        guide(1.0, 0.0, 0.3),
        guide(0.0, 1.5, 0.3),
    ];
    let (a, b) = (
        envelope::envelope(&with).unwrap(),
        envelope::envelope(&without).unwrap(),
    );
    assert_eq!(a.contacts[2], Contact::Clear);
    assert!((a.length - b.length).abs() < 1e-12);
}

fn reference() -> (RunningGearParams, TensionerParams) {
    (RunningGearParams::default(), TensionerParams::default())
}

#[test]
fn reference_geometry_reproduces_vehicle_md() {
    // vehicle.md: L(θ0) = 15.50 m and dL/dθ ≈ −0.365 m/rad at θ0 = 38.4°.
    let (gear, tensioner) = reference();
    gear.validate().unwrap();
    tensioner.validate().unwrap();
    let wheels = gear.design_road_wheels();
    let l = |theta: f64| gear.envelope(&tensioner, &wheels, theta).unwrap().length;
    let theta0 = tensioner.theta0;
    assert!((l(theta0) - 15.50).abs() < 0.005, "L(θ0) = {}", l(theta0));
    let slope = (l(theta0 + 1e-5) - l(theta0 - 1e-5)) / 2e-5;
    assert!((slope / -0.365 - 1.0).abs() < 0.05, "dL/dθ = {slope}");
    // Every wheel and roller is wrapped in the design position.
    let env = gear.envelope(&tensioner, &wheels, theta0).unwrap();
    assert!(
        env.contacts
            .iter()
            .all(|c| matches!(c, Contact::Wrapped { .. }))
    );
    assert_eq!(env.contacts.len(), loop_index::LEN);
}

#[test]
fn theta_ref_round_trips() {
    let (gear, tensioner) = reference();
    let mut wheels = gear.design_road_wheels();
    // Lift the front wheel 5 cm and sink the third 3 cm, as over a bump.
    wheels[0].y += 0.05;
    wheels[2].y -= 0.03;
    let (lo, hi) = tensioner.theta_range();
    for k in 0..=10 {
        let theta = lo + 0.05 + (hi - lo - 0.1) * k as f64 / 10.0;
        let target = gear.envelope(&tensioner, &wheels, theta).unwrap().length;
        let solved = gear.theta_ref(&tensioner, &wheels, target).unwrap();
        assert!(
            (solved - theta).abs() < 1e-8,
            "θ = {theta}, θref = {solved}"
        );
    }
}

#[test]
fn theta_ref_outside_the_travel_is_an_error() {
    let (gear, tensioner) = reference();
    let wheels = gear.design_road_wheels();
    match gear.theta_ref(&tensioner, &wheels, 16.0) {
        Err(EnvelopeError::NoThetaRef {
            target,
            l_at_min,
            l_at_max,
            ..
        }) => {
            assert_eq!(target, 16.0);
            assert!(l_at_min > l_at_max && l_at_min < 16.0);
        }
        other => panic!("expected NoThetaRef, got {other:?}"),
    }
    let msg = gear
        .theta_ref(&tensioner, &wheels, 15.0)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("15 m has no solution"), "{msg}");
}

#[test]
fn bad_circles_are_rejected_with_their_index() {
    let mut c = lifted_case(0.0);
    c[2].radius = -0.1;
    assert_eq!(
        envelope::envelope(&c),
        Err(EnvelopeError::BadRadius {
            index: 2,
            value: -0.1
        })
    );
    let mut c = lifted_case(0.0);
    c[1].centre.x = f64::NAN;
    assert!(matches!(
        envelope::envelope(&c),
        Err(EnvelopeError::NotFinite {
            index: 1,
            field: "x",
            ..
        })
    ));
    let mut c = lifted_case(0.0);
    c.reverse();
    assert_eq!(envelope::envelope(&c), Err(EnvelopeError::Clockwise));
    // A guide inside another is simply not touched; a road wheel the track
    // must follow cannot sit inside its neighbour.
    let inner_guide = vec![
        guide(0.0, 0.0, 1.0),
        guide(0.1, 0.0, 0.2),
        guide(3.0, 3.0, 0.2),
    ];
    assert_eq!(
        envelope::envelope(&inner_guide).unwrap().contacts[1],
        Contact::Clear
    );
    let nested = vec![
        guide(0.0, 0.0, 1.0),
        Circle::new([0.1, 0.0], 0.2, Role::RoadWheel),
        guide(3.0, 3.0, 0.2),
    ];
    assert!(matches!(
        envelope::envelope(&nested),
        Err(EnvelopeError::Nested { .. })
    ));
    assert_eq!(
        envelope::envelope(&c[..1]),
        Err(EnvelopeError::TooFewCircles(1))
    );
}
