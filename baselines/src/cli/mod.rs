//! The `tensiongym-sim` subcommands.

use clap::{Parser, Subcommand};

mod envelope;
mod road;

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
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Envelope(args) => envelope::run(args),
        Command::Road(args) => road::run(args),
    }
}
