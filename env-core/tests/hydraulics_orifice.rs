//! The orifice-valve model (`hydraulics.model = orifice`) against its
//! linearisation, independent chamber bookkeeping, the analytic locked
//! column with cavitation and the relief; and the `paper` preset against
//! today's formula, bit for bit.

mod common;

use common::HydraulicUnit;
use env_core::VehicleParams;
use env_core::env::{ActionMode, Env, EnvConfig, ResetOptions};
use env_core::hydraulics::orifice::{
    OPERATING_LOAD_PRESSURE, PAPER_FLOW_GAIN, PAPER_FLOW_PRESSURE_COEFF,
};
use env_core::hydraulics::{HydraulicModel, HydraulicParams, HydraulicState, OrificeParams, Valve};
use env_core::integrate::Rk4;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::{Vehicle, settle};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn orifice_of(p: &HydraulicParams) -> &OrificeParams {
    match &p.model {
        HydraulicModel::Orifice(o) => o,
        HydraulicModel::Paper => panic!("not the orifice model"),
    }
}

fn open(spool_command: f64) -> Valve {
    Valve::Open { spool_command }
}

fn at(load_pressure: f64) -> HydraulicState {
    HydraulicState {
        load_pressure,
        spool: 0.0,
    }
}

/// The textbook load flow of a matched, critically centred valve
/// (Merritt 1967 ch. 5), written out here rather than taken from the code:
/// Q_L = Cd w x sqrt((p_s − p_r − sgn(x) p_L) / ρ).
fn merritt_load_flow(o: &OrificeParams, x: f64, p_l: f64) -> f64 {
    let drop = o.supply_pressure - o.return_pressure - x.signum() * p_l;
    o.discharge_coeff * o.area_gradient * x * (drop / o.density).sqrt()
}

#[test]
fn the_default_orifice_valve_linearises_to_the_papers_kq_and_kc_at_pretension() {
    let p = HydraulicParams::orifice();
    let o = orifice_of(&p);
    let (x0, p0) = (o.operating_spool(), OPERATING_LOAD_PRESSURE);
    let q = |x: f64, pl: f64| p.load_flow(&at(pl), open(x));
    let (dx, dp) = (1e-9, 1e3);
    let kq = (q(x0 + dx, p0) - q(x0 - dx, p0)) / (2.0 * dx);
    let kc = -(q(x0, p0 + dp) - q(x0, p0 - dp)) / (2.0 * dp);
    assert!((kq / PAPER_FLOW_GAIN - 1.0).abs() < 1e-6, "Kq = {kq}");
    assert!(
        (kc / PAPER_FLOW_PRESSURE_COEFF - 1.0).abs() < 1e-6,
        "Kc = {kc}"
    );
    // The point is a small opening at the pretension, inside the spool range.
    assert!(x0 > 0.0 && x0 < 0.1 * p.spool_max, "x0 = {x0}");
    // And the load flow is the textbook one on both sides of null.
    for (x, pl) in [(x0, p0), (-2e-3, 5e6), (3e-3, -8e6), (-4e-3, -15e6)] {
        let expected = merritt_load_flow(o, x, pl);
        assert!((q(x, pl) / expected - 1.0).abs() < 1e-12, "{x} {pl}");
    }
}

#[test]
fn matched_edges_carry_equal_flows_and_the_supply_cannot_push_past_its_pressure() {
    let o = OrificeParams::default();
    for (x, pl) in [(2e-3, 10e6), (-1e-3, -4e6), (4e-3, 0.0)] {
        let (into_a, out_of_b) = o.edge_flows(x, pl);
        assert!((into_a / out_of_b - 1.0).abs() < 1e-12);
    }
    // Above p_s − p_r the open supply edge takes oil back: Q_L < 0 for x > 0.
    let beyond = o.supply_pressure - o.return_pressure + 1e6;
    assert!(o.load_flow(2e-3, beyond) < 0.0);
    assert_eq!(o.load_flow(0.0, 12e6), 0.0);
}

#[test]
fn the_orifice_presets_leakage_is_a_servo_cylinders_not_the_papers() {
    // At the pretension: the paper's Ctc leaks 281 L/min; servo valves'
    // data sheets give a few L/min of internal leakage.
    let per_minute = |c: f64| c * OPERATING_LOAD_PRESSURE * 60e3;
    let paper = HydraulicParams::paper();
    let orifice = orifice_of(&HydraulicParams::orifice()).clone();
    assert!(per_minute(paper.leakage_coeff) > 250.0);
    assert!(per_minute(orifice.leakage_coeff) < 5.0);
    // Holding the pretension then takes a spool of microns, not 2 mm.
    let hold = HydraulicParams::orifice().holding_spool(OPERATING_LOAD_PRESSURE);
    let leak = orifice.leakage_coeff * OPERATING_LOAD_PRESSURE;
    assert!((orifice.load_flow(hold, OPERATING_LOAD_PRESSURE) / leak - 1.0).abs() < 1e-12);
    assert!(hold < 0.02e-3, "{hold}");
}

