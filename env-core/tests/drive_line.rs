//! The compliant drive line (`drive.line = "compliant"`): the final-drive
//! mode against its analytic frequency, the steady-speed torque balance, the
//! review's ripple figures against the rigid line, bad configurations, and
//! snapshots.

mod common;

use std::f64::consts::TAU;
use std::sync::Arc;

use env_core::Side;
use env_core::VehicleParams;
use env_core::road::{self, Road};
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::drive_line::DriveLine;
use env_core::vehicle::layout::HULL_PITCH;
use env_core::vehicle::run::Run;
use env_core::vehicle::{Data, SIDES, Vehicle};

/// The reference vehicle: its drive line is compliant from model version 3.
fn compliant() -> VehicleParams {
    let p = VehicleParams::default();
    assert_eq!(p.drive.line, DriveLine::Compliant);
    p
}

/// The reference vehicle with the rigid drive line.
fn rigid() -> VehicleParams {
    let mut p = VehicleParams::default();
    p.drive.line = DriveLine::Rigid;
    p
}

/// Upward zero crossings of `x` sampled every `h` s, linearly interpolated (s).
fn upward_crossings(x: &[f64], h: f64) -> Vec<f64> {
    x.windows(2)
        .enumerate()
        .filter(|(_, w)| w[0] < 0.0 && w[1] >= 0.0)
        .map(|(i, w)| h * (i as f64 + w[0] / (w[0] - w[1])))
        .collect()
}

#[test]
fn the_final_drive_rings_at_the_two_inertia_frequency() {
    // The settled vehicle with the sprocket's teeth made powerless
    // (1e-3 N/m), so the sprocket is a free inertia on the final drive;
    // the final drive undamped, twisted by 1 mrad and let go. The hull's
    // pitch inertia (1e5 kg m²) also reacts the spring: it moves ω² by
    // J_s / I ≈ 1e-4 relative, below the tolerance.
    let mut p = compliant();
    p.drive.final_drive.damping_ratio = 0.0;
    let settled = Vehicle::new(p.clone())
        .unwrap()
        .rest_state()
        .unwrap()
        .to_vec();
    p.contact.tooth_stiffness = 1e-3;
    let vehicle = Vehicle::new(p.clone()).unwrap();
    let layout = vehicle.layout();
    let mut y = settled;
    let (engine, spin) = (layout.engine(Side::Left), layout.sprocket(Side::Left));
    y[engine] = y[spin] - y[HULL_PITCH] + 1e-3;
    let road: Arc<Road> = Arc::new(road::flat(100.0).unwrap());
    let mut data = Data::new(&vehicle, road, y).unwrap();
    let h = p.integration.step;
    let mut twist = Vec::new();
    for _ in 0..(0.2 / h).round() as usize {
        let y = data.state();
        twist.push(y[engine] - (y[spin] - y[HULL_PITCH]));
        vehicle.step(&mut data).unwrap();
    }
    let crossings = upward_crossings(&twist, h);
    assert!(crossings.len() >= 8, "{} crossings", crossings.len());
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    // The analytic two-inertia oscillator, from the parameters alone: the
    // powerpack's inertias reflected through both ratios, half a side.
    let fd = &p.drive.final_drive;
    let total_ratio = fd.gear_ratio * fd.output_ratio;
    let j_e = 0.5
        * (fd.engine_inertia / total_ratio.powi(2) + fd.output_inertia / fd.output_ratio.powi(2));
    let j_s = p.drive.sprocket_inertia;
    let omega = (fd.stiffness * (1.0 / j_e + 1.0 / j_s)).sqrt();
    let measured = TAU / period;
    println!("final-drive mode: measured {measured} rad/s, analytic {omega} rad/s");
    assert!(
        (measured / omega - 1.0).abs() < 2e-3,
        "measured {measured} rad/s, analytic {omega} rad/s"
    );
    // Undamped: the amplitude stays (semi-implicit Euler keeps it).
    let peak = |w: &[f64]| w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (first, last) = (peak(&twist[..400]), peak(&twist[twist.len() - 400..]));
    assert!(
        (last / first - 1.0).abs() < 0.02,
        "amplitude {first} → {last}"
    );
}

