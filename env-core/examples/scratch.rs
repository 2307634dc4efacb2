use env_core::scenario::ScenarioSpec;
use env_core::vehicle::run::Run;
use env_core::*;
fn main() {
    let mut p = VehicleParams::default();
    if let Ok(x) = std::env::var("FLANK") {
        p.contact.flank_angle = x.parse::<f64>().unwrap().to_radians();
    }
    if let Ok(x) = std::env::var("TH") {
        p.contact.tooth_height = x.parse().unwrap();
    }
    if let Ok(x) = std::env::var("SPI") {
        p.drive.sprocket_inertia = x.parse().unwrap();
    }
    let spec = ScenarioSpec::Flat {
        speed_kmh: 30.0,
        duration: 3.0,
    };
    let mut run = Run::new(p, &spec).unwrap();
    let l = run.sim().vehicle().layout();
    let nq = l.nq();
    let mut k = 0;
    while !run.finished() {
        run.step().unwrap();
        k += 1;
        if k % 500 == 0 {
            let tq = run.inputs().drive_torque[0];
            let y = run.sim().state().to_vec();
            let m = run.measure();
            let s = &m.sides[0];
            println!(
                "t={:.2} v={:.2} drive={:.0} spr_rate={:.2} track_torque={:.0} pL={:.1} th={:.4} T={:?} low={:.0} pins={} L-L0={:.4} pitch={:.4}",
                run.sim().time(),
                m.speed,
                tq,
                y[nq + l.sprocket(Side::Left)],
                s.sprocket_torque,
                s.load_pressure / 1e6,
                s.idler_angle,
                s.span_tensions.map(|t| (t / 1e3).round()),
                s.lower_tension / 1e3,
                s.engaged_pins,
                s.envelope_error,
                m.pitch
            );
        }
    }
}
