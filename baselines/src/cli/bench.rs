//! `tensiongym-sim bench`: controllers × scenarios × seeds, in process and
//! in parallel; the rows (one per run) and the first seed's time series
//! into a directory, for `tensiongym report` to draw.

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Instant;

use baselines::bench::{
    self, ControllerKind, Job, JobResult, ScenarioKind, Settings, Variant, output,
};
use serde_json::json;

use super::scenario_args::Integrator;
use super::{InputContext, bad};

/// The scenario presets, seeds and run lengths, as `bench` and
/// `scenarios` take them.
#[derive(clap::Args)]
pub(super) struct PresetArgs {
    /// Scenarios, comma-separated, each once: obstacles, obstacles-var (the
    /// obstacle course's variant of each seed), flat (20 km/h), parked
    /// (0.1 km/h), dNN (class D over --length, at NN km/h, above 0 and at
    /// most 80).
    #[arg(
        long,
        default_value = "obstacles,d10,d20,d30,d40",
        value_delimiter = ','
    )]
    pub(super) scenarios: Vec<String>,
    /// Seeds: A..B (inclusive) or a comma-separated list, at most 10000, each
    /// once. They seed the class-D roads and the obstacle variants; the
    /// paper's obstacle course is the same for every seed.
    #[arg(long, default_value = "1..5")]
    pub(super) seeds: String,
    /// Rough-section length of the class-D roads (m), above 0 and at most
    /// 10000.
    #[arg(long, default_value_t = 200.0)]
    pub(super) length: f64,
    /// Length of the obstacle, flat and parked runs (s), above 0 and at most
    /// 3600. Any run is limited to 3.6e7 physics steps: 3600 s at a
    /// 1e-4 s integration step, less at a finer one.
    #[arg(long, default_value_t = 10.0)]
    pub(super) duration: f64,
}

#[derive(clap::Args)]
pub struct Args {
    /// Controllers, comma-separated, each once: envelope-pid,
    /// envelope-pid-paper, locked, huh, link.
    #[arg(
        long,
        default_value = "envelope-pid,locked,huh,link",
        value_delimiter = ','
    )]
    controllers: Vec<String>,
    #[command(flatten)]
    presets: PresetArgs,
    /// Directory for metrics.csv, metrics.json and series.json (created).
    #[arg(long)]
    out: PathBuf,
    /// Skip the robustness runs (envelope PID on the obstacles with Kq +50 %,
    /// Kc −50 % (paper hydraulics only), Ctc +100 %, first seed).
    #[arg(long)]
    no_robustness: bool,
    /// Skip series.json (the first seed's time series, which the report's
    /// figures draw).
    #[arg(long)]
    no_series: bool,
    /// Worker threads: 0 (one per core) … the number of cores.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Time-stepping scheme; the parameters' default if omitted.
    #[arg(long, value_enum)]
    integrator: Option<Integrator>,
    /// Vehicle parameters (TOML); the reference vehicle if omitted.
    #[arg(long)]
    params: Option<PathBuf>,
}

/// Most seeds a run may name.
const MAX_SEEDS: usize = 10_000;

/// Parses `A..B` (inclusive) or `a,b,c`: at most [`MAX_SEEDS`], none twice.
pub(super) fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let bad_seeds =
        || format!("--seeds {text:?}: use A..B (inclusive) or a comma-separated list of integers");
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let a: u64 = a.trim().parse().input_context(bad_seeds)?;
        let b: u64 = b.trim().parse().input_context(bad_seeds)?;
        if b < a {
            return Err(bad(format!(
                "--seeds {text:?}: the range is empty ({b} < {a})"
            )));
        }
        if b - a >= MAX_SEEDS as u64 {
            return Err(bad(format!("--seeds {text:?}: at most {MAX_SEEDS} seeds")));
        }
        (a..=b).collect()
    } else {
        text.split(',')
            .map(|s| s.trim().parse::<u64>().input_context(bad_seeds))
            .collect::<anyhow::Result<_>>()?
    };
    if seeds.len() > MAX_SEEDS {
        return Err(bad(format!("--seeds {text:?}: at most {MAX_SEEDS} seeds")));
    }
    if let Some(k) = first_repeat(&seeds) {
        return Err(bad(format!(
            "--seeds {text:?}: {} is named twice",
            seeds[k]
        )));
    }
    Ok(seeds)
}

/// The index of the first item of `items` that an earlier one equals: a
/// repeated controller, scenario or seed would count twice in the means.
pub(super) fn first_repeat<T: PartialEq>(items: &[T]) -> Option<usize> {
    (0..items.len()).find(|&k| items[..k].contains(&items[k]))
}