/// Means over every step (the arcs' contact forces carry content that a
/// sparser sampling aliases), from `from` s to the end of a
/// flat run at 10 km/h: engine-side rate, sprocket rate relative to the
/// hull (rad/s), final-drive torque on the sprocket from the state
/// (k δ + c δ̇, recomputed here), the drive torque, and the track's torque
/// on the sprocket (N m), left side.
fn steady_means(p: VehicleParams, from: f64, to: f64) -> [f64; 5] {
    let spec = ScenarioSpec::flat(10.0, to);
    let mut run = Run::new(p.clone(), &spec).unwrap();
    let layout = run.vehicle().layout();
    let nq = layout.nq();
    let (engine, spin) = (layout.engine(Side::Left), layout.sprocket(Side::Left));
    let fd = &p.drive.final_drive;
    let j_e = run.vehicle().mass[engine];
    let j_s = p.drive.sprocket_inertia;
    let c = 2.0 * fd.damping_ratio * (fd.stiffness * j_e * j_s / (j_e + j_s)).sqrt();
    let mut sums = [0.0; 5];
    let mut n = 0usize;
    while !run.finished() {
        run.step().unwrap();
        if run.data().time() < from {
            continue;
        }
        let m = run.measure();
        let y = run.data().state();
        let rate = y[nq + spin] - y[nq + HULL_PITCH];
        let twist = y[engine] - (y[spin] - y[HULL_PITCH]);
        let twist_rate = y[nq + engine] - rate;
        let values = [
            y[nq + engine],
            rate,
            fd.stiffness * twist + c * twist_rate,
            run.inputs().drive_torque[0],
            m.sides[0].sprocket_torque,
        ];
        for (s, v) in sums.iter_mut().zip(values) {
            *s += v;
        }
        n += 1;
    }
    sums.map(|s| s / n as f64)
}

#[test]
fn at_steady_speed_the_final_drive_carries_the_drive_torque() {
    let p = compliant();
    let r = p.running_gear.sprocket_radius;
    let [engine, sprocket, spring, drive, track] = steady_means(p, 10.0, 14.0);
    println!(
        "means: engine side {engine} rad/s, sprocket {sprocket} rad/s, final drive {spring} N m, \
         drive {drive} N m, track {track} N m"
    );
    // Forward drive turns the sprocket negatively; the track moves at the
    // hull's 10 km/h, give or take the chain's stretch and the ground slip.
    let expected = -(10.0 / 3.6) / r;
    assert!(
        (sprocket / expected - 1.0).abs() < 0.02,
        "sprocket {sprocket} rad/s, v / r = {expected} rad/s"
    );
    assert!(
        (engine / sprocket - 1.0).abs() < 1e-3,
        "engine side {engine} rad/s, sprocket {sprocket} rad/s"
    );
    // The drive torque (positive forward) reaches the sprocket as a
    // negative final-drive torque, and the track takes it.
    assert!(drive > 200.0, "mean drive torque {drive} N m");
    assert!(
        (spring + drive).abs() < 0.03 * drive,
        "final drive {spring} N m, drive {drive} N m"
    );
    assert!(
        (track - drive).abs() < 0.03 * drive,
        "track on sprocket {track} N m, drive {drive} N m"
    );
}

/// The review's two figures over `duration` s after a 6 s warm-up at
/// 10 km/h on flat road, left side, sampled every step: the share of the
/// samples with |track torque on the sprocket| < 100 N m, and the
/// sprocket speed's std / mean.
fn review_figures(p: VehicleParams, duration: f64) -> (f64, f64) {
    let warmup = 6.0;
    let spec = ScenarioSpec::flat(10.0, warmup + duration);
    let mut run = Run::new(p, &spec).unwrap();
    let layout = run.vehicle().layout();
    let nq = layout.nq();
    let spin = layout.sprocket(Side::Left);
    let (mut below, mut speeds) = (0usize, Vec::new());
    while !run.finished() {
        run.step().unwrap();
        if run.data().time() < warmup {
            continue;
        }
        let m = run.measure();
        if m.sides[0].sprocket_torque.abs() < 100.0 {
            below += 1;
        }
        let y = run.data().state();
        speeds.push((y[nq + spin] - y[nq + HULL_PITCH]).abs());
    }
    let mean = common::mean(&speeds);
    let var = speeds.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / speeds.len() as f64;
    (below as f64 / speeds.len() as f64, var.sqrt() / mean)
}

#[test]
fn the_review_figures_with_either_drive_line_on_model_version_2() {
    let old = VehicleParams::model_version_2;
    let (rigid_below, rigid_std) = review_figures(old(), 4.0);
    let mut on_old = old();
    on_old.drive.line = DriveLine::Compliant;
    let (compliant_below, compliant_std) = review_figures(on_old, 4.0);
    println!(
        "rigid: {:.1} % below 100 N m, speed std {:.2} %; compliant: {:.1} %, {:.2} %",
        100.0 * rigid_below,
        100.0 * rigid_std,
        100.0 * compliant_below,
        100.0 * compliant_std
    );
    // The review's figure for the rigid line: 58 % and 9.6 %.
    assert!((0.45..0.7).contains(&rigid_below), "rigid {rigid_below}");
    assert!((0.07..0.12).contains(&rigid_std), "rigid {rigid_std}");
    assert!(compliant_below < rigid_below);
    // The added inertia lets the speed controller (`speed_kp` 4e4)
    // ring the drive's ~5 Hz mode against the hull (see the README): the
    // compliant line's speed varies more than the rigid one's, not less.
    assert!(compliant_std > rigid_std);
    // Version 3's drive (arc teeth, compliant line) is not driven by
    // impacts: the torque is seldom near zero, and the sprocket's speed
    // varies less, though the 4.9 Hz mode still rings.
    let (below, std) = review_figures(VehicleParams::default(), 4.0);
    println!(
        "model version 3: {:.1} % below 100 N m, speed std {:.2} %",
        100.0 * below,
        100.0 * std
    );
    assert!(below < 0.1 * rigid_below, "{below} against {rigid_below}");
    assert!(std < rigid_std, "{std} against {rigid_std}");
}

