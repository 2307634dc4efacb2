//! The `tensiongym-sim` subcommands.

use clap::{Parser, Subcommand};

mod bench;
mod envelope;
mod render;
mod road;
mod rollout;
mod run;
mod scenario_args;
mod static_solve;
mod tune;

/// Command-line tools over the tensiongym model (SI units throughout).
#[derive(Parser)]
#[command(name = "tensiongym-sim", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The reference vehicle's wheel envelope perimeter L(θ) around θ0.
    #[command(allow_negative_numbers = true)]
    Envelope(envelope::Args),
    /// Write a road profile as CSV: x,h_left,h_right in metres.
    #[command(allow_negative_numbers = true)]
    Road(road::Args),
    /// Drive a scenario with the multibody vehicle and log it (CSV, one row per 0.01 s).
    #[command(allow_negative_numbers = true)]
    Run(run::Args),
    /// Drive a scenario to a time and draw both track systems (PNG).
    #[command(allow_negative_numbers = true)]
    Render(render::Args),
    /// Run controllers × scenarios × seeds; write metrics (JSON, CSV) and figures.
    #[command(allow_negative_numbers = true)]
    Bench(bench::Args),
    /// Search the envelope PID's gains with a genetic algorithm (the paper's method).
    Tune(tune::Args),
    /// Step an in-process batch with given actions; write its results as raw bytes.
    Rollout(rollout::Args),
    /// The static solve: tune preloads and e so the vehicle rests at its design targets.
    #[command(name = "static", allow_negative_numbers = true)]
    Static(static_solve::Args),
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Envelope(args) => envelope::run(args),
        Command::Road(args) => road::run(args),
        Command::Static(args) => static_solve::run(args),
        Command::Run(args) => run::run(args),
        Command::Render(args) => render::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Rollout(args) => rollout::run(args),
    }
}

/// Loads vehicle parameters from a TOML file, or the reference vehicle.
fn load_params(path: Option<&std::path::Path>) -> anyhow::Result<env_core::VehicleParams> {
    use anyhow::Context;
    match path {
        None => Ok(env_core::VehicleParams::default()),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            env_core::VehicleParams::from_toml(&text)
                .with_context(|| format!("in {}", path.display()))
        }
    }
}
