//! The arc tooth profile (`contact.tooth_profile = "arcs"`): its geometry
//! against hand-computed circle–circle distances, the load sharing over
//! the wrap at rest under drive torque, the torque's continuity at steady
//! speed against the notch, and bad configurations refused.

mod common;

use std::f64::consts::PI;
use std::sync::Arc;

use env_core::VehicleParams;
use env_core::road;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::params::{ToothArcs, ToothProfile};
use env_core::vehicle::run::Run;
use env_core::vehicle::settle;
use env_core::vehicle::{Data, Feature, Inputs, SIDES, Vehicle};

/// The reference sprocket: pitch radius (m), teeth, pins clear the tips
/// this far above the pitch circle (m). vehicle.md; `contact.tooth_height`.
const PITCH_RADIUS: f64 = 0.327;
const TEETH: usize = 11;
const TOOTH_HEIGHT: f64 = 0.05;

fn arcs_params() -> VehicleParams {
    let mut p = VehicleParams::default();
    p.contact.tooth_profile = ToothProfile::Arcs;
    p
}

/// ISO 606's tooth form recomputed here from d1 = 30 mm, z = 11 (mm → m):
/// r_i = 0.505 d1 + 0.069 d1^⅓, α = 140° − 90°/z, r_e = 0.008 d1 (z² + 180).
struct Iso {
    pin: f64,
    root: f64,
    half_seat: f64,
    flank: f64,
}

fn iso() -> Iso {
    let d1: f64 = 30.0;
    let z = TEETH as f64;
    Iso {
        pin: d1 / 2.0 * 1e-3,
        root: (0.505 * d1 + 0.069 * d1.powf(1.0 / 3.0)) * 1e-3,
        half_seat: 0.5 * (140.0 - 90.0 / z) * PI / 180.0,
        flank: 0.008 * d1 * (z * z + 180.0) * 1e-3,
    }
}

type P = (f64, f64);

fn sub(a: P, b: P) -> P {
    (a.0 - b.0, a.1 - b.1)
}
fn norm(a: P) -> f64 {
    a.0.hypot(a.1)
}
fn unit(a: P) -> P {
    let n = norm(a);
    (a.0 / n, a.1 / n)
}
fn at(c: P, r: f64, d: P) -> P {
    (c.0 + r * d.0, c.1 + r * d.1)
}

/// The right flank's centre F and the corner T where it meets the tip
/// circle R_t = R_p + h − r_pin, solved as the intersection of two circles
/// by the law of cosines.
fn construction(g: &Iso) -> (P, P, f64) {
    let o = (0.0, PITCH_RADIUS);
    let u = (g.half_seat.sin(), -g.half_seat.cos());
    let f = at(o, g.root + g.flank, u);
    let tip = PITCH_RADIUS + TOOTH_HEIGHT - g.pin;
    // Angle at the hub between F and T: cos γ = (|F|² + R_t² − r_e²) / (2 |F| R_t);
    // T is turned from F towards the gap (smaller x).
    let df = norm(f);
    let gamma = ((df * df + tip * tip - g.flank * g.flank) / (2.0 * df * tip)).acos();
    let phi = f.0.atan2(f.1) - gamma;
    (f, (tip * phi.sin(), tip * phi.cos()), tip)
}

