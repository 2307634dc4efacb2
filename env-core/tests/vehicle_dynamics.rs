//! The vehicle in motion: the two schemes against each other, convergence
//! under step halving, traction, robustness and determinism.

mod common;

use common::{drive, params, rms_diff, window_means};
use env_core::road::{Coherence, RoadClass};
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::measure::{Measurements, UPPER_SPANS};
use env_core::vehicle::params::{FrictionUpdate, Scheme};
use env_core::vehicle::run::Run;

fn column(history: &[(f64, Measurements)], f: impl Fn(&Measurements) -> f64) -> Vec<f64> {
    history.iter().map(|(_, m)| f(m)).collect()
}

/// Runs `spec` with both schemes at 1e-4 s and compares L and the upper-span
/// tensions. Tensions are compared as 0.1 s means: their shoe-passing ripple
/// (≈ 30 Hz at 20 km/h) is sensitive to the stiff contact modes and differs
/// pointwise even between RK4 at h and h/2.
fn schemes_agree(spec: &ScenarioSpec, max_time: f64) {
    let rk4 = drive(params(Scheme::Rk4, 1e-4), spec, 0.01, max_time);
    let symplectic = drive(params(Scheme::Symplectic, 1e-4), spec, 0.01, max_time);
    assert_eq!(rk4.len(), symplectic.len());
    for s in 0..2 {
        let l = |h: &[(f64, Measurements)]| column(h, |m| m.sides[s].envelope_length);
        let l_rms = rms_diff(&l(&rk4), &l(&symplectic));
        assert!(l_rms < 1e-3, "side {s}: L differs by {l_rms} m RMS");
        for k in 0..UPPER_SPANS {
            let t = |h: &[(f64, Measurements)]| {
                window_means(&column(h, |m| m.sides[s].span_tensions[k]), 10)
            };
            let (a, b) = (t(&rk4), t(&symplectic));
            let rel = rms_diff(&a, &b) / common::mean(&a);
            assert!(
                rel < 0.05,
                "side {s}, span {}: tensions differ by {:.1} % RMS",
                k + 1,
                100.0 * rel
            );
        }
    }
}

#[test]
fn schemes_agree_on_the_obstacle_course() {
    schemes_agree(&ScenarioSpec::obstacles(), 10.0);
}

#[test]
fn schemes_agree_on_a_class_d_road_at_20_kmh() {
    let spec = ScenarioSpec::Iso8608 {
        class: RoadClass::D,
        speed_kmh: 20.0,
        length: 40.0,
        seed: Some(3),
        bumps: Vec::new(),
        coherence: Coherence::Independent,
    };
    schemes_agree(&spec, 60.0);
}

#[test]
fn step_halving_converges() {
    // Differences between runs at h and h/2, then h/2 and h/4, over the
    // first 0.25 s of a drive from rest. A scheme of order p cuts them by
    // about 2^p per halving: semi-implicit Euler is first order, RK4 fourth,
    // kept below 16 by the contacts' kinks: with the rubber tyres, whose
    // patches shoe ends cut, it measures 4.0 on the tensions and 4.1 on
    // the idler (second order), so 3 asks for clearly better than first.
    // Over longer runs contacts
    // switching on and off make the histories sensitive to rounding, and the
    // differences stop shrinking for either scheme. The friction is the
    // explicit (viscous) law: the elastic law's stick–slip switches are
    // kinks in time that cap either scheme's order (its own convergence in
    // the step is checked in `friction_update.rs`).
    for (scheme, min_ratio) in [(Scheme::Symplectic, 1.6), (Scheme::Rk4, 3.0)] {
        let runs: Vec<_> = [1e-4, 5e-5, 2.5e-5]
            .iter()
            .map(|&h| {
                let mut p = params(scheme, h);
                p.integration.friction = FrictionUpdate::Explicit;
                common::constant_torque_drive(p)
            })
            .collect();
        let d = |a: usize, b: usize| {
            (
                rms_diff(&runs[a].0, &runs[b].0),
                rms_diff(&runs[a].1, &runs[b].1),
            )
        };
        let ((idler_1, tension_1), (idler_2, tension_2)) = (d(0, 1), d(1, 2));
        eprintln!(
            "{scheme:?}: idler {idler_1:.3e} → {idler_2:.3e} rad, joint tension {tension_1:.3e} → {tension_2:.3e} N"
        );
        assert!(
            idler_1 / idler_2 > min_ratio,
            "{scheme:?}: idler-angle differences {idler_1} then {idler_2}"
        );
        assert!(
            tension_1 / tension_2 > min_ratio,
            "{scheme:?}: tension differences {tension_1} then {tension_2}"
        );
    }
}

#[test]
fn traction_reaches_and_holds_30_kmh_on_flat_ground() {
    let spec = ScenarioSpec::flat(30.0, 8.0);
    let history = drive(params(Scheme::Symplectic, 1e-4), &spec, 0.01, 8.0);
    for (t, m) in history.iter().filter(|(t, _)| *t >= 5.0) {
        let kmh = m.speed * 3.6;
        assert!((kmh - 30.0).abs() < 0.5, "{kmh} km/h at t = {t} s");
        for s in &m.sides {
            assert!(
                s.wheel_contact.iter().all(|&c| c),
                "a road wheel off the track at t = {t}: {:?}",
                s.wheel_gaps
            );
        }
    }
}

#[test]
fn the_obstacles_and_a_rough_road_at_40_kmh_run_to_the_end() {
    for spec in [ScenarioSpec::obstacles(), ScenarioSpec::class_d(40.0, 2)] {
        let mut run = Run::new(params(Scheme::Symplectic, 1e-4), &spec).unwrap();
        while !run.finished() {
            run.step()
                .unwrap_or_else(|e| panic!("{}: {e}", run.scenario().name));
        }
        // Still on its tracks at the schedule's speed, and L still near L0.
        let m = run.measure();
        let target = run.scenario().speed.target;
        assert!(
            (m.speed - target).abs() < 0.05 * target,
            "{}: {} m/s at the end, asked {target}",
            run.scenario().name,
            m.speed
        );
        for s in &m.sides {
            assert!(!s.derailed, "{}: derailed", run.scenario().name);
            assert!(
                s.envelope_error.abs() < 0.2,
                "{}: L − L0 = {}",
                run.scenario().name,
                s.envelope_error
            );
        }
    }
}

#[test]
fn the_same_run_twice_is_bit_identical() {
    let spec = ScenarioSpec::obstacles();
    let states: Vec<Vec<u64>> = (0..2)
        .map(|_| {
            let mut run = Run::new(params(Scheme::Symplectic, 1e-4), &spec).unwrap();
            for _ in 0..5000 {
                run.step().unwrap();
            }
            run.data().state().iter().map(|x| x.to_bits()).collect()
        })
        .collect();
    assert_eq!(states[0], states[1]);
}