#[test]
fn the_sprocket_speed_ripple_does_not_hang_on_the_damping_or_the_step() {
    let (_, reference) = review_figures(compliant(), 3.0);
    let mut damped = compliant();
    damped.drive.final_drive.damping_ratio *= 2.0;
    let (_, doubled) = review_figures(damped, 3.0);
    let mut fine = compliant();
    fine.integration.step = 5e-5;
    fine.integration.candidate_refresh = 80;
    let (_, halved) = review_figures(fine, 3.0);
    println!(
        "sprocket speed std: {:.2} %, damping doubled {:.2} %, step halved {:.2} %",
        100.0 * reference,
        100.0 * doubled,
        100.0 * halved
    );
    for (what, std) in [("damping doubled", doubled), ("step halved", halved)] {
        assert!(
            (std / reference - 1.0).abs() < 0.15,
            "{what}: {std} against {reference}"
        );
    }
}

#[test]
fn bad_drive_lines_are_refused_naming_the_field() {
    let e = VehicleParams::from_toml("[drive]\nline = \"stiff\"\n").unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("line") && text.contains("rigid") && text.contains("compliant"),
        "{text}"
    );
    let e = VehicleParams::from_toml(
        "[drive]\nline = \"compliant\"\n[drive.final_drive]\nstiffness = -1.0\n",
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid parameters: drive.final_drive.stiffness = -1: must be positive"
    );
    let e = VehicleParams::from_toml("[drive.final_drive]\nstiffnes = 1e6\n").unwrap_err();
    assert!(e.to_string().contains("stiffnes"), "{e}");
    // 1.47e9 N m/rad rings at 1.1e4 rad/s: ω h = 1.1 at 1e-4 s.
    let e = VehicleParams::from_toml(
        "[drive]\nline = \"compliant\"\n[drive.final_drive]\nstiffness = 1.47e9\n",
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("drive.final_drive.stiffness") && e.to_string().contains("ω h"),
        "{e}"
    );
    // A rigid line does not use the final drive: no step check for it.
    assert!(
        VehicleParams::from_toml(
            "[drive]\nline = \"rigid\"\n[drive.final_drive]\nstiffness = 1.47e9\n"
        )
        .is_ok()
    );
    let e = VehicleParams::from_toml(
        "[drive]\nline = \"compliant\"\n[drive.final_drive]\nengine_inertia = 0.0\noutput_inertia = 0.1\n",
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("drive.final_drive.engine_inertia"),
        "{e}"
    );
    let e = VehicleParams::from_toml("[drive.final_drive]\ngear_ratio = 0.0\n").unwrap_err();
    assert!(
        e.to_string().contains("drive.final_drive.gear_ratio"),
        "{e}"
    );
    let e = VehicleParams::from_toml("[drive.final_drive]\ndamping_ratio = 1.5\n").unwrap_err();
    assert!(
        e.to_string().contains("drive.final_drive.damping_ratio"),
        "{e}"
    );
}

#[test]
fn the_state_carries_an_engine_side_per_side_only_when_compliant() {
    let rigid = Vehicle::new(rigid()).unwrap().layout();
    let compliant = Vehicle::new(compliant()).unwrap().layout();
    assert_eq!(compliant.nq(), rigid.nq() + 2);
    assert_eq!(compliant.state_len(), rigid.state_len() + 4);
    for side in SIDES {
        assert_eq!(compliant.sprocket(side), rigid.sprocket(side));
        assert_eq!(compliant.oil_column(side), rigid.oil_column(side) + 4);
        assert!(compliant.is_angle(compliant.engine(side)));
    }
    assert_eq!(
        compliant.name(compliant.engine(Side::Right)),
        "right engine-side angle"
    );
}

#[test]
fn snapshots_round_trip_the_engine_sides() {
    let spec = ScenarioSpec::flat(10.0, 2.0);
    let mut run = Run::new(compliant(), &spec).unwrap();
    for _ in 0..3000 {
        run.step().unwrap();
    }
    let layout = run.vehicle().layout();
    let nq = layout.nq();
    // Moving: the engine sides turn with the sprockets.
    assert!(run.data().state()[nq + layout.engine(Side::Left)] < -1.0);
    let json = common::assert_resumes_bit_for_bit(&mut run, 500);
    // A compliant snapshot does not resume on a rigid vehicle.
    let rigid = Arc::new(Vehicle::new(rigid()).unwrap());
    let snapshot = serde_json::from_str(&json).unwrap();
    let e = Run::resume(rigid, run.scenario().clone(), snapshot).unwrap_err();
    assert!(e.to_string().contains("entries"), "{e}");
}
