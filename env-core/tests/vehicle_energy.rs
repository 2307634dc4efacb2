//! Energy conservation of the undamped vehicle: the force model must be the
//! gradient of its energy, and the integrators must keep it.

mod common;

use std::sync::Arc;

use env_core::VehicleParams;
use env_core::road::{self, Road};
use env_core::vehicle::drive_line::DriveLine;
use env_core::vehicle::layout::{HULL_PITCH, HULL_Z};
use env_core::vehicle::params::Scheme;
use env_core::vehicle::rubber::RunningGear;
use env_core::vehicle::{Data, SIDES, Vehicle};

/// The reference parameters with drive line `line`.
fn with_line(scheme: Scheme, step: f64, line: DriveLine) -> VehicleParams {
    let mut p = common::params(scheme, step);
    p.drive.line = line;
    p
}

/// The reference vehicle with every damper, friction and the drive off.
fn undamped(scheme: Scheme, step: f64, line: DriveLine) -> VehicleParams {
    let mut p = with_line(scheme, step, line);
    p.drive.final_drive.damping_ratio = 0.0;
    p.track.bushing_damping = 0.0;
    p.track.bushing_torsion_damping = 0.0;
    p.suspension.torsion_damping = 0.0;
    p.suspension.shock_damping = 0.0;
    p.suspension.pivot_damping = 0.0;
    p.contact.wheel_damping_ratio = 0.0;
    p.contact.ground_damping_ratio = 0.0;
    p.contact.friction = 0.0;
    p.contact.rubber.loss_factor = 0.0;
    p
}

/// Energy above the settled state's, sampled every 1 ms over 1 s after the
/// hull is set moving (0.3 m/s of heave, 0.1 rad/s of pitch) and, with the
/// compliant line, the final drives twisted (±0.02 rad, left and right).
fn perturbation_energy(scheme: Scheme, step: f64, line: DriveLine) -> Vec<f64> {
    // The settled state does not depend on damping: settle once with the
    // reference damping, then run it undamped.
    let settled = Vehicle::new(with_line(scheme, step, line))
        .unwrap()
        .rest_state()
        .unwrap()
        .to_vec();
    let vehicle = Arc::new(Vehicle::new(undamped(scheme, step, line)).unwrap());
    let road: Arc<Road> = Arc::new(road::flat(100.0).unwrap());
    let mut y = settled.to_vec();
    let rest = vehicle
        .energy(&mut Data::new(&vehicle, road.clone(), y.clone()).unwrap())
        .total();
    let layout = vehicle.layout();
    let nq = layout.nq();
    y[nq + HULL_Z] = 0.3;
    y[nq + HULL_PITCH] = 0.1;
    if line == DriveLine::Compliant {
        for side in SIDES {
            y[layout.engine(side)] += 0.02 * env_core::vehicle::side_sign(side);
        }
    }
    let mut data = Data::new(&vehicle, road.clone(), y).unwrap();
    let per_sample = (1e-3 / step).round() as usize;
    let mut out = Vec::new();
    for k in 0..=(1.0 / step).round() as usize {
        if k % per_sample == 0 {
            // The energy probes the data, which never changes its stepping.
            out.push(vehicle.energy(&mut data).total() - rest);
        }
        vehicle.step(&mut data).unwrap();
    }
    out
}

#[test]
fn symplectic_euler_keeps_the_energy_without_drift() {
    symplectic_keeps(DriveLine::Rigid);
}

#[test]
fn symplectic_euler_keeps_the_energy_with_the_compliant_drive_line() {
    symplectic_keeps(DriveLine::Compliant);
}

fn symplectic_keeps(line: DriveLine) {
    let e = perturbation_energy(Scheme::Symplectic, 1e-4, line);
    let e0 = e[0];
    // ½ M v² + ½ I ω² of the kick, about 1.7 kJ, and with the compliant
    // line ½ k δ² = 294 J in each final drive.
    assert!(e0 > 1000.0 && e0 < 3000.0, "kick energy {e0} J");
    let worst = e.iter().map(|x| (x / e0 - 1.0).abs()).fold(0.0, f64::max);
    assert!(worst < 0.02, "energy strays by {:.3} %", 100.0 * worst);
    let quarter = e.len() / 4;
    let (first, last) = (
        common::mean(&e[..quarter]),
        common::mean(&e[e.len() - quarter..]),
    );
    assert!(
        (last / first - 1.0).abs() < 0.002,
        "drift: first-quarter mean {first} J, last {last} J"
    );
}