/// Integrates from `p0` for `t_end` s at step 1e-5 s, calling `each` with
/// the time and p_L after every step.
fn run(
    p: &HydraulicParams,
    valve: Valve,
    velocity: f64,
    p0: f64,
    t_end: f64,
    mut each: impl FnMut(f64, f64),
) -> f64 {
    let h = 1e-5;
    let mut rk4 = Rk4::default();
    let mut unit = HydraulicUnit {
        params: p,
        valve,
        cylinder_velocity: velocity,
        y: [p.column(p0), 0.0],
    };
    for k in 0..(t_end / h).round() as usize {
        rk4.step(&mut unit, k as f64 * h, h);
        each((k + 1) as f64 * h, p.load_pressure(unit.y[0]));
    }
    p.load_pressure(unit.y[0])
}

#[test]
fn a_locked_column_pulled_out_cavitates_and_pulls_only_with_its_other_chamber() {
    let p = HydraulicParams::orifice();
    let o = orifice_of(&p).clone();
    let (a, v, p0) = (p.piston_area, 0.01, OPERATING_LOAD_PRESSURE);
    // Each chamber holds Vt/2 and starts at the mean ± p0/2. Pulled out by
    // δ, chamber B is compressed: p_B = p_m − p0/2 + (2 βe / Vt) A δ, by
    // its own bulk modulus, whatever A does; A cannot go below p_v, so
    // the pull F = A (p_A − p_B) is at most A (p_B − p_v).
    let k_chamber = 2.0 * p.bulk_modulus / p.oil_volume * a;
    let (mut worst_bound, mut worst_floor) = (f64::INFINITY, f64::INFINITY);
    let mut worst_path: f64 = 0.0;
    let end = run(&p, Valve::Locked, v, p0, 0.55, |t, pl| {
        let delta = v * t;
        let p_b = o.mean_pressure() - 0.5 * p0 + k_chamber * delta;
        let p_a_liquid = o.mean_pressure() + 0.5 * p0 - k_chamber * delta;
        let expected = p_a_liquid.max(o.vapour_pressure) - p_b;
        worst_path = worst_path.max((pl - expected).abs());
        worst_bound = worst_bound.min(p.cylinder_force(pl) + a * (p_b - o.vapour_pressure));
        let c = o.chambers(pl);
        worst_floor = worst_floor.min(c.a.min(c.b) - o.vapour_pressure);
    });
    assert!(
        end < -o.cavitation_load_pressure(),
        "the pull must cavitate A"
    );
    assert!(end.abs() < p.relief_pressure, "and stay below the relief");
    assert!(worst_path < 2e3, "off the analytic path by {worst_path} Pa");
    assert!(
        worst_bound > -2e3 * a,
        "pull beyond the bound by {worst_bound} N"
    );
    assert!(
        worst_floor >= 0.0,
        "a chamber below p_v by {worst_floor} Pa"
    );
    // The paper's column, without cavitation, pulls harder than physics allows.
    let paper_end = run(
        &HydraulicParams::paper(),
        Valve::Locked,
        v,
        p0,
        0.55,
        |_, _| {},
    );
    let p_b_end = o.mean_pressure() - 0.5 * p0 + k_chamber * v * 0.55;
    assert!(
        HydraulicParams::paper().cylinder_force(paper_end)
            < -a * (p_b_end - o.vapour_pressure) - 1e3
    );
}

