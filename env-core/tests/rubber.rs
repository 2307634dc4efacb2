//! Compliant running gear (issue 18): the rubber tyres' wheel hop against
//! its linearised estimate, the ride on a flat road against the steel
//! model, and the configuration's checks. The static targets with rubber
//! are in `vehicle_static.rs`.

mod common;

use std::f64::consts::TAU;
use std::sync::Arc;

use env_core::VehicleParams;
use env_core::road;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::layout::{HULL_PITCH, HULL_Z};
use env_core::vehicle::rubber::RunningGear;
use env_core::vehicle::run::Run;
use env_core::vehicle::{Data, SIDES, Vehicle};

/// The reference vehicle: rubber tyres and pads from model version 3.
fn rubber_params() -> VehicleParams {
    let p = VehicleParams::default();
    assert_eq!(p.contact.running_gear, RunningGear::Rubber);
    p
}

/// The reference vehicle with version 2's steel running gear.
fn steel_params() -> VehicleParams {
    let mut p = VehicleParams::default();
    p.contact.running_gear = RunningGear::Steel;
    p
}

/// Frequency of the largest spectral peak of `x` (sampled every `h` s)
/// in [`lo`, `hi`] Hz: a Hann-windowed DFT searched on a 0.05 Hz grid,
/// after removing the least-squares line (the hull's slow motion).
fn peak_frequency(x: &[f64], h: f64, lo: f64, hi: f64) -> f64 {
    let n = x.len() as f64;
    let (mt, mx) = ((n - 1.0) / 2.0, x.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        sxy += (i as f64 - mt) * (v - mx);
        sxx += (i as f64 - mt).powi(2);
    }
    let slope = sxy / sxx;
    let y: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let hann = 0.5 - 0.5 * (TAU * i as f64 / (n - 1.0)).cos();
            (v - mx - slope * (i as f64 - mt)) * hann
        })
        .collect();
    let power = |f: f64| {
        let (mut re, mut im) = (0.0, 0.0);
        for (i, v) in y.iter().enumerate() {
            let (s, c) = (TAU * f * i as f64 * h).sin_cos();
            re += v * c;
            im -= v * s;
        }
        re * re + im * im
    };
    let steps = ((hi - lo) / 0.05) as usize;
    (0..=steps)
        .map(|k| lo + 0.05 * k as f64)
        .map(|f| (f, power(f)))
        .fold((lo, -1.0), |best, fp| if fp.1 > best.1 { fp } else { best })
        .0
}

/// Free decay of road wheel 3 (left) from rest, kicked by an arm rate
/// that moves the wheel centre at 0.05 m/s: the frequency of its arm
/// angle relative to the hull over 0.25 s (Hz).
fn measured_hop(vehicle: &Vehicle) -> f64 {
    let layout = vehicle.layout();
    let nq = layout.nq();
    let mut y = vehicle.rest_state().unwrap().to_vec();
    let [ax, az, aa] = layout.arms(SIDES[0]);
    let k = 2;
    let arm = &vehicle.road_arm;
    let rate = 0.05 / vehicle.params().suspension.pivot_offset[0].abs();
    let (sin, cos) = y[aa + k].sin_cos();
    // Turn the arm about its pivot: the centre of mass moves with it.
    y[nq + aa + k] += rate;
    y[nq + ax + k] += -rate * arm.pivot_to_cm * sin;
    y[nq + az + k] += rate * arm.pivot_to_cm * cos;
    let mut data = Data::new(vehicle, Arc::new(road::flat(100.0).unwrap()), y).unwrap();
    let h = vehicle.params().integration.step;
    let mut angle = Vec::new();
    for _ in 0..(0.25 / h) as usize {
        vehicle.step(&mut data).unwrap();
        let y = data.state();
        angle.push(y[aa + k] - y[HULL_PITCH]);
    }
    peak_frequency(&angle, h, 10.0, 120.0)
}

