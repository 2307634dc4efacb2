//! Each controller's basic behaviour on the multibody vehicle.

use std::sync::Arc;

use baselines::road_wheel::{HuhEstimated, Link, Sensitivities};
use env_core::VehicleParams;
use env_core::control::envelope_pid::{EnvelopePid, Preset};
use env_core::control::{ControlContext, Locked, TensionerController};
use env_core::road;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::drive::Brake;
use env_core::vehicle::measure::Measurements;
use env_core::vehicle::run::Run;
use env_core::vehicle::{Data, Inputs, Vehicle, settle};

/// Physics steps in `seconds` at the default step.
fn steps(seconds: f64) -> usize {
    (seconds / VehicleParams::default().integration.step).round() as usize
}

fn vehicle() -> Vehicle {
    Vehicle::new(VehicleParams::default()).unwrap()
}

/// The settled vehicle on flat ground with the parking brake on its
/// sprockets, as the settle holds it: a static vehicle. (Creeping at 0.1
/// km/h would not do: the arc teeth let the chain roll at the speed asked,
/// and θref follows the chain's phase round the wheels.)
struct Parked {
    vehicle: Arc<Vehicle>,
    data: Data,
    brake: Brake,
}

impl Parked {
    fn new(vehicle: Vehicle) -> Self {
        let y = vehicle.rest_state().unwrap().to_vec();
        let brake = settle::parking_brake(&vehicle, &y).unwrap();
        let road = Arc::new(road::flat(1000.0).unwrap());
        let data = Data::new(&vehicle, road, y).unwrap();
        Self {
            vehicle: Arc::new(vehicle),
            data,
            brake,
        }
    }

    fn context(&self) -> ControlContext<'_> {
        ControlContext {
            vehicle: &self.vehicle,
            state: self.data.state(),
            time: self.data.time(),
            step: self.vehicle.params().integration.step,
        }
    }

    fn step_with(&mut self, controller: &mut dyn TensionerController) {
        let valve = controller.valves(&self.context());
        let drive_torque = self.brake.torques(self.vehicle.layout(), self.data.state());
        self.data.inputs = Inputs {
            valve,
            drive_torque,
        };
        self.vehicle.step(&mut self.data).unwrap();
    }

    fn measure(&mut self) -> Measurements {
        self.vehicle.measure(&mut self.data)
    }
}

#[test]
fn envelope_pid_drives_theta_to_a_constant_theta_ref() {
    // Ask for an envelope 1 cm longer than the design's: θref moves by about
    // −0.01 / 0.365 rad (vehicle.md's dL/dθ) and stays there.
    let mut v = vehicle();
    v.l0 += 0.01;
    let mut pid = EnvelopePid::preset(&v, Preset::Tuned);
    let theta0 = v.params().tensioner.theta0;
    let mut run = Parked::new(v);
    let mut refs = Vec::new();
    let mut mean = [0.0; 2];
    for step in 0..steps(4.0) {
        run.step_with(&mut pid);
        if step >= steps(3.0) && step % steps(0.05) == 0 {
            let c = run.context();
            let theta_ref = pid.theta_ref();
            refs.push(theta_ref[0]);
            for (s, side) in env_core::vehicle::SIDES.into_iter().enumerate() {
                let error = c.idler_angle(side) - theta_ref[s];
                // The tuned gains keep a limit cycle of ±2.3 mrad at 1.7 Hz,
                // the hull's bounce, which θref sees through the wheels
                // (±0.8 mm of L): bounded, not decaying.
                assert!(error.abs() < 3e-3, "θ − θref = {error} rad at {} s", c.time);
                mean[s] += error / 20.0;
            }
        }
    }
    for (s, error) in mean.iter().enumerate() {
        assert!(
            error.abs() < 2e-4,
            "side {s}: θ − θref = {error} rad on average"
        );
    }
    // θref moved the right way, by at least what rigid wheels would need
    // (a tighter track pulls the arms in, so the idler must go further), and
    // the envelope is where it was asked to be.
    let moved = refs[0] - theta0;
    assert!(
        moved < -0.01 / 0.365 && moved > -2.0 * 0.01 / 0.365,
        "θref − θ0 = {moved} rad"
    );
    let m = run.measure();
    for s in &m.sides {
        assert!(
            s.envelope_error.abs() < 1e-3,
            "L − L0 = {} m",
            s.envelope_error
        );
    }
    let spread = refs.iter().fold(0.0f64, |m, r| m.max((r - refs[0]).abs()));
    assert!(spread < 0.02 * moved.abs(), "θref wandered by {spread} rad");
}