/// Parses the comma-separated names of `flag`, none twice.
fn parse_names<T: FromStr<Err = String> + PartialEq>(
    flag: &str,
    names: &[String],
) -> anyhow::Result<Vec<T>> {
    let parsed: Vec<T> = names
        .iter()
        .map(|name| {
            name.parse()
                .map_err(|e| bad(format!("{flag} {name:?}: {e}")))
        })
        .collect::<anyhow::Result<_>>()?;
    if let Some(k) = first_repeat(&parsed) {
        return Err(bad(format!("{flag}: {:?} is named twice", names[k])));
    }
    Ok(parsed)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let controllers: Vec<ControllerKind> = parse_names("--controllers", &args.controllers)?;
    let scenarios: Vec<ScenarioKind> = parse_names("--scenarios", &args.presets.scenarios)?;
    let seeds = parse_seeds(&args.presets.seeds)?;
    super::check_run_lengths(args.presets.length, args.presets.duration)?;
    super::check_threads(args.threads)?;
    let params = super::load_params(args.params.as_deref(), args.integrator)?;
    for scenario in &scenarios {
        let (what, seconds) = match scenario {
            ScenarioKind::ClassD(kmh) => (
                format!(
                    "--scenarios {} --length {}",
                    scenario.name(),
                    args.presets.length
                ),
                args.presets.length / (kmh / 3.6),
            ),
            _ => (
                format!(
                    "--scenarios {} --duration {}",
                    scenario.name(),
                    args.presets.duration
                ),
                args.presets.duration,
            ),
        };
        super::check_steps(&what, seconds, params.integration.step)?;
    }
    // Fail on an unwritable directory now, not after the runs.
    std::fs::create_dir_all(&args.out)
        .input_context(|| format!("cannot create --out {}", args.out.display()))?;
    let probe = args.out.join(".tensiongym-write-test");
    std::fs::write(&probe, b"")
        .input_context(|| format!("cannot write into --out {}", args.out.display()))?;
    std::fs::remove_file(&probe).ok();

    let mut jobs = Vec::new();
    for &controller in &controllers {
        for &scenario in &scenarios {
            for (k, &seed) in seeds.iter().enumerate() {
                jobs.push(Job {
                    controller,
                    scenario,
                    variant: Variant::Nominal,
                    seed,
                    keep_series: k == 0 && !args.no_series,
                });
            }
        }
    }
    if !args.no_robustness
        && controllers.contains(&ControllerKind::EnvelopePid)
        && scenarios.contains(&ScenarioKind::Obstacles)
    {
        for variant in Variant::ROBUSTNESS {
            if !variant.applies_to(&params) {
                eprintln!(
                    "tensiongym-sim bench: skipping the {} robustness run: the orifice \
                     hydraulics have no Kc of their own (use hydraulics.model = \"paper\")",
                    variant.name()
                );
                continue;
            }
            jobs.push(Job {
                controller: ControllerKind::EnvelopePid,
                scenario: ScenarioKind::Obstacles,
                variant,
                seed: seeds[0],
                keep_series: !args.no_series,
            });
        }
    }
    let settings = Settings {
        params,
        length: args.presets.length,
        duration: args.presets.duration,
        models: Default::default(),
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
    let meta = json!({
        "model_version": env_core::MODEL_VERSION,
        "controllers": controllers.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "scenarios": scenarios.iter().map(|s| s.name()).collect::<Vec<_>>(),
        "seeds": seeds,
        "class_d_length_m": args.presets.length,
        "obstacle_duration_s": args.presets.duration,
        "integrator": format!("{:?}", settings.params.integration.scheme).to_lowercase(),
        "sample_interval_s": bench::SAMPLE,
        "wall_seconds": wall,
        "threads": if args.threads == 0 { rayon::current_num_threads() } else { args.threads },
    });
    output::write(&args.out, &rows, meta)?;
    if !args.no_series {
        output::write_series(&args.out, &results)?;
    }
    eprintln!(
        "tensiongym-sim bench: {total} runs in {wall:.1} s; rows in {}",
        args.out.join("metrics.csv").display()
    );
    println!(
        "tables and figures: tensiongym report {}",
        args.out.display()
    );
    let stopped = results.iter().filter(|r| r.non_finite.is_some()).count();
    if stopped > 0 {
        eprintln!(
            "tensiongym-sim bench: {stopped} runs stopped on a non-finite state (non_finite = 1 in the metrics)"
        );
    }
    Ok(())
}