#[test]
fn the_rubber_wheel_hop_matches_its_linearised_two_mass_estimate() {
    let rubber = Vehicle::new(rubber_params()).unwrap();
    let model = rubber.rubber.expect("rubber model");
    let estimate = model.hop.omega / TAU;
    let measured = measured_hop(&rubber);
    let steel = measured_hop(&Vehicle::new(steel_params()).unwrap());
    eprintln!(
        "wheel hop: estimate {estimate:.2} Hz ({:?}), rubber measured {measured:.2} Hz, \
         steel measured {steel:.2} Hz",
        model.hop
    );
    // The estimate lumps the shoes' 28 kg under the wheel into the pad
    // springs and holds the neighbouring wheels still: 10 % covers that,
    // and steel's hop lies outside it.
    assert!(
        (measured / estimate - 1.0).abs() < 0.10,
        "measured {measured:.2} Hz, estimated {estimate:.2} Hz"
    );
}

/// What a flat road at 30 km/h does to the hull and the wheels, over the
/// last 2 s of 6 s.
struct Ride {
    /// RMS of the hull's vertical acceleration, unweighted (m/s²).
    rms: f64,
    /// Its ISO 2631-1 W_k-weighted RMS (m/s²).
    wk_rms: f64,
    /// Share of its mean square above 20 Hz.
    share_above_20_hz: f64,
    /// Smallest road-wheel load, either side (N).
    min_wheel_load: f64,
}

fn flat_ride(params: VehicleParams) -> Ride {
    let (duration, window) = (6.0, 2.0);
    let mut run = Run::new(params, &ScenarioSpec::flat(30.0, duration)).unwrap();
    let h = run.vehicle().params().integration.step;
    let rate = run.vehicle().layout().nq() + HULL_Z;
    let start = ((duration - window) / h).round() as usize;
    let mut accel = Vec::new();
    let mut min_wheel_load = f64::INFINITY;
    let mut before = run.ride();
    for step in 0..(duration / h).round() as usize {
        if step == start {
            before = run.ride();
        }
        let z_rate = run.data().state()[rate];
        run.step().unwrap();
        if step >= start {
            accel.push((run.data().state()[rate] - z_rate) / h);
            let m = run.measure();
            assert!(
                (m.speed * 3.6 / 30.0 - 1.0).abs() < 0.03,
                "speed {}",
                m.speed
            );
            let wheels = &run.data().probe().wheel_force;
            for side in wheels {
                min_wheel_load = side[..6].iter().copied().fold(min_wheel_load, f64::min);
            }
        }
    }
    let n = accel.len();
    let total: f64 = accel.iter().map(|a| a * a).sum();
    // One-sided DFT power of the bins at and below 20 Hz (Parseval).
    let bins = (20.0 * n as f64 * h) as usize;
    let below: f64 = (0..=bins)
        .map(|k| {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, a) in accel.iter().enumerate() {
                let (s, c) = (TAU * (k * i) as f64 / n as f64).sin_cos();
                re += a * c;
                im -= a * s;
            }
            (if k == 0 { 1.0 } else { 2.0 }) * (re * re + im * im) / n as f64
        })
        .sum();
    Ride {
        rms: (total / n as f64).sqrt(),
        wk_rms: run.ride().since(&before).rms(),
        share_above_20_hz: 1.0 - below / total,
        min_wheel_load,
    }
}

