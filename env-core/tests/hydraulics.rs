//! The hydraulic unit (eqs 5–8) against its analytic step response and its
//! limits.

mod common;

use common::HydraulicUnit;
use env_core::hydraulics::{HydraulicParams, HydraulicState, Valve};
use env_core::integrate::Rk4;

/// Integrates the unit with the cylinder at `cylinder_velocity` for `t_end` s.
fn run(
    p: &HydraulicParams,
    valve: Valve,
    cylinder_velocity: f64,
    t_end: f64,
    h: f64,
    mut each: impl FnMut(f64, f64),
) -> HydraulicState {
    let mut rk4 = Rk4::default();
    let mut unit = HydraulicUnit {
        params: p,
        valve,
        cylinder_velocity,
        y: [0.0, 0.0],
    };
    let steps = (t_end / h).round() as usize;
    for k in 0..steps {
        rk4.step(&mut unit, k as f64 * h, h);
        each((k + 1) as f64 * h, unit.y[0]);
    }
    HydraulicState {
        load_pressure: unit.y[0],
        spool: unit.y[1],
    }
}

#[test]
fn spool_step_with_the_cylinder_held_matches_the_analytic_response() {
    // With dL1/dt = 0, eqs 5–6 give a first-order lag:
    // p(t) = Kq v / (Kc + Ctc) · (1 − exp(−t/τ)), τ = Vt / (4 βe (Kc + Ctc)).
    let p = HydraulicParams::paper();
    let v = 1e-3;
    let leak = p.flow_pressure_coeff + p.leakage_coeff;
    let p_ss = p.flow_gain * v / leak;
    let tau = p.oil_volume / (4.0 * p.bulk_modulus * leak);
    assert!(
        p_ss < p.relief_pressure,
        "the step must stay below the relief"
    );
    let mut worst: f64 = 0.0;
    run(
        &p,
        Valve::Open { spool_command: v },
        0.0,
        10.0 * tau,
        1e-5,
        |t, pl| {
            let exact = p_ss * (1.0 - (-t / tau).exp());
            worst = worst.max((pl - exact).abs() / exact);
        },
    );
    assert!(worst < 1e-6, "worst relative error {worst}");
}

#[test]
fn paper_constants_need_about_2_5_mm_of_spool_at_pretension() {
    // paper.md: holding p_L takes (Kc + Ctc) p_L of flow: ≈ 2 mm at 10 MPa;
    // vehicle.md: ≈ 2.5 mm at 12.6 MPa.
    let p = HydraulicParams::paper();
    assert!((p.holding_spool(10e6) - 1.95e-3).abs() < 0.05e-3);
    assert!((p.holding_spool(12.6e6) - 2.45e-3).abs() < 0.05e-3);
    assert!(p.holding_spool(12.6e6) < p.spool_max);
    // And the steady state of the ODE is that opening.
    let hold = run(
        &p,
        Valve::Open {
            spool_command: p.holding_spool(12.6e6),
        },
        0.0,
        0.05,
        1e-5,
        |_, _| {},
    );
    assert!((hold.load_pressure / 12.6e6 - 1.0).abs() < 1e-9);
}

#[test]
fn spool_commands_saturate_at_the_valve_range() {
    let p = HydraulicParams::paper();
    let s = HydraulicState::default();
    let full = p.rates(
        &s,
        Valve::Open {
            spool_command: p.spool_max,
        },
        0.0,
    );
    let over = p.rates(
        &s,
        Valve::Open {
            spool_command: 10.0 * p.spool_max,
        },
        0.0,
    );
    assert_eq!(full, over);
    let under = p.rates(
        &s,
        Valve::Open {
            spool_command: -10.0 * p.spool_max,
        },
        0.0,
    );
    assert_eq!(under.column, -full.column);
}

#[test]
fn relief_valve_caps_the_pressure() {
    // Full spool would settle at Kq v / (Kc + Ctc) ≈ 25.7 MPa; pushing the
    // piston in at 2 m/s as well drives it past the relief, which then bleeds flow.
    // The steady state solves Kq v − (Kc+Ctc) p − Kr (p − p_r) + A·2 = 0.
    let p = HydraulicParams::paper();
    let (v, inflow) = (p.spool_max, -2.0);
    let leak = p.flow_pressure_coeff + p.leakage_coeff;
    let q = p.flow_gain * v - p.piston_area * inflow;
    let expected = (q + p.relief_coeff * p.relief_pressure) / (leak + p.relief_coeff);
    let end = run(
        &p,
        Valve::Open { spool_command: v },
        inflow,
        0.05,
        1e-5,
        |_, _| {},
    );
    assert!(expected > p.relief_pressure);
    assert!(
        (end.load_pressure / expected - 1.0).abs() < 1e-9,
        "{} vs {expected}",
        end.load_pressure
    );
}

#[test]
fn a_locked_tensioner_is_an_oil_spring() {
    // Locked: no valve flow and no leakage, so dp/dt = −(4 βe / Vt) A dL1/dt
    // and the pressure is (4 βe A / Vt) times the compression, with no decay.
    let p = HydraulicParams::paper();
    let velocity = -1e-4; // m/s, compressing
    let end = run(&p, Valve::Locked, velocity, 0.01, 1e-5, |_, _| {});
    let compression = -velocity * 0.01;
    let expected = p.pressure_per_volume() * p.piston_area * compression;
    assert!((end.load_pressure / expected - 1.0).abs() < 1e-9);
    // The force per metre of compression is the oil stiffness 4 βe A² / Vt.
    assert!(
        (p.cylinder_force(end.load_pressure) / compression / p.oil_stiffness() - 1.0).abs() < 1e-9
    );
}

#[test]
fn spool_lag_is_first_order() {
    let p = HydraulicParams {
        spool_time_constant: 2e-3,
        ..HydraulicParams::paper()
    };
    let mut rk4 = Rk4::default();
    let (h, cmd) = (1e-5, 1e-3);
    let mut unit = HydraulicUnit {
        params: &p,
        valve: Valve::Open { spool_command: cmd },
        cylinder_velocity: 0.0,
        y: [0.0, 0.0],
    };
    for k in 0..200 {
        rk4.step(&mut unit, k as f64 * h, h);
    }
    let y = unit.y;
    let exact = cmd * (1.0 - (-200.0 * h / 2e-3f64).exp());
    assert!((y[1] / exact - 1.0).abs() < 1e-9);
}

#[test]
fn bad_constants_are_rejected_naming_the_field() {
    let p = HydraulicParams {
        bulk_modulus: 0.0,
        ..HydraulicParams::paper()
    };
    assert_eq!(
        p.validate().unwrap_err().to_string(),
        "hydraulics.bulk_modulus = 0: must be positive"
    );
    let p = HydraulicParams {
        leakage_coeff: -1e-10,
        ..HydraulicParams::paper()
    };
    assert!(
        p.validate()
            .unwrap_err()
            .to_string()
            .starts_with("hydraulics.leakage_coeff = -0.0000000001")
    );
    let p = HydraulicParams {
        flow_gain: f64::INFINITY,
        ..HydraulicParams::paper()
    };
    assert_eq!(
        p.validate().unwrap_err().to_string(),
        "hydraulics.flow_gain = inf: must be finite"
    );
    HydraulicParams::paper().validate().unwrap();
}
