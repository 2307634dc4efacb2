//! Each controller's basic behaviour on the multibody vehicle.

use std::sync::Arc;

use baselines::envelope_pid::{EnvelopePid, Preset};
use baselines::road_wheel::{HuhEstimated, Link, Sensitivities};
use env_core::VehicleParams;
use env_core::control::{ControlContext, Locked, TensionerController};
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::Vehicle;
use env_core::vehicle::run::Run;

fn vehicle() -> Vehicle {
    Vehicle::new(VehicleParams::default()).unwrap()
}

/// Creeping at 0.1 km/h on flat ground: to the tensioner, a static vehicle.
fn parked(vehicle: Vehicle) -> Run {
    let spec = ScenarioSpec::Flat {
        speed_kmh: 0.1,
        duration: 100.0,
    };
    Run::start(Arc::new(vehicle), spec.build().unwrap()).unwrap()
}

fn context(run: &Run) -> ControlContext<'_> {
    let vehicle = run.sim().vehicle();
    ControlContext {
        vehicle,
        state: run.sim().state(),
        time: run.sim().time(),
        step: vehicle.params().integration.step,
    }
}

#[test]
fn envelope_pid_drives_theta_to_a_constant_theta_ref() {
    // Ask for an envelope 1 cm longer than the design's: θref moves by about
    // −0.01 / 0.365 rad (vehicle.md's dL/dθ) and stays there.
    let mut v = vehicle();
    v.l0 += 0.01;
    let mut pid = EnvelopePid::preset(&v, Preset::Tuned);
    let mut run = parked(v);
    let theta0 = run.sim().vehicle().params().tensioner.theta0;
    let mut refs = Vec::new();
    for step in 0..20_000 {
        run.step_with(&mut pid).unwrap();
        if step >= 15_000 && step % 500 == 0 {
            let c = context(&run);
            let theta_ref = pid.theta_ref();
            refs.push(theta_ref[0]);
            for (s, side) in env_core::vehicle::SIDES.into_iter().enumerate() {
                let error = c.idler_angle(side) - theta_ref[s];
                assert!(error.abs() < 2e-4, "θ − θref = {error} rad at {} s", c.time);
            }
        }
    }
    let moved = refs[0] - theta0;
    assert!(
        (moved - (-0.01 / 0.365)).abs() < 0.1 * 0.01 / 0.365,
        "θref − θ0 = {moved} rad"
    );
    let spread = refs.iter().fold(0.0f64, |m, r| m.max((r - refs[0]).abs()));
    assert!(spread < 1e-4, "θref wandered by {spread} rad");
}

#[test]
fn locked_tensioner_moves_only_by_the_oils_compliance() {
    let params = VehicleParams::default();
    let mut run = Run::new(params.clone(), &ScenarioSpec::obstacles()).unwrap();
    let t = &params.tensioner;
    let k_oil = params.hydraulics.oil_stiffness();
    let start = run.measure();
    let mut worst: f64 = 0.0;
    for step in 0..100_000 {
        run.step_with(&mut Locked).unwrap();
        if step % 100 == 0 {
            let m = run.measure();
            for (s, s0) in m.sides.iter().zip(&start.sides) {
                // The oil column is a spring k_oil at the piston: the
                // cylinder shortens by ΔF / k_oil, the arm turns by that over
                // |dL1/dθ| (eq. 3).
                let stroke = (s.cylinder_force - s0.cylinder_force).abs() / k_oil;
                let allowed = stroke / t.cylinder_length_per_angle(s0.idler_angle).abs();
                let moved = (s.idler_angle - s0.idler_angle).abs();
                assert!(
                    moved <= 1.1 * allowed + 1e-5,
                    "θ moved {moved} rad, the oil allows {allowed} rad"
                );
                worst = worst.max(moved);
            }
        }
    }
    // The bumps do load it.
    assert!(worst > 1e-4, "the idler never moved ({worst} rad)");
}

#[test]
fn link_follows_its_function() {
    let v = vehicle();
    let mut link = Link::new(&v).unwrap();
    let sens = Sensitivities::of(&v).unwrap();
    // The ratio holds L to first order: vehicle.md's dL/dθ, and a first
    // road arm whose wheel going up (φ1 < 0) lengthens the envelope.
    assert!((sens.idler - (-0.365)).abs() < 0.005, "{}", sens.idler);
    assert!(sens.first_arm < 0.0, "∂L/∂φ1 = {}", sens.first_arm);
    assert!((link.ratio - (-sens.first_arm / sens.idler)).abs() < 1e-12);
    let mut run = Run::new(VehicleParams::default(), &ScenarioSpec::obstacles()).unwrap();
    let mut sq = 0.0;
    let mut n = 0.0;
    let mut phi_max: f64 = 0.0;
    for step in 0..80_000 {
        run.step_with(&mut link).unwrap();
        if step > 20_000 && step % 100 == 0 {
            let c = context(&run);
            for side in env_core::vehicle::SIDES {
                let phi = c.arm_angle(side, 1).unwrap();
                phi_max = phi_max.max(phi.abs());
                let e = c.idler_angle(side) - link.reference(phi);
                sq += e * e;
                n += 1.0;
            }
        }
    }
    let rms = (sq / n).sqrt();
    // Over the bumps the first arm swings by tenths of a radian; the idler
    // follows θ0 + G φ1 within a few per cent of that swing.
    assert!(phi_max > 0.1, "first arm swung only {phi_max} rad");
    assert!(
        rms < 0.05 * link.ratio.abs() * phi_max,
        "θ − (θ0 + G φ1): {rms} rad RMS"
    );
}

#[test]
fn huh_estimate_follows_the_tension_while_the_first_wheel_climbs() {
    // Open loop: the vehicle runs the obstacles locked and the Huh-style
    // controller only estimates. While road wheel 1 climbs the first bump
    // (and no other wheel has reached it), the measured upper-span tension
    // rises and the estimate, from wheel 1 alone, must rise with it.
    let v = vehicle();
    let mut huh = HuhEstimated::new(&v).unwrap();
    let mut run = Run::new(VehicleParams::default(), &ScenarioSpec::obstacles()).unwrap();
    let mut samples = Vec::new();
    for step in 0..80_000 {
        let _ = huh.valves(&context(&run));
        run.step_with(&mut Locked).unwrap();
        if step % 100 == 0 {
            let m = run.measure();
            let s = &m.sides[0];
            let tension = s.span_tensions.iter().sum::<f64>() / 5.0;
            samples.push((s.arm_angles[0], huh.estimated_excess()[0], tension));
        }
    }
    // The sample where the first arm is highest on the first bump.
    let (k, _) = samples
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
        .unwrap();
    let before = samples[k.saturating_sub(40)];
    let at = samples[k];
    assert!(at.0 < -0.1, "first arm only reached {} rad", at.0);
    let measured = at.2 - before.2;
    let estimated = at.1 - before.1;
    assert!(measured > 0.0, "measured tension change {measured} N");
    assert!(
        estimated > 0.3 * measured && estimated < 3.0 * measured,
        "estimated rise {estimated} N, measured {measured} N"
    );
}
