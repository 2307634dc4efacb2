//! `tensiongym-sim static`: the static solve of vehicle.md, which fixes the
//! *tune* values (torsion-bar preloads, running offset e).

use std::path::PathBuf;

use anyhow::Context;
use env_core::vehicle::settle;

#[derive(clap::Args)]
pub struct Args {
    /// Vehicle parameters (TOML); the reference vehicle if omitted.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Target upper-span tension (N).
    #[arg(long, default_value_t = 30e3)]
    pretension: f64,
    /// Write the tuned parameters here (TOML).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let params = super::load_params(args.params.as_deref())?;
    if !(args.pretension.is_finite() && args.pretension > 0.0) {
        anyhow::bail!(
            "--pretension = {}: must be a positive force in newtons",
            args.pretension
        );
    }
    let (tuned, report) = settle::tune(params, args.pretension).context("static solve")?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    if let Some(out) = args.out {
        let text = toml::to_string(&tuned)?;
        std::fs::write(&out, text).with_context(|| format!("cannot write {}", out.display()))?;
    }
    Ok(())
}
