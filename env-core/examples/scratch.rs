use env_core::scenario::ScenarioSpec;
use env_core::vehicle::run::Run;
use env_core::*;
fn main() {
    let mut p = VehicleParams::default();
    if let Ok(v) = std::env::var("CD") {
        p.hydraulics.relief_coeff = p.hydraulics.relief_coeff;
        let _ = v;
    }
    let spec = ScenarioSpec::Flat {
        speed_kmh: std::env::var("KMH")
            .map(|v| v.parse().unwrap())
            .unwrap_or(20.0),
        duration: 6.0,
    };
    let mut run = Run::new(p, &spec).unwrap();
    let l = run.sim().vehicle().layout();
    let mut out = String::new();
    while !run.finished() {
        run.step().unwrap();
        let y = run.sim().state();
        if run.sim().time() > 4.0 {
            out += &format!("{}\n", y[l.load_pressure(Side::Left)]);
        }
    }
    std::fs::write("/tmp/pl.txt", out).unwrap();
}
