//! `tensiongym-sim render`: drive a scenario to a time and draw the side view.

use std::path::PathBuf;

use anyhow::{Context, bail};
use env_core::vehicle::run::Run;

use super::scenario_args::ScenarioArgs;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Simulated time to draw (s).
    #[arg(long)]
    time: f64,
    /// Image width (px).
    #[arg(long, default_value_t = 1400)]
    width: u32,
    /// Image height (px).
    #[arg(long, default_value_t = 900)]
    height: u32,
    /// Output file.
    #[arg(long)]
    png: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.time.is_finite() && args.time >= 0.0) {
        bail!(
            "--time = {}: must be a non-negative number of seconds",
            args.time
        );
    }
    let spec = args.scenario.spec();
    let mut run = Run::new(args.scenario.params()?, &spec).context("cannot start the run")?;
    if args.time > run.scenario().duration {
        bail!(
            "--time = {} s is past the scenario's end at {} s",
            args.time,
            run.scenario().duration
        );
    }
    while run.sim().time() < args.time - 1e-9 {
        run.step().context("the simulation failed")?;
    }
    let image = run.render(args.width, args.height)?;
    let png = image.to_png()?;
    std::fs::write(&args.png, png)
        .with_context(|| format!("cannot write {}", args.png.display()))?;
    Ok(())
}
