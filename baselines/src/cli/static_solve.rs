//! `tensiongym-sim static`: the static solve of vehicle.md, which fixes the
//! *tune* values (torsion-bar preloads, running offset e).

use std::path::PathBuf;

use anyhow::{Context, bail};
use env_core::vehicle::settle;

use super::bad;

/// A solve that ends further than this from the target tension (relative)
/// did not reach it: the solve itself aims for 1 %.
const TENSION_MISS: f64 = 0.05;

#[derive(clap::Args)]
pub struct Args {
    /// Vehicle parameters (TOML); the reference vehicle if omitted.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Target upper-span tension (N), above 0; the reference vehicle
    /// reaches about 25 … 65 kN.
    #[arg(long, default_value_t = 30e3)]
    pretension: f64,
    /// Write the tuned parameters here (TOML).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.pretension.is_finite() && args.pretension > 0.0) {
        return Err(bad(format!(
            "--pretension = {}: must be a positive force in newtons",
            args.pretension
        )));
    }
    let params = super::load_params(args.params.as_deref(), None)?;
    if let Some(out) = &args.out {
        super::check_writable("--out", out)?;
    }
    let (tuned, report) = settle::tune(params, args.pretension)
        .with_context(|| format!("static solve for --pretension {} N", args.pretension))?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    if (report.upper_tension - args.pretension).abs() > TENSION_MISS * args.pretension {
        bail!(
            "static solve for --pretension {} N: it ended at {:.0} N after {} iterations; \
             the target is out of this vehicle's reach",
            args.pretension,
            report.upper_tension,
            report.iterations
        );
    }
    if let Some(out) = args.out {
        let text = toml::to_string(&tuned)?;
        std::fs::write(&out, text).with_context(|| format!("cannot write {}", out.display()))?;
    }
    Ok(())
}