#[test]
fn a_locked_column_pushed_in_rises_as_the_bulk_modulus_says() {
    let p = HydraulicParams::orifice();
    let o = orifice_of(&p).clone();
    let (v, p0) = (-0.01, OPERATING_LOAD_PRESSURE);
    // Both chambers liquid: dp_L/dδ = 4 βe A / Vt. Once B holds vapour
    // (p_L > 2 (p_m − p_v)), A alone is compressed: 2 βe A / Vt.
    let k_both = p.pressure_per_volume() * p.piston_area;
    let p_cav = o.cavitation_load_pressure();
    let delta_cav = (p_cav - p0) / k_both;
    let mut worst: f64 = 0.0;
    let end = run(&p, Valve::Locked, v, p0, 0.39, |t, pl| {
        let delta = -v * t;
        let expected = if delta < delta_cav {
            p0 + k_both * delta
        } else {
            p_cav + 0.5 * k_both * (delta - delta_cav)
        };
        worst = worst.max((pl - expected).abs());
    });
    assert!(end > p_cav && end < p.relief_pressure, "{end}");
    assert!(worst < 2e3, "off the analytic path by {worst} Pa");
    // The column's energy grows by the work done on it, ∫ F dδ, the force
    // summed here along the analytic path (trapezoids, exact for its
    // piecewise-linear force).
    let delta_end = -v * 0.39;
    let force = |d: f64| {
        let pl = if d < delta_cav {
            p0 + k_both * d
        } else {
            p_cav + 0.5 * k_both * (d - delta_cav)
        };
        p.cylinder_force(pl)
    };
    let work = 0.5 * (force(0.0) + force(delta_cav)) * delta_cav
        + 0.5 * (force(delta_cav) + force(delta_end)) * (delta_end - delta_cav);
    let stored = p.oil_energy(end) - p.oil_energy(p0);
    assert!((stored / work - 1.0).abs() < 1e-3, "{stored} J vs {work} J");
}

#[test]
fn the_column_rate_keeps_each_chambers_oil_account() {
    // Each chamber (Vt/2, bulk modulus βe) gains pressure at
    // (2 βe / Vt) × its net inflow; a chamber at p_v stays there. p_L's
    // rate is A's minus B's: re-computed here from the edge flows, the
    // piston's swept flow, the leakage and the relief, chamber by chamber.
    // The state's coordinate s moves as p_L while both chambers hold
    // liquid and twice as fast past cavitation (ds/dp_L = 2 there).
    let p = HydraulicParams::orifice();
    let o = orifice_of(&p).clone();
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let (mut cavitated, mut liquid) = (0, 0);
    for _ in 0..2000 {
        let pl = -45e6 + 90e6 * rng.random::<f64>();
        let x = p.spool_max * (2.0 * rng.random::<f64>() - 1.0);
        let vel = 0.2 * (2.0 * rng.random::<f64>() - 1.0);
        let (into_a, out_of_b) = o.edge_flows(x, pl);
        let chamber_to_chamber = p.piston_area * vel + o.leakage_coeff * pl + p.relief_flow(pl);
        let k = 2.0 * p.bulk_modulus / p.oil_volume;
        let (dp_a, dp_b) = (
            k * (into_a - chamber_to_chamber),
            k * (chamber_to_chamber - out_of_b),
        );
        let c = o.chambers(pl);
        let expected = if c.b <= o.vapour_pressure && pl > o.cavitation_load_pressure() {
            cavitated += 1;
            2.0 * dp_a
        } else if c.a <= o.vapour_pressure && pl < -o.cavitation_load_pressure() {
            cavitated += 1;
            -2.0 * dp_b
        } else {
            liquid += 1;
            // Both liquid: eq. 6, (4 βe / Vt)(Q_L − A dL1/dt − C_l p_L − relief).
            p.pressure_per_volume()
                * (0.5 * (into_a + out_of_b)
                    - p.piston_area * vel
                    - o.leakage_coeff * pl
                    - p.relief_flow(pl))
        };
        let got = p.rates(&at(pl), open(x), vel).column;
        assert!(
            (got - expected).abs() <= 1e-9 * expected.abs().max(1e6),
            "p_L {pl}, x {x}, v {vel}: {got} vs {expected}"
        );
    }
    assert!(cavitated > 100 && liquid > 100, "{cavitated} {liquid}");
}

#[test]
fn the_relief_valve_still_bounds_the_pressure() {
    // Locked and pushed in at 0.1 m/s: only the relief lets oil out of A
    // (B holds vapour past p_s + p_r), so p_L settles where it passes the
    // piston's flow, relief_pressure + A |v| / relief_coeff.
    let p = HydraulicParams::orifice();
    let v = -0.1;
    let expected = p.relief_pressure - p.piston_area * v / p.relief_coeff;
    let end = run(&p, Valve::Locked, v, 12e6, 0.1, |_, _| {});
    assert!((end / expected - 1.0).abs() < 1e-9, "{end} vs {expected}");
    // With the spool fully open, the supply edge takes the oil back once
    // p_A passes p_s: the valve itself holds the pressure below the relief.
    let o = orifice_of(&p).clone();
    let mut last = [0.0; 2];
    let end = run(&p, open(p.spool_max), -2.0, 0.0, 0.05, |t, pl| {
        if t > 0.04 {
            last = [last[1], pl];
        }
    });
    assert!(
        end > o.supply_pressure - o.return_pressure && end < p.relief_pressure,
        "{end}"
    );
    assert!((last[1] - last[0]).abs() < 1.0, "still moving: {last:?}");
}