#[test]
fn rk4_loses_little_energy_and_less_with_a_finer_step() {
    rk4_converges(DriveLine::Rigid);
}

#[test]
fn rk4_loses_little_energy_with_the_compliant_drive_line() {
    rk4_converges(DriveLine::Compliant);
}

fn rk4_converges(line: DriveLine) {
    let loss = |step: f64| {
        let e = perturbation_energy(Scheme::Rk4, step, line);
        (e[0] - e[e.len() - 1]) / e[0]
    };
    let (coarse, fine) = (loss(1e-4), loss(5e-5));
    assert!(
        coarse.abs() < 0.01,
        "RK4 loses {:.3} % at 1e-4 s",
        100.0 * coarse
    );
    assert!(
        fine.abs() * 4.0 < coarse.abs(),
        "loss {coarse} at 1e-4 s, {fine} at 5e-5 s"
    );
}

#[test]
fn forces_are_the_gradient_of_the_energy() {
    let line = DriveLine::Rigid;
    forces_are_the_gradient(undamped(Scheme::Symplectic, 1e-4, line), rest(line));
}

#[test]
fn forces_are_the_gradient_of_the_energy_with_the_compliant_drive_line() {
    // The final drive's twist depends on the engine side, the sprocket and
    // the hull's pitch: this checks its reaction on all three.
    let line = DriveLine::Compliant;
    forces_are_the_gradient(undamped(Scheme::Symplectic, 1e-4, line), rest(line));
}

/// The same with the steel running gear of model version 2 (the default's
/// rubber tyres and pads, tyre patches cut by shoe ends included, are
/// checked above with their hysteresis off).
#[test]
fn steel_forces_are_the_gradient_of_the_energy() {
    let mut p = undamped(Scheme::Symplectic, 1e-4, DriveLine::Rigid);
    p.contact.running_gear = RunningGear::Steel;
    let mut rest = p.clone();
    rest.contact = VehicleParams::default().contact;
    rest.contact.running_gear = RunningGear::Steel;
    let settled = Vehicle::new(rest).unwrap().rest_state().unwrap().to_vec();
    forces_are_the_gradient(p, settled);
}

/// The rest state of the reference vehicle with drive line `line`.
fn rest(line: DriveLine) -> Vec<f64> {
    Vehicle::new(with_line(Scheme::Symplectic, 1e-4, line))
        .unwrap()
        .rest_state()
        .unwrap()
        .to_vec()
}

fn forces_are_the_gradient(params: VehicleParams, settled: Vec<f64>) {
    // Away from rest (hull lifted, pitched and rolled), every generalised
    // force of the undamped model equals −∂E/∂q by central differences. The
    // cylinder torque is the exception by design: its energy is the oil's,
    // a function of p_L, which the positions do not change; so the check
    // runs with p_L = 0.
    let vehicle = Arc::new(Vehicle::new(params).unwrap());
    let road: Arc<Road> = Arc::new(road::flat(100.0).unwrap());
    let layout = vehicle.layout();
    let mut y = settled.to_vec();
    y[HULL_Z] += 0.02;
    y[HULL_PITCH] += 0.01;
    y[env_core::vehicle::layout::HULL_ROLL] += 0.01;
    for side in SIDES {
        y[layout.oil_column(side)] = 0.0;
        if layout.compliant_drive {
            // Twist the final drives by 2 mrad either way.
            y[layout.engine(side)] += 2e-3 * env_core::vehicle::side_sign(side);
        }
    }
    let mut data = Data::new(&vehicle, road.clone(), y.clone()).unwrap();
    vehicle.probe(&mut data);
    let dy = data.rates().to_vec();
    let nq = layout.nq();
    let energy = |y: &[f64]| {
        let mut data = Data::new(&vehicle, road.clone(), y.to_vec()).unwrap();
        vehicle.energy(&mut data).total()
    };
    let step = 1e-7;
    let mut checked = 0;
    for i in 0..nq {
        let (mut up, mut down) = (y.clone(), y.clone());
        up[i] += step;
        down[i] -= step;
        let gradient_force = -(energy(&up) - energy(&down)) / (2.0 * step);
        let force = dy[nq + i] * vehicle.mass[i];
        // Differences of a 5e5 J total at 1e-7: about 1 N of rounding.
        let tolerance = 2.0 + 1e-4 * force.abs();
        assert!(
            (force - gradient_force).abs() < tolerance,
            "{}: force {force}, −∂E/∂q {gradient_force}",
            layout.name(i)
        );
        checked += 1;
    }
    assert_eq!(checked, nq);
}
