//! `tensiongym-sim bench`: controllers × scenarios × seeds, in process and
//! in parallel; metrics tables and figures into a directory.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use baselines::bench::{
    self, ControllerKind, Job, JobResult, ScenarioKind, Settings, Variant, figures, output,
};
use env_core::vehicle::params::Scheme;
use serde_json::json;

use super::scenario_args::Integrator;

#[derive(clap::Args)]
pub struct Args {
    /// Controllers, comma-separated: envelope-pid, envelope-pid-paper, locked, huh, link.
    #[arg(
        long,
        default_value = "envelope-pid,locked,huh,link",
        value_delimiter = ','
    )]
    controllers: Vec<String>,
    /// Scenarios, comma-separated: obstacles, flat (20 km/h), parked (0.1 km/h), dNN (class D, 200 m, at NN km/h).
    #[arg(
        long,
        default_value = "obstacles,d10,d20,d30,d40",
        value_delimiter = ','
    )]
    scenarios: Vec<String>,
    /// Seeds: A..B (inclusive) or a comma-separated list. They seed the
    /// class-D roads; the obstacle course is the same for every seed.
    #[arg(long, default_value = "1..5")]
    seeds: String,
    /// Directory for metrics.json, metrics.csv and the figures (created).
    #[arg(long)]
    out: PathBuf,
    /// Rough-section length of the class-D roads (m).
    #[arg(long, default_value_t = 200.0)]
    length: f64,
    /// Length of the obstacle, flat and parked runs (s).
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Skip the robustness runs (envelope PID on the obstacles with Kq +50 %,
    /// Kc −50 %, Ctc +100 %, first seed).
    #[arg(long)]
    no_robustness: bool,
    /// Skip the figures.
    #[arg(long)]
    no_figures: bool,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Time-stepping scheme; the parameters' default if omitted.
    #[arg(long, value_enum)]
    integrator: Option<Integrator>,
    /// Vehicle parameters (TOML); the reference vehicle if omitted.
    #[arg(long)]
    params: Option<PathBuf>,
}

/// Checks `--length` (m) and `--duration` (s), shared by `bench` and `tune`.
pub fn check_run_lengths(length: f64, duration: f64) -> anyhow::Result<()> {
    if !(length > 0.0 && length <= 10_000.0) {
        bail!("--length {length}: must be above 0 and at most 10000 m");
    }
    if !(duration > 0.0 && duration <= 3600.0) {
        bail!("--duration {duration}: must be above 0 and at most 3600 s");
    }
    Ok(())
}

/// Parses `A..B` (inclusive) or `a,b,c`.
pub fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let bad =
        || format!("--seeds {text:?}: use A..B (inclusive) or a comma-separated list of integers");
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let a: u64 = a.trim().parse().with_context(bad)?;
        let b: u64 = b.trim().parse().with_context(bad)?;
        if b < a {
            bail!("--seeds {text:?}: the range is empty ({b} < {a})");
        }
        if b - a >= 10_000 {
            bail!("--seeds {text:?}: at most 10000 seeds");
        }
        (a..=b).collect()
    } else {
        text.split(',')
            .map(|s| s.trim().parse::<u64>().with_context(bad))
            .collect::<anyhow::Result<_>>()?
    };
    if seeds.is_empty() {
        bail!(bad());
    }
    Ok(seeds)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let controllers: Vec<ControllerKind> = args
        .controllers
        .iter()
        .map(|c| c.parse().map_err(anyhow::Error::msg))
        .collect::<anyhow::Result<_>>()?;
    let scenarios: Vec<ScenarioKind> = args
        .scenarios
        .iter()
        .map(|s| s.parse().map_err(anyhow::Error::msg))
        .collect::<anyhow::Result<_>>()?;
    let seeds = parse_seeds(&args.seeds)?;
    check_run_lengths(args.length, args.duration)?;
    // Fail on an unwritable directory now, not after the runs.
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create --out {}", args.out.display()))?;
    let probe = args.out.join(".tensiongym-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("cannot write into --out {}", args.out.display()))?;
    std::fs::remove_file(&probe).ok();

    let mut params = super::load_params(args.params.as_deref())?;
    if let Some(i) = args.integrator {
        params.integration.scheme = match i {
            Integrator::Rk4 => Scheme::Rk4,
            Integrator::Symplectic => Scheme::Symplectic,
        };
    }
    let mut jobs = Vec::new();
    for &controller in &controllers {
        for &scenario in &scenarios {
            for (k, &seed) in seeds.iter().enumerate() {
                jobs.push(Job {
                    controller,
                    scenario,
                    variant: Variant::Nominal,
                    seed,
                    keep_series: k == 0,
                });
            }
        }
    }
    if !args.no_robustness
        && controllers.contains(&ControllerKind::EnvelopePid)
        && scenarios.contains(&ScenarioKind::Obstacles)
    {
        for variant in Variant::ROBUSTNESS {
            jobs.push(Job {
                controller: ControllerKind::EnvelopePid,
                scenario: ScenarioKind::Obstacles,
                variant,
                seed: seeds[0],
                keep_series: true,
            });
        }
    }
    let settings = Settings {
        params,
        length: args.length,
        duration: args.duration,
    };
    let total = jobs.len();
    eprintln!("tensiongym-sim bench: {total} runs");
    let start = Instant::now();
    let progress = |k: usize, r: &JobResult| {
        eprintln!(
            "[{k:>4}/{total}] {:<19} {:<18} seed {:<4} {:>6.1} s simulated in {:>5.1} s{}",
            r.job.controller.name(),
            r.job.scenario_name(),
            r.job.seed,
            r.sim_seconds,
            r.wall_seconds,
            r.non_finite
                .as_ref()
                .map_or(String::new(), |e| format!("  STOPPED: {e}")),
        );
    };
    let results = bench::run_all(&jobs, &settings, args.threads, &progress)?;
    let wall = start.elapsed().as_secs_f64();
    let rows = output::rows(&results);
    let aggregates = output::aggregates(&rows);
    let meta = json!({
        "controllers": controllers.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "scenarios": scenarios.iter().map(|s| s.name()).collect::<Vec<_>>(),
        "seeds": seeds,
        "class_d_length_m": args.length,
        "obstacle_duration_s": args.duration,
        "integrator": format!("{:?}", settings.params.integration.scheme).to_lowercase(),
        "sample_interval_s": bench::SAMPLE,
        "wall_seconds": wall,
        "threads": if args.threads == 0 { rayon::current_num_threads() } else { args.threads },
    });
    output::write(&args.out, &rows, &aggregates, meta)?;
    print!("{}", output::headline(&aggregates));
    if !args.no_figures {
        for path in figures::write_all(&args.out, &results)? {
            eprintln!("wrote {}", path.display());
        }
    }
    eprintln!(
        "tensiongym-sim bench: {total} runs in {wall:.1} s; metrics in {}",
        args.out.join("metrics.json").display()
    );
    let stopped = results.iter().filter(|r| r.non_finite.is_some()).count();
    if stopped > 0 {
        eprintln!(
            "tensiongym-sim bench: {stopped} runs stopped on a non-finite state (non_finite = 1 in the metrics)"
        );
    }
    Ok(())
}
