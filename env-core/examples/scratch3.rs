use env_core::vehicle::*;
use env_core::*;
use std::sync::Arc;
fn main() {
    let mut p = VehicleParams::default();
    p.track.bushing_damping = 0.0;
    p.track.bushing_torsion_damping = 0.0;
    p.suspension.torsion_damping = 0.0;
    p.suspension.shock_damping = 0.0;
    p.suspension.pivot_damping = 0.0;
    p.contact.wheel_damping_ratio = 0.0;
    p.contact.ground_damping_ratio = 0.0;
    p.contact.friction = 0.0;
    if std::env::var("RK4").is_ok() {
        p.integration.scheme = env_core::vehicle::params::Scheme::Rk4;
    }
    if let Ok(x) = std::env::var("H") {
        p.integration.step = x.parse().unwrap();
    }
    let h = p.integration.step;
    let v = Arc::new(Vehicle::new(p).unwrap());
    let road = Arc::new(road::flat(1000.0).unwrap());
    let y = design_state(&v, 0.0, 12.6e6).unwrap();
    let mut sim = Sim::new(v.clone(), road.clone(), y).unwrap();
    let inputs = Inputs::default();
    let mut c = Candidates::default();
    let n = (0.3 / h) as usize;
    for k in 0..=n {
        if k % (n / 15) == 0 {
            c.refresh(&v, sim.state(), &road);
            let e = v.energy(sim.state(), &road, &c);
            println!(
                "t={:.3} total {:.3} kin {:.1} grav {:.1} bush {:.1} susp {:.1} oil {:.1} cont {:.1}",
                sim.time(),
                e.total(),
                e.kinetic,
                e.gravity,
                e.bushings,
                e.suspension,
                e.oil,
                e.contacts
            );
        }
        sim.step(&inputs).unwrap();
    }
}
