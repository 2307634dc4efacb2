//! The `tensiongym-sim` subcommands.

use std::fmt;
use std::path::Path;

use clap::{Parser, Subcommand};
use env_core::VehicleParams;
use env_core::vehicle::Vehicle;

mod bench;
mod envelope;
mod params;
mod render;
mod ripple;
mod road;
mod rollout;
mod run;
mod scenario_args;
mod scenarios;
mod static_solve;
mod tune;

use scenario_args::Integrator;

/// Command-line tools over the tensiongym model (SI units throughout).
#[derive(Parser)]
#[command(
    name = "tensiongym-sim",
    version,
    about,
    after_help = "Exit codes: 0 done, 1 the work failed, 2 a bad argument or input file."
)]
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
    /// Run controllers × scenarios × seeds; write the rows (CSV, JSON) and series for `tensiongym report`.
    #[command(allow_negative_numbers = true)]
    Bench(bench::Args),
    /// Print the bench's scenario presets as the env's scenario specs (JSON).
    #[command(allow_negative_numbers = true)]
    Scenarios(scenarios::Args),
    /// Search the envelope PID's gains with a genetic algorithm (the paper's method).
    #[command(allow_negative_numbers = true)]
    Tune(tune::Args),
    /// Measure the fast tension dynamics on flat ground at the physics rate: sprocket torque and speed, span tensions, their statistics and spectra (JSON).
    #[command(allow_negative_numbers = true)]
    Ripple(ripple::Args),
    /// Step an in-process batch with given actions; write its results as raw bytes.
    #[command(allow_negative_numbers = true)]
    Rollout(rollout::Args),
    /// Print the vehicle parameters, resolved against the reference vehicle (JSON, SI units).
    Params(params::Args),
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
        Command::Scenarios(args) => scenarios::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Rollout(args) => rollout::run(args),
        Command::Ripple(args) => ripple::run(args),
        Command::Params(args) => params::run(args),
    }
}

/// A bad argument value or input file: the user's to fix, unlike a failure
/// of the work itself. It exits with code 2, as clap's own parse errors do.
#[derive(Debug)]
struct BadInput(String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// The process exit code for an error of [`run`]: 2 for bad input, else 1.
pub fn exit_code(error: &anyhow::Error) -> u8 {
    if error.downcast_ref::<BadInput>().is_some() {
        2
    } else {
        1
    }
}

/// The one-line message of an error: its causes joined by ": ", each
/// once (errors that print their source are followed by it in the chain),
/// without the source snippets a TOML error draws under its position.
pub fn message(error: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        let is_snippet = |line: &str| {
            let rest = line
                .trim_start()
                .trim_start_matches(|c: char| c.is_ascii_digit());
            rest.trim_start().starts_with('|')
        };
        let line = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !is_snippet(l))
            .collect::<Vec<_>>()
            .join(": ");
        if !out.ends_with(&line) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&line);
        }
    }
    out
}

/// A bad-input error with this message, which names the flag and its value.
fn bad(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(message.into()))
}

/// Marks an error as bad input, under a context naming the flag and value.
trait InputContext<T> {
    fn input_context(self, context: impl FnOnce() -> String) -> anyhow::Result<T>;
}

impl<T, E: Into<anyhow::Error>> InputContext<T> for Result<T, E> {
    fn input_context(self, context: impl FnOnce() -> String) -> anyhow::Result<T> {
        self.map_err(|e| e.into().context(BadInput(context())))
    }
}

/// Most physics steps one run may take: 3600 s at a 1e-4 s step,
/// about 6 min at the model's ~10× real time, so that a typo (a finer
/// step, a longer run, a slower speed) cannot ask for hours.
const MAX_STEPS: f64 = 3.6e7;