#[test]
fn locked_tensioner_moves_only_by_the_oils_compliance() {
    // Valve closed, no leakage: the oil column is a spring k_oil = 4 βe A² / Vt
    // at the piston (eqs 6–8), so the cylinder's length changes by exactly
    // −ΔF_p / k_oil (the paper's model), until the relief valve cracks and
    // lets oil out. The orifice model's column coordinate s moves as p_L
    // with both chambers liquid and twice as fast past cavitation, where
    // one chamber alone is compressed: the length changes by −A Δs / k_oil.
    let params = VehicleParams::default();
    let mut run = Run::new(params.clone(), &ScenarioSpec::obstacles()).unwrap();
    let h = &params.hydraulics;
    let (k_oil, area, relief) = (h.oil_stiffness(), h.piston_area, h.relief_pressure);
    let start = run.measure();
    let mut largest: f64 = 0.0;
    let mut checked = 0;
    'run: for step in 0..steps(10.0) {
        run.step_with(&mut Locked).unwrap();
        let m = run.measure();
        if m.sides
            .iter()
            .any(|s| s.load_pressure.abs() >= 0.99 * relief)
        {
            break 'run;
        }
        if step % steps(0.01) == 0 {
            for (s, s0) in m.sides.iter().zip(&start.sides) {
                let stroke = s.cylinder_length - s0.cylinder_length;
                let column = h.column(s.load_pressure) - h.column(s0.load_pressure);
                let spring = -area * column / k_oil;
                largest = largest.max(stroke.abs());
                assert!(
                    (stroke - spring).abs() <= 0.02 * largest + 1e-7,
                    "at {} s the cylinder moved {stroke} m, the oil spring gives {spring} m",
                    run.data().time()
                );
                checked += 1;
            }
        }
    }
    // The course loads it: the oil gives by millimetres before the relief.
    assert!(
        checked > 1000 && largest > 1e-3,
        "{checked} samples, largest stroke {largest} m"
    );
}

#[test]
fn link_follows_its_function() {
    let v = vehicle();
    let mut link = Link::new(&v).unwrap();
    let sens = Sensitivities::of(&v).unwrap();
    // The ratio holds L to first order: vehicle.md's dL/dθ, and a first
    // road arm whose wheel going down (φ1 > 0) stretches the envelope.
    assert!((sens.idler - (-0.365)).abs() < 0.005, "{}", sens.idler);
    assert!(sens.first_arm > 0.0, "∂L/∂φ1 = {}", sens.first_arm);
    assert!((link.ratio - (-sens.first_arm / sens.idler)).abs() < 1e-12);
    let mut run = Run::new(VehicleParams::default(), &ScenarioSpec::obstacles()).unwrap();
    let mut sq = 0.0;
    let mut n = 0.0;
    let mut phi_max: f64 = 0.0;
    for step in 0..steps(8.0) {
        run.step_with(&mut link).unwrap();
        if step > steps(2.0) && step % steps(0.01) == 0 {
            let c = run.context();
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
    // (and no other wheel has reached it), the envelope shrinks, the measured
    // upper-span tension falls, and the estimate, from wheel 1 alone, must
    // fall with it.
    let v = vehicle();
    let mut huh = HuhEstimated::new(&v).unwrap();
    let mut run = Run::new(VehicleParams::default(), &ScenarioSpec::obstacles()).unwrap();
    let mut samples = Vec::new();
    for step in 0..steps(8.0) {
        let _ = huh.valves(&run.context());
        run.step_with(&mut Locked).unwrap();
        if step % steps(0.01) == 0 {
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
    assert!(measured < -5e3, "measured tension change {measured} N");
    assert!(
        estimated < 0.3 * measured && estimated > 3.0 * measured,
        "estimated rise {estimated} N, measured {measured} N"
    );
}
