use env_core::vehicle::*;
use env_core::*;
use std::sync::Arc;
fn run(h: f64, scheme: params::Scheme) -> Vec<f64> {
    let mut p = VehicleParams::default();
    p.integration.scheme = scheme;
    p.integration.step = h;
    p.integration.candidate_refresh = ((20.0 * 1e-4 / h).round() as usize).max(1);
    let road = Arc::new(road::flat(100.0).unwrap());
    let reference = Arc::new(Vehicle::new(VehicleParams::default()).unwrap());
    let y = settle::place(&reference, &road, 10.0).unwrap();
    let vehicle = Arc::new(Vehicle::new(p).unwrap());
    let mut sim = Sim::new(vehicle.clone(), road.clone(), y).unwrap();
    let inputs = Inputs {
        drive_torque: [8e3; 2],
        ..Inputs::default()
    };
    let per = (0.01 / h).round() as usize;
    let mut out = vec![];
    for k in 0..=(2.0 / h).round() as usize {
        if k % per == 0 {
            let (dy, probe) = sim.probe(&inputs);
            let m = vehicle.measure(sim.state(), &dy, &probe);
            out.push(m.sides[0].span_tensions.iter().sum::<f64>() / 5.0);
        }
        sim.step(&inputs).unwrap();
    }
    out
}
fn main() {
    let s = params::Scheme::Symplectic;
    let a = run(1e-4, s);
    let b = run(5e-5, s);
    let c = run(2.5e-5, s);
    for i in (0..a.len()).step_by(20) {
        println!(
            "{:.2} {:.2} {:.2} {:.1}",
            i as f64 * 0.01,
            a[i] - b[i],
            b[i] - c[i],
            a[i]
        );
    }
}