#[test]
fn rubber_tyres_keep_the_wheels_loaded_at_30_km_h_where_steel_unloads_them() {
    let steel = flat_ride(steel_params());
    let rubber = flat_ride(rubber_params());
    let model = Vehicle::new(rubber_params()).unwrap().rubber.unwrap();
    let static_load = model.hop.wheel_load;
    for (name, r) in [("steel", &steel), ("rubber", &rubber)] {
        eprintln!(
            "flat 30 km/h, last 2 s of 6, {name}: vertical acceleration RMS {:.3} m/s², W_k RMS \
             {:.3} m/s², {:.1} % of its mean square above 20 Hz; smallest wheel load {:.0} N \
             (static {static_load:.0} N)",
            r.rms,
            r.wk_rms,
            100.0 * r.share_above_20_hz,
            r.min_wheel_load
        );
    }
    // On a flat road the only excitation is the track's polygon: shoes
    // pass at 45 Hz at 30 km/h. Steel's wheel hop (39.8 Hz, ζ ≈ 0.12) sits
    // just below it and amplifies it about 2.6 times (1 / |1 − r² + 2iζr|,
    // r = 1.13), so wheel loads swing nearly to zero. The tyre moves the hop
    // to 28.5 Hz (r = 1.58, ζ = η/2 = 0.075: gain 0.66), four times less:
    // a wheel then keeps at least half its static load.
    assert!(
        rubber.min_wheel_load > 0.5 * static_load,
        "rubber: smallest wheel load {:.0} N of a static {static_load:.0} N",
        rubber.min_wheel_load
    );
    // The hull's weighted vibration falls with it (the 45 Hz line that
    // dominates it enters mostly through other paths: see the README).
    assert!(
        rubber.wk_rms < steel.wk_rms,
        "W_k RMS rubber {:.3} m/s², steel {:.3} m/s²",
        rubber.wk_rms,
        steel.wk_rms
    );
}

#[test]
fn bad_rubber_configuration_is_refused_naming_the_field() {
    for (text, expected) in [
        ("[contact]\nrunning_gear = \"rubbr\"\n", "running_gear"),
        (
            "[contact.rubber]\npoisson_ratio = 0.5\n",
            "contact.rubber.poisson_ratio = 0.5: must be below 0.5",
        ),
        (
            "[contact.rubber]\ntyre_thickness = 0\n",
            "contact.rubber.tyre_thickness = 0",
        ),
        (
            "[contact.rubber]\nloss_factor = -0.1\n",
            "contact.rubber.loss_factor = -0.1",
        ),
        ("[contact.rubber]\ntyre_widht = 0.3\n", "tyre_widht"),
    ] {
        let e = VehicleParams::from_toml(text).unwrap_err();
        assert!(e.to_string().contains(expected), "{text}: {e}");
    }
    let p = VehicleParams::from_toml("[contact]\nrunning_gear = \"rubber\"\n").unwrap();
    assert_eq!(p, rubber_params());
    // Written out and read back (TOML round trips are in params.rs).
    let rubber = serde_json::to_string(&p).unwrap();
    assert_eq!(VehicleParams::from_json(&rubber).unwrap(), p);
    assert!(rubber.contains(r#""running_gear":"rubber""#), "{rubber}");
}

#[test]
fn a_tyre_over_a_shoe_joint_reports_a_finite_gap() {
    // Class D at 40 km/h, road seed 2, the envelope PID: at t = 23.29 s a
    // right road wheel sat over a joint with no patch on either shoe, and
    // its gap read as infinite, which the metrics counted as a derailment
    // (a wheel lifted past 80 mm) while its neighbours rolled on 2–6 mm
    // deep. The gap to the running surface's end is what it is, as with
    // steel.
    use env_core::control::envelope_pid::{EnvelopePid, Preset};
    let params = VehicleParams::default();
    let mut pid = EnvelopePid::preset(&Vehicle::new(params.clone()).unwrap(), Preset::Tuned);
    let mut run = Run::new(params, &ScenarioSpec::class_d(40.0, 2)).unwrap();
    let mut largest: f64 = 0.0;
    while !run.finished() {
        run.step_with(&mut pid).unwrap();
        if run.data().time() > 22.0 {
            let m = run.measure();
            for s in &m.sides {
                for (k, gap) in s.wheel_gaps.iter().enumerate() {
                    assert!(
                        gap.is_finite(),
                        "road wheel {} at {} s",
                        k + 1,
                        run.data().time()
                    );
                    largest = largest.max(*gap);
                }
                assert!(!s.derailed, "derailed at {} s", run.data().time());
            }
        }
    }
    assert!(largest > 0.0 && largest < 0.08, "largest gap {largest} m");
}