#[test]
fn pin_to_arc_distances_match_hand_geometry() {
    let g = iso();
    let arcs = ToothArcs::default();
    for (name, mine, theirs) in [
        ("pin_radius", g.pin, arcs.pin_radius),
        ("root_radius", g.root, arcs.root_radius),
        ("seating_angle", 2.0 * g.half_seat, arcs.seating_angle),
        ("flank_radius", g.flank, arcs.flank_radius),
    ] {
        assert!(
            (mine - theirs).abs() < 1e-12,
            "{name}: ISO {mine} vs default {theirs}"
        );
    }
    let geometry = arcs.geometry(PITCH_RADIUS, TOOTH_HEIGHT);
    let (f, t, tip) = construction(&g);
    assert!((geometry.tip_radius() - tip).abs() < 1e-12);
    let o = (0.0, PITCH_RADIUS);
    let u = (g.half_seat.sin(), -g.half_seat.cos());
    let delta = 5e-4;
    // (pin centre, expected feature, penetration, normal on the pin)
    let down = (0.0, -1.0);
    let root45 = unit((1.0, -1.0));
    let flank_dir = unit((
        0.5 * (-u.0 + unit(sub(t, f)).0),
        0.5 * (-u.1 + unit(sub(t, f)).1),
    ));
    let corner_dir = unit((
        0.5 * (unit(sub(t, f)).0 + unit(t).0),
        0.5 * (unit(sub(t, f)).1 + unit(t).1),
    ));
    let mid = PI / TEETH as f64;
    let cases: Vec<(&str, P, Feature, f64, P)> = vec![
        // 1 mm below O: the root arc r_i about O, inside it.
        (
            "root, straight down",
            at(o, 1e-3, down),
            Feature::Root,
            1e-3 + g.pin - g.root,
            (0.0, 1.0),
        ),
        (
            "root, 45°",
            at(o, 1e-3, root45),
            Feature::Root,
            1e-3 + g.pin - g.root,
            (-root45.0, -root45.1),
        ),
        // Seated at O: r_i − r_pin of play all round, no contact.
        ("seated", o, Feature::Root, g.pin - g.root, (0.0, 1.0)),
        // Half-way up the flank, δ into the convex arc r_e about F.
        (
            "flank",
            at(f, g.flank + g.pin - delta, flank_dir),
            Feature::Flank,
            delta,
            flank_dir,
        ),
        // At the tooth's middle, δ into the tip circle.
        (
            "tip",
            (
                (tip + g.pin - delta) * mid.sin(),
                (tip + g.pin - delta) * mid.cos(),
            ),
            Feature::Tip,
            delta,
            (mid.sin(), mid.cos()),
        ),
        // Over the corner T, δ into it.
        (
            "corner",
            at(t, g.pin - delta, corner_dir),
            Feature::Corner,
            delta,
            corner_dir,
        ),
    ];
    for (name, p, feature, depth, normal) in cases {
        for mirror in [1.0, -1.0] {
            let c = geometry.contact(mirror * p.0, p.1);
            if name != "seated" {
                assert_eq!(c.feature, feature, "{name} ×{mirror}");
            }
            assert!(
                (c.depth - depth).abs() < 1e-9,
                "{name} ×{mirror}: depth {} vs {depth}",
                c.depth
            );
            if depth > 0.0 {
                assert!(
                    (c.normal[0] - mirror * normal.0).abs() < 1e-9
                        && (c.normal[1] - normal.1).abs() < 1e-9,
                    "{name} ×{mirror}: normal {:?} vs {normal:?}",
                    c.normal
                );
            }
        }
    }
    // Brute force: the profile sampled as points (root, flanks, tip land,
    // both halves), the pin's penetration r_pin − (distance to the nearest
    // point), over a grid of pin centres in the gap's mouth.
    let mut profile = Vec::new();
    let m = 20_000;
    let (f_start, f_end) = {
        let a = (-u.0).atan2(-u.1);
        let d = sub(t, f);
        (a, d.0.atan2(d.1))
    };
    let t_start = t.0.atan2(t.1);
    for k in 0..=m {
        let s = k as f64 / m as f64;
        let phi = -g.half_seat + 2.0 * g.half_seat * s;
        profile.push(at(o, g.root, (phi.sin(), -phi.cos())));
        let psi = f_start + (f_end - f_start) * s;
        profile.push(at(f, g.flank, (psi.sin(), psi.cos())));
        let theta = t_start + (mid - t_start) * s;
        profile.push((tip * theta.sin(), tip * theta.cos()));
    }
    let mirrored: Vec<P> = profile.iter().map(|p| (-p.0, p.1)).collect();
    profile.extend(mirrored);
    let mut tested = 0;
    for ix in -40..=40 {
        for iy in -10..=60 {
            let p = (ix as f64 * 1.5e-3, PITCH_RADIUS + iy as f64 * 1e-3);
            let c = geometry.contact(p.0, p.1);
            if c.depth > 0.5 * g.pin {
                continue; // the centre is inside the tooth: not a pin in the gap
            }
            let nearest = profile
                .iter()
                .map(|q| norm(sub(p, *q)))
                .fold(f64::INFINITY, f64::min);
            assert!(
                (g.pin - nearest - c.depth).abs() < 2e-6,
                "pin at {p:?}: {:?} depth {} vs sampled {}",
                c.feature,
                c.depth,
                g.pin - nearest
            );
            tested += 1;
        }
    }
    assert!(tested > 2000, "only {tested} grid pins in the gap");
}

