use env_core::vehicle::settle;
use env_core::*;
fn main() {
    let t0 = std::time::Instant::now();
    let mut p = VehicleParams::default();
    if let Ok(v) = std::env::var("VREG") { p.contact.friction_regularisation = v.parse().unwrap(); }
    if let Ok(v) = std::env::var("MU") { p.contact.friction = v.parse().unwrap(); }
    if std::env::var("RK4").is_ok() { p.integration.scheme = env_core::vehicle::params::Scheme::Rk4; }
    if let Ok(v) = std::env::var("H") { p.integration.step = v.parse().unwrap(); }
    let (p, r) = settle::tune(p, 30e3).unwrap();
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
    println!("preload {:?} e {}", p.suspension.torsion_preload, p.track.running_offset);
    println!("wall {:?}", t0.elapsed());
}
