//! `tensiongym-sim envelope`: L(θ) of the reference vehicle in its design
//! position.

use anyhow::Context;
use env_core::envelope::Contact;
use env_core::running_gear::{RunningGearParams, loop_index};
use env_core::tensioner::TensionerParams;
use serde_json::json;

#[derive(clap::Args)]
pub struct Args {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Step of the central difference for dL/dθ (rad); L is smooth in θ there,
/// and 1e-5 rad keeps both truncation and rounding below 1e-9 m/rad.
const DTHETA: f64 = 1e-5;

pub fn run(args: Args) -> anyhow::Result<()> {
    let gear = RunningGearParams::default();
    let tensioner = TensionerParams::default();
    gear.validate()?;
    tensioner.validate()?;
    let wheels = gear.design_road_wheels();
    let length_at = |theta: f64| -> anyhow::Result<f64> {
        Ok(gear
            .envelope(&tensioner, &wheels, theta)
            .context("envelope of the reference vehicle")?
            .length)
    };
    let theta0 = tensioner.theta0;
    let (theta_min, theta_max) = tensioner.theta_range();
    let envelope = gear.envelope(&tensioner, &wheels, theta0)?;
    let dl_dtheta = (length_at(theta0 + DTHETA)? - length_at(theta0 - DTHETA)?) / (2.0 * DTHETA);
    let (l_min, l_max) = (length_at(theta_min)?, length_at(theta_max)?);

    let names = circle_names();
    let arcs: Vec<_> = envelope
        .contacts
        .iter()
        .enumerate()
        .map(|(i, c)| match c {
            Contact::Wrapped { length, .. } => {
                json!({"circle": names[i], "contact": "wrapped", "arc_m": length})
            }
            Contact::Point { .. } => json!({"circle": names[i], "contact": "point", "arc_m": 0.0}),
            Contact::Clear => json!({"circle": names[i], "contact": "clear", "arc_m": 0.0}),
        })
        .collect();
    let spans: Vec<_> = envelope
        .spans
        .iter()
        .map(|s| json!({"from": names[s.from], "to": names[s.to], "length_m": s.length}))
        .collect();

    if args.json {
        let out = json!({
            "theta0": theta0,
            "L_theta0": envelope.length,
            "dL_dtheta": dl_dtheta,
            "theta_min": theta_min,
            "theta_max": theta_max,
            "L_theta_min": l_min,
            "L_theta_max": l_max,
            "straight_m": envelope.straight_length(),
            "wrapped_m": envelope.wrapped_length(),
            "spans": spans,
            "contacts": arcs,
            "units": {"theta": "rad", "L": "m", "dL_dtheta": "m/rad"},
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!("reference vehicle, design position");
        println!(
            "  theta0          {theta0:.6} rad ({:.2}°)",
            theta0.to_degrees()
        );
        println!("  L(theta0)       {:.6} m", envelope.length);
        println!("  dL/dtheta       {dl_dtheta:.6} m/rad");
        println!(
            "  travel          [{theta_min:.4}, {theta_max:.4}] rad, L from {l_min:.4} to {l_max:.4} m"
        );
        println!("  straight spans  {:.6} m", envelope.straight_length());
        println!("  wrapped arcs    {:.6} m", envelope.wrapped_length());
        for s in &envelope.spans {
            println!(
                "    {:>10} -> {:<10} {:.6} m",
                names[s.from], names[s.to], s.length
            );
        }
    }
    Ok(())
}

/// Display names of the loop's circles, by loop index.
fn circle_names() -> Vec<String> {
    let mut names = vec![String::new(); loop_index::LEN];
    names[loop_index::SPROCKET] = "sprocket".into();
    names[loop_index::IDLER] = "idler".into();
    for k in 1..=6 {
        names[loop_index::road_wheel(k)] = format!("wheel{k}");
    }
    for k in 1..=4 {
        names[loop_index::roller(k)] = format!("roller{k}");
    }
    names
}