/// Pins sharing the drive, per side, averaged over the last half of
/// `time` s from rest: the sprockets turned by their parking-brake torque
/// of the rest state plus `extra` N m forward, ramped in over the first
/// quarter. Returns the mean loaded pins and the mean number of pins whose
/// moment on the sprocket is in the sense of the net torque and above 10 %
/// of it.
fn driven_from_rest(params: VehicleParams, extra: f64, time: f64) -> ([f64; 2], [f64; 2]) {
    let vehicle = Arc::new(Vehicle::new(params).unwrap());
    let y0 = vehicle.rest_state().unwrap().to_vec();
    let mut data = Data::new(&vehicle, Arc::new(road::flat(100.0).unwrap()), y0.clone()).unwrap();
    let layout = vehicle.layout();
    let h = vehicle.params().integration.step;
    let hold = settle::parking_brake(&vehicle, &y0)
        .unwrap()
        .torques(layout, &y0);
    let steps = (time / h) as usize;
    let (mut loaded, mut sharing, mut n) = ([0.0; 2], [0.0; 2], 0.0);
    for k in 0..steps {
        let ramp = (k as f64 * h / (0.25 * time)).min(1.0);
        data.inputs = Inputs {
            drive_torque: hold.map(|t| t + ramp * extra),
            ..Inputs::default()
        };
        vehicle.step(&mut data).unwrap();
        if k >= steps / 2 {
            vehicle.probe(&mut data);
            let probe = data.probe();
            for s in 0..SIDES.len() {
                let net = probe.sprocket_torque[s];
                loaded[s] += probe.loaded_pins[s] as f64;
                sharing[s] += probe.pin_torques[s]
                    .iter()
                    .filter(|m| *m * net.signum() > 0.1 * net.abs())
                    .count() as f64;
            }
            n += 1.0;
        }
    }
    (loaded.map(|x| x / n), sharing.map(|x| x / n))
}

#[test]
fn drive_torque_from_rest_is_shared_over_the_wrap() {
    // 6 kN m a sprocket on top of the rest state's holding torque, about
    // half of what a 5 % grade needs for this 34 t vehicle.
    let (loaded, sharing) = driven_from_rest(arcs_params(), 6000.0, 0.6);
    let (notch_loaded, notch_sharing) = driven_from_rest(VehicleParams::default(), 6000.0, 0.6);
    eprintln!(
        "from rest, +6 kN m: loaded pins arcs {loaded:?} notch {notch_loaded:?}; \
         pins carrying > 10 % of the torque arcs {sharing:?} notch {notch_sharing:?}"
    );
    // Measured (1e-4 s, symplectic): arcs 2.51 pins above 10 % of the
    // torque, 5.57 loaded; the notch 1.67 and 6.01, one flank pin taking
    // the whole torque between hand-overs while the rest only seat
    // radially on the flat bottom.
    for s in 0..2 {
        assert!(loaded[s] > 1.5, "side {s}: {} loaded pins", loaded[s]);
        assert!(
            sharing[s] > 2.2,
            "side {s}: {} pins share the torque",
            sharing[s]
        );
    }
}

