use env_core::vehicle::*;
use env_core::*;
use std::sync::Arc;
fn main() {
    let params = VehicleParams::default();
    let v = Arc::new(Vehicle::new(params).unwrap());
    let road = Arc::new(road::flat(1000.0).unwrap());
    let y = design_state(&v, 0.0, 12.6e6).unwrap();
    let l = v.layout();
    let mut sim = Sim::new(v.clone(), road, y).unwrap();
    let inputs = Inputs::default();
    let (_, pr) = sim.probe(&inputs);
    let t: Vec<f64> = pr.bushing_force[0].iter().map(|f| f.norm()).collect();
    println!(
        "initial tension min {:.0} max {:.0}",
        t.iter().cloned().fold(f64::INFINITY, f64::min),
        t.iter().cloned().fold(0.0, f64::max)
    );
    sim.set_relax(20.0);
    let t0 = std::time::Instant::now();
    for k in 0..30000 {
        if let Err(e) = sim.step(&inputs) {
            println!("{e}");
            break;
        }
        if k % 2000 == 0 {
            let y = sim.state().to_vec();
            let (_, pr) = sim.probe(&inputs);
            let gz: f64 = pr.ground_force.iter().map(|f| f.y).sum();
            let arms: Vec<String> = (0..6)
                .map(|k| {
                    format!(
                        "{:.2}",
                        (y[l.arms(Side::Left)[2] + k] - y[2] - v.arm_design_angle).to_degrees()
                    )
                })
                .collect();
            let th = (y[l.idler(Side::Left)[2]] - y[2]).to_degrees();
            let t: Vec<f64> = pr.bushing_force[0].iter().map(|f| f.norm()).collect();
            println!(
                "t={:.2} z={:.4} pitch={:.3}° ground={:.0} N (W={:.0}) arms {:?} idler {:.2}° pL {:.2} MPa T[min {:.0} max {:.0}] eng {}",
                sim.time(),
                y[1],
                y[2].to_degrees(),
                gz,
                v.total_mass() * 9.81,
                arms,
                th,
                y[l.load_pressure(Side::Left)] / 1e6,
                t.iter().cloned().fold(f64::INFINITY, f64::min),
                t.iter().cloned().fold(0.0, f64::max),
                pr.engaged_pins[0]
            );
        }
    }
    println!("wall {:?}", t0.elapsed());
}
