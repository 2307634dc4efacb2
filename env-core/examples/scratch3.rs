use env_core::vehicle::layout::*;
use env_core::vehicle::*;
use env_core::*;
use std::sync::Arc;
fn main() {
    let mut p = VehicleParams::default();
    p.integration.scheme = env_core::vehicle::params::Scheme::Rk4;
    let settled = settle::settled(&Arc::new(Vehicle::new(p.clone()).unwrap())).unwrap();
    p.track.bushing_damping = 0.0;
    p.track.bushing_torsion_damping = 0.0;
    p.suspension.torsion_damping = 0.0;
    p.suspension.shock_damping = 0.0;
    p.suspension.pivot_damping = 0.0;
    p.contact.wheel_damping_ratio = 0.0;
    p.contact.ground_damping_ratio = 0.0;
    p.contact.friction = 0.0;
    if let Ok(x) = std::env::var("H") {
        p.integration.step = x.parse().unwrap();
        p.integration.candidate_refresh = (20.0 * 1e-4 / p.integration.step) as usize;
    }
    if std::env::var("NOTORS").is_ok() {
        p.track.bushing_torsion_stiffness = 1e-9;
    }
    let h = p.integration.step;
    let v = Arc::new(Vehicle::new(p).unwrap());
    let road = Arc::new(road::flat(100.0).unwrap());
    let mut y = settled.to_vec();
    let mut c = Candidates::default();
    c.refresh(&v, &y, &road);
    let rest = v.energy(&y, &road, &c);
    let nq = v.layout().nq();
    y[nq + HULL_Z] = 0.3;
    y[nq + HULL_PITCH] = 0.1;
    let mut sim = Sim::new(v.clone(), road.clone(), y).unwrap();
    let n = (1.0 / h) as usize;
    for k in 0..=n {
        if k % (n / 10) == 0 {
            c.refresh(&v, sim.state(), &road);
            let e = v.energy(sim.state(), &road, &c);
            println!(
                "t={:.2} total {:.2} kin {:.1} grav {:.1} bush {:.1} susp {:.1} oil {:.1} cont {:.1}",
                sim.time(),
                e.total() - rest.total(),
                e.kinetic,
                e.gravity - rest.gravity,
                e.bushings - rest.bushings,
                e.suspension - rest.suspension,
                e.oil - rest.oil,
                e.contacts - rest.contacts
            );
        }
        sim.step(&Inputs::default()).unwrap();
    }
}