#[test]
fn the_paper_preset_is_model_version_2s_hydraulics_bit_for_bit() {
    // The rates of model version 2's default, as the paper's eqs 5, 6 and
    // 8 were coded before the model field existed, against the preset on
    // random states. It differs from today's default in the model alone.
    let p = HydraulicParams::paper();
    assert_eq!(
        p,
        HydraulicParams {
            model: HydraulicModel::Paper,
            ..HydraulicParams::default()
        }
    );
    let today = |pl: f64, x: f64, vel: f64| {
        let load_flow = p.flow_gain * x - p.flow_pressure_coeff * pl;
        let net = load_flow - p.leakage_coeff * pl - p.relief_flow(pl) - p.piston_area * vel;
        4.0 * p.bulk_modulus / p.oil_volume * net
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..5000 {
        let pl = -50e6 + 100e6 * rng.random::<f64>();
        let x = p.spool_max * (2.0 * rng.random::<f64>() - 1.0);
        let vel = 2.0 * rng.random::<f64>() - 1.0;
        let got = p.rates(&at(pl), open(x), vel).column;
        assert_eq!(got.to_bits(), today(pl, x, vel).to_bits());
        let locked = p.rates(&at(pl), Valve::Locked, vel).column;
        let locked_today =
            4.0 * p.bulk_modulus / p.oil_volume * (-p.relief_flow(pl) - p.piston_area * vel);
        assert_eq!(locked.to_bits(), locked_today.to_bits());
    }
    // A config without the field is the orifice model's, from model
    // version 3; `model = "paper"` selects the preset.
    let mut json = serde_json::to_value(VehicleParams::default()).unwrap();
    assert!(json["hydraulics"]["model"]["orifice"].is_object());
    json["hydraulics"].as_object_mut().unwrap().remove("model");
    let old: VehicleParams = serde_json::from_value(json).unwrap();
    assert_eq!(old, VehicleParams::default());
    let paper: HydraulicParams = serde_json::from_str(r#"{"model": "paper"}"#).unwrap();
    assert_eq!(paper, p);
    let chosen: HydraulicParams =
        serde_json::from_str(r#"{"model": {"orifice": {"supply_pressure": 2.1e7}}}"#).unwrap();
    assert_eq!(orifice_of(&chosen).supply_pressure, 2.1e7);
    assert_eq!(
        orifice_of(&chosen).density,
        OrificeParams::default().density
    );
}

#[test]
fn bad_orifice_constants_are_rejected_naming_the_field() {
    let check = |change: fn(&mut OrificeParams), message: &str| {
        let mut o = OrificeParams::default();
        change(&mut o);
        let p = HydraulicParams {
            model: HydraulicModel::Orifice(o),
            ..HydraulicParams::default()
        };
        assert_eq!(p.validate().unwrap_err().to_string(), message);
    };
    let f = "hydraulics.model.orifice";
    check(
        |o| o.supply_pressure = 5e4,
        &format!("{f}.supply_pressure = 50000: must exceed return_pressure = 101325"),
    );
    check(
        |o| o.supply_pressure = f64::NAN,
        &format!("{f}.supply_pressure = NaN: must be finite"),
    );
    check(
        |o| o.return_pressure = -1.0,
        &format!("{f}.return_pressure = -1: must not be below vapour_pressure = 0"),
    );
    check(
        |o| o.vapour_pressure = -5.0,
        &format!("{f}.vapour_pressure = -5: must not be negative"),
    );
    check(
        |o| o.discharge_coeff = 0.0,
        &format!("{f}.discharge_coeff = 0: must be positive"),
    );
    check(
        |o| o.discharge_coeff = 1.5,
        &format!("{f}.discharge_coeff = 1.5: must not exceed 1"),
    );
    check(
        |o| o.density = -870.0,
        &format!("{f}.density = -870: must be positive"),
    );
    check(
        |o| o.area_gradient = 0.0,
        &format!("{f}.area_gradient = 0: must be positive"),
    );
    check(
        |o| o.leakage_coeff = -1.0,
        &format!("{f}.leakage_coeff = -1: must not be negative"),
    );
    HydraulicParams::orifice().validate().unwrap();
    // Kc has no knob in the orifice valve, so randomising it is refused.
    let mut config = EnvConfig::default();
    config.vehicle.hydraulics = HydraulicParams::orifice();
    config.validate().unwrap();
    config.randomisation.flow_pressure_coeff = [0.5, 1.5];
    assert!(
        config
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("randomisation.flow_pressure_coeff = 0.5: must be [1, 1]")
    );
}

#[test]
fn a_vehicle_with_the_orifice_valve_settles_at_the_same_pretension() {
    // The rest state is a static balance, whatever the valve: the orifice
    // model's settle (holding spool from its own leakage) reaches the
    // paper's pretension, which is the orifice's operating point.
    let rest = |hydraulics: HydraulicParams| {
        let vehicle = Vehicle::new(VehicleParams {
            hydraulics,
            ..VehicleParams::default()
        })
        .unwrap();
        let y = vehicle.rest_state().unwrap().to_vec();
        settle::measure_state(&vehicle, &y).unwrap()
    };
    let (paper, orifice) = (
        rest(HydraulicParams::paper()),
        rest(HydraulicParams::orifice()),
    );
    for (a, b) in paper.sides.iter().zip(&orifice.sides) {
        assert!(
            (b.load_pressure / a.load_pressure - 1.0).abs() < 0.01,
            "{} {}",
            a.load_pressure,
            b.load_pressure
        );
        assert!(
            (b.load_pressure / OPERATING_LOAD_PRESSURE - 1.0).abs() < 0.01,
            "{} against the operating point {OPERATING_LOAD_PRESSURE}",
            b.load_pressure
        );
        assert!(
            b.envelope_error.abs() < 0.005,
            "L − L0 = {}",
            b.envelope_error
        );
    }
}

#[test]
fn an_env_with_the_orifice_valve_snapshots_and_continues_bit_identically() {
    let mut config = EnvConfig {
        scenario: ScenarioSpec::Flat {
            speed_kmh: 20.0,
            duration: 1.0,
        },
        action_mode: ActionMode::Valve,
        ..EnvConfig::default()
    };
    config.vehicle.hydraulics = HydraulicParams::orifice();
    let mut env = Env::valve_mode(config.clone()).unwrap();
    env.reset(Some(3), &ResetOptions::default()).unwrap();
    let action = [0.3, -0.2];
    for _ in 0..5 {
        env.step(&action).unwrap();
    }
    let bytes = env.snapshot().unwrap();
    let steps = |env: &mut Env| -> Vec<u32> {
        (0..5)
            .flat_map(|_| env.step(&action).unwrap().0)
            .map(f32::to_bits)
            .collect()
    };
    let original = steps(&mut env);
    let mut restored = Env::valve_mode(config).unwrap();
    restored.restore(&bytes).unwrap();
    assert_eq!(original, steps(&mut restored));
}

#[test]
fn a_locked_column_driven_across_cavitation_returns_to_its_pressure() {
    // The piston swings ±1.4 mm about the pretension at 7.5 Hz, so p_L
    // passes the +21.1 MPa of cavitation twice a cycle. A shut column's p_L
    // is a function of the piston's travel alone: after whole cycles it is
    // back where it started. Stepped explicitly at the vehicle's 1/3000 s,
    // as the vehicle's integrator steps it. Integrating p_L itself, whose
    // rate halves at the bound, each crossing step took the wrong rate for
    // part of the step, and the column drifted.
    let p = HydraulicParams::orifice();
    let o = orifice_of(&p).clone();
    let p0 = OPERATING_LOAD_PRESSURE;
    let k_both = p.pressure_per_volume() * p.piston_area;
    let (stroke, omega) = (13e6 / k_both, 2.0 * std::f64::consts::PI * 7.5);
    let (h, per_cycle, cycles) = (1.0 / 3000.0, 400, 100);
    let mut unit = HydraulicUnit {
        params: &p,
        valve: Valve::Locked,
        cylinder_velocity: 0.0,
        y: [p.column(p0), 0.0],
    };
    let (mut dy, mut highest) = (Vec::new(), f64::NEG_INFINITY);
    for k in 0..per_cycle * cycles {
        // Pushed in first: dL1/dt = −stroke ω cos(ω t).
        unit.cylinder_velocity = -stroke * omega * (omega * k as f64 * h).cos();
        env_core::integrate::Ode::rates(&mut unit, 0.0, &mut dy);
        unit.y[0] += h * dy[0];
        highest = highest.max(p.load_pressure(unit.y[0]));
    }
    assert!(highest > o.cavitation_load_pressure() + 1e6, "{highest}");
    let end = p.load_pressure(unit.y[0]);
    assert!(
        (end - p0).abs() < 1e3,
        "p_L {end} Pa after {cycles} cycles, from {p0}"
    );
}
