//! `tensiongym-sim`: command-line tools over the tensiongym model.

use std::process::ExitCode;

use clap::Parser;

mod cli;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tensiongym-sim: error: {}", cli::message(&e));
            ExitCode::from(cli::exit_code(&e))
        }
    }
}
