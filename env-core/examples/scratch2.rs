use env_core::vehicle::*;
use env_core::*;
use std::sync::Arc;
fn main() {
    let mut p = VehicleParams::default();
    if std::env::var("RK4").is_ok() {
        p.integration.scheme = env_core::vehicle::params::Scheme::Rk4;
    }
    if let Ok(x) = std::env::var("VREG") {
        p.contact.friction_regularisation = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("TOOTH") {
        p.contact.tooth_stiffness = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("TORS") {
        p.track.bushing_torsion_stiffness = x.parse().unwrap();
    }
    let v = Arc::new(Vehicle::new(p).unwrap());
    let road = Arc::new(road::flat(1000.0).unwrap());
    let y = design_state(&v, 0.0, 12.6e6).unwrap();
    let l = v.layout();
    let mut sim = Sim::new(v.clone(), road, y).unwrap();
    sim.set_relax(20.0);
    let inputs = Inputs::default();
    let [sx, sz, sa] = l.shoes(Side::Left);
    let nq = l.nq();
    for k in 0..20000 {
        sim.step(&inputs).unwrap();
        if k % 4000 == 0 || (k > 30000 && k % 7 == 0 && k < 30100) {
            let y = sim.state();
            let i = 30;
            println!("hull vx {:.3e} ", y[nq]);
            println!(
                "t={:.4} shoe30 x {:.4} z {:.5} a {:.5} (29: {:.5}, 31: {:.5}) w {:.3e}",
                sim.time(),
                y[sx + i],
                y[sz + i],
                y[sa + i],
                y[sa + i - 1],
                y[sa + i + 1],
                y[nq + sa + i]
            );
        }
    }
    let (_, pr) = sim.probe(&inputs);
    println!("gaps {:?}", pr.wheel_gap[0]);
}