/// Share of the samples (every step over `measure` s after `warmup` s) with
/// the track's torque on the sprocket below 10 % of its mean magnitude,
/// per side, at steady 10 km/h on flat ground; and the mean loaded pins.
fn steady(params: VehicleParams, warmup: f64, measure: f64) -> ([f64; 2], [f64; 2]) {
    let h = params.integration.step;
    let spec = ScenarioSpec::flat(10.0, warmup + measure);
    let mut run = Run::new(params, &spec).unwrap();
    let (mut torque, mut loaded) = ([Vec::new(), Vec::new()], [0.0; 2]);
    let steps = ((warmup + measure) / h).round() as usize;
    let first = (warmup / h).round() as usize;
    for k in 0..steps {
        run.step().unwrap();
        if k >= first {
            run.measure();
            let probe = run.data().probe();
            for s in 0..2 {
                torque[s].push(probe.sprocket_torque[s]);
                loaded[s] += probe.loaded_pins[s] as f64;
            }
        }
    }
    let mut below = [0.0; 2];
    for s in 0..2 {
        let t = &torque[s];
        let mean = t.iter().map(|x| x.abs()).sum::<f64>() / t.len() as f64;
        below[s] = t.iter().filter(|x| x.abs() < 0.1 * mean).count() as f64 / t.len() as f64;
        loaded[s] /= t.len() as f64;
    }
    (below, loaded)
}

#[test]
fn arcs_drive_the_track_without_impacts_at_10_kmh() {
    let (arcs, arcs_loaded) = steady(arcs_params(), 6.0, 2.0);
    let (notch, notch_loaded) = steady(VehicleParams::default(), 6.0, 2.0);
    eprintln!(
        "10 km/h, torque below 10 % of its mean: arcs {arcs:?} notch {notch:?}; \
         loaded pins arcs {arcs_loaded:?} notch {notch_loaded:?}"
    );
    // Measured (1e-4 s, symplectic, 6 s to settle, 2 s measured): arcs
    // 15.6 %, notch 60.6 % (the review's 58 % below 100 N m); the notch
    // drives by impacts, the arcs keep their pins on the flanks.
    for (s, below) in arcs.iter().enumerate() {
        assert!(*below < 0.3, "side {s}: arcs below 10 % of mean {below}");
    }
}

#[test]
fn bad_tooth_profiles_are_refused() {
    let toml_err = |text: &str| VehicleParams::from_toml(text).unwrap_err().to_string();
    let e = toml_err("[contact]\ntooth_profile = \"gear\"\n");
    assert!(e.contains("tooth_profile"), "{e}");
    let e = toml_err(
        "[contact]\ntooth_profile = \"arcs\"\n[contact.tooth_arcs]\nroot_radius = 0.014\n",
    );
    assert!(e.contains("contact.tooth_arcs.root_radius"), "{e}");
    let e = toml_err(
        "[contact]\ntooth_profile = \"arcs\"\n[contact.tooth_arcs]\nflank_radius = 0.02\n",
    );
    assert!(e.contains("contact.tooth_arcs.flank_radius"), "{e}");
    let e =
        toml_err("[contact]\ntooth_profile = \"arcs\"\n[contact.tooth_arcs]\npin_radius = -0.01\n");
    assert!(e.contains("contact.tooth_arcs.pin_radius"), "{e}");
    let e = toml_err(
        "[contact]\ntooth_profile = \"arcs\"\n[contact.tooth_arcs]\nseating_angle = 3.5\n",
    );
    assert!(e.contains("contact.tooth_arcs.seating_angle"), "{e}");
    let e = toml_err("[contact]\ntooth_profile = \"arcs\"\n[contact.tooth_arcs]\nwidth = 1.0\n");
    assert!(e.contains("width"), "{e}");
    // Read, and valid.
    let p = VehicleParams::from_toml("[contact]\ntooth_profile = \"arcs\"\n").unwrap();
    assert_eq!(p.contact.tooth_profile, ToothProfile::Arcs);
    // The default from model version 3; the notch stays selectable.
    assert_eq!(
        VehicleParams::default().contact.tooth_profile,
        ToothProfile::Arcs
    );
    let p = VehicleParams::from_toml("[contact]\ntooth_profile = \"notch\"\n").unwrap();
    assert_eq!(p.contact.tooth_profile, ToothProfile::Notch);
}
