use env_core::vehicle::*;
use env_core::*;
use std::sync::Arc;
fn main() {
    let mut p = VehicleParams::default();
    let settled = settle::settled(&Arc::new(Vehicle::new(p.clone()).unwrap())).unwrap();
    p.track.bushing_damping = 0.0;
    p.track.bushing_torsion_damping = 0.0;
    p.suspension.torsion_damping = 0.0;
    p.suspension.shock_damping = 0.0;
    p.suspension.pivot_damping = 0.0;
    p.contact.wheel_damping_ratio = 0.0;
    p.contact.ground_damping_ratio = 0.0;
    p.contact.friction = 0.0;
    let v = Arc::new(Vehicle::new(p).unwrap());
    let road = Arc::new(road::flat(100.0).unwrap());
    let mut y = settled.to_vec();
    y[1] += 0.02;
    y[2] += 0.01;
    y[3] += 0.01; // perturb hull
    let l = v.layout();
    let mut c = Candidates::default();
    c.refresh(&v, &y, &road);
    let mut dy = vec![0.0; y.len()];
    v.derivative(
        &y,
        &Inputs::default(),
        &road,
        &c,
        &mut Scratch::default(),
        &mut dy,
        0.0,
        None,
    );
    let nq = l.nq();
    let mut worst = (0.0, 0usize);
    for i in 0..nq {
        let hstep = 1e-7;
        let mut yp = y.clone();
        yp[i] += hstep;
        let mut ym = y.clone();
        ym[i] -= hstep;
        let ep = v.energy(&yp, &road, &c).total();
        let em = v.energy(&ym, &road, &c).total();
        let grad = -(ep - em) / (2.0 * hstep);
        let force = dy[nq + i] * v.mass[i];
        let err = (grad - force).abs();
        if err > 1.0 {
            println!("{} force {:.3} -dE/dq {:.3}", l.name(i), force, grad);
        }
        if err > worst.0 {
            worst = (err, i);
        }
    }
    println!("worst {} {}", worst.0, l.name(worst.1));
    // hydraulic: check oil
}