/// Checks a run of `seconds` simulated at `step` fits [`MAX_STEPS`];
/// `what` names the flags that set it.
fn check_steps(what: &str, seconds: f64, step: f64) -> anyhow::Result<()> {
    let steps = seconds / step;
    if steps > MAX_STEPS {
        let seconds = if seconds < 1e9 {
            format!("{seconds:.1}")
        } else {
            format!("{seconds:.3e}")
        };
        return Err(bad(format!(
            "{what}: {seconds} s of simulated time at integration.step = {step:e} s is {steps:.2e} \
             physics steps; at most {MAX_STEPS:.1e} (3600 s at a 1e-4 s step)"
        )));
    }
    Ok(())
}

/// Longest run a `--duration` may ask for (s).
const MAX_DURATION: f64 = 3600.0;
/// Longest rough section a `--length` may ask for (m).
const MAX_LENGTH: f64 = 10_000.0;

/// Checks `--length` (m) and `--duration` (s) of the scenario options.
fn check_run_lengths(length: f64, duration: f64) -> anyhow::Result<()> {
    if !(length > 0.0 && length <= MAX_LENGTH) {
        return Err(bad(format!(
            "--length {length}: must be above 0 and at most {MAX_LENGTH} m"
        )));
    }
    if !(duration > 0.0 && duration <= MAX_DURATION) {
        return Err(bad(format!(
            "--duration {duration}: must be above 0 and at most {MAX_DURATION} s"
        )));
    }
    Ok(())
}

/// Checks `--threads` (0: one per core): more threads than cores only
/// slow the runs down.
fn check_threads(threads: usize) -> anyhow::Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if threads > cores {
        return Err(bad(format!(
            "--threads {threads}: must be 0 (one per core) … {cores}, the number of cores"
        )));
    }
    Ok(())
}

/// Checks the output file `path` of `flag` can be written, before the work,
/// without truncating what is there (the work may still fail).
fn check_writable(flag: &str, path: &Path) -> anyhow::Result<()> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map(drop)
        .input_context(|| format!("{flag} {}: cannot write", path.display()))
}

/// Loads vehicle parameters from the `--params` TOML file, or the reference
/// vehicle, with the `--integrator` override, and checks them whole: the
/// vehicle's geometry, and the step's limit for the chosen scheme.
fn load_params(
    path: Option<&Path>,
    integrator: Option<Integrator>,
) -> anyhow::Result<VehicleParams> {
    let what = || match path {
        Some(path) => format!("--params {}", path.display()),
        None => "the reference vehicle".into(),
    };
    let mut params = match path {
        None => VehicleParams::default(),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .input_context(|| format!("{}: cannot read", what()))?;
            VehicleParams::from_toml(&text).input_context(what)?
        }
    };
    if let Some(i) = integrator {
        params.integration.scheme = i.scheme();
    }
    Vehicle::new(params.clone()).input_context(what)?;
    Ok(params)
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn bad_input_exits_2_under_any_context_and_other_errors_1() {
        let e: anyhow::Result<()> = Err(bad("--dx = 0: must be positive"));
        let e = e.context("outer").unwrap_err();
        assert_eq!(exit_code(&e), 2);
        assert_eq!(message(&e), "outer: --dx = 0: must be positive");
        let io = std::fs::read("/nonexistent/file").input_context(|| "--actions x".into());
        let io = io.context("outer").unwrap_err();
        assert_eq!(exit_code(&io), 2);
        assert!(message(&io).starts_with("outer: --actions x: "), "{io:#}");
        assert_eq!(exit_code(&anyhow::anyhow!("the simulation failed")), 1);
    }

    #[test]
    fn the_message_is_one_line_with_each_cause_once() {
        let e = VehicleParams::from_toml("[integration]\nstep = \"x\"\n")
            .input_context(|| "--params p.toml".into())
            .unwrap_err();
        assert_eq!(
            message(&e),
            "--params p.toml: cannot parse TOML parameters: TOML parse error at line 2, \
             column 8: invalid type: string \"x\", expected f64"
        );
    }
}
