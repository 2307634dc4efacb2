//! The evaluation harness: every controller on every scenario and seed, in
//! parallel, measured by env-core's [`EpisodeMetrics`], with the time series
//! the paper's figures need. It writes rows; `tensiongym report` (Python)
//! draws the tables and figures from them.
//!
//! - [`scenarios`]: the scenario presets (`obstacles`, `flat`, `parked`, `dNN`).
//! - [`series`]: the time series of a run, named as the env's info columns.
//! - [`output`]: `metrics.csv`, `metrics.json` and `series.json`.

pub mod output;
pub mod scenarios;
pub mod series;

use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use env_core::VehicleParams;
use env_core::control::{Locked, TensionerController};
use env_core::metrics::EpisodeMetrics;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::Vehicle;
use env_core::vehicle::run::Run;
use rayon::prelude::*;
use thiserror::Error;

pub use scenarios::ScenarioKind;
pub use series::Series;

use crate::road_wheel::{HuhEstimated, Link};
use env_core::control::envelope_pid::{EnvelopePid, Preset};
use env_core::control::pid::PidGains;

/// Sample interval of metrics and series (s).
pub const SAMPLE: f64 = 0.01;

/// A tensioner controller of the harness.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// The paper's envelope PID with this vehicle's gains.
    EnvelopePid,
    /// The envelope PID with the paper's printed gains.
    EnvelopePidPaper,
    /// The fixed tensioner.
    Locked,
    /// Huh-style estimated tension from the first road wheel.
    Huh,
    /// The M1A1-style road-wheel link.
    Link,
}

impl ControllerKind {
    /// Every controller, in report order.
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::EnvelopePid,
        ControllerKind::EnvelopePidPaper,
        ControllerKind::Locked,
        ControllerKind::Huh,
        ControllerKind::Link,
    ];

    /// Its name on the command line and in the metrics.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::EnvelopePid => "envelope-pid",
            ControllerKind::EnvelopePidPaper => "envelope-pid-paper",
            ControllerKind::Locked => "locked",
            ControllerKind::Huh => "huh",
            ControllerKind::Link => "link",
        }
    }

    /// A fresh controller for `vehicle` (the nominal one: controllers are
    /// designed on the nominal model).
    pub fn build(self, vehicle: &Vehicle) -> Result<Box<dyn TensionerController>, String> {
        Ok(match self {
            ControllerKind::EnvelopePid => Box::new(EnvelopePid::preset(vehicle, Preset::Tuned)),
            ControllerKind::EnvelopePidPaper => {
                Box::new(EnvelopePid::preset(vehicle, Preset::Paper))
            }
            ControllerKind::Locked => Box::new(Locked),
            ControllerKind::Huh => Box::new(HuhEstimated::new(vehicle).map_err(|e| e.to_string())?),
            ControllerKind::Link => Box::new(Link::new(vehicle).map_err(|e| e.to_string())?),
        })
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|c| c.name()).collect();
                format!("unknown controller `{s}`: use one of {}", names.join(", "))
            })
    }
}

/// A change of the hydraulics for the robustness runs (the paper's Fig. 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// The reference vehicle.
    Nominal,
    /// Kq + 50 %.
    FlowGainUp,
    /// Kc − 50 %.
    FlowPressureDown,
    /// Ctc + 100 %.
    LeakageUp,
}

impl Variant {
    /// The robustness variants.
    pub const ROBUSTNESS: [Variant; 3] = [
        Variant::FlowGainUp,
        Variant::FlowPressureDown,
        Variant::LeakageUp,
    ];

    /// Its name: `nominal`, `Kq+50%`, `Kc-50%` or `Ctc+100%`.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Nominal => "nominal",
            Variant::FlowGainUp => "Kq+50%",
            Variant::FlowPressureDown => "Kc-50%",
            Variant::LeakageUp => "Ctc+100%",
        }
    }

    /// Suffix of the scenario name: empty for nominal, else `_` and the name.
    pub fn suffix(self) -> String {
        match self {
            Variant::Nominal => String::new(),
            v => format!("_{}", v.name()),
        }
    }

    /// Whether the variant changes `params`: the orifice valve has no Kc of
    /// its own (it follows from its flow), so Kc − 50 % needs the `paper`
    /// hydraulics.
    pub fn applies_to(self, params: &VehicleParams) -> bool {
        self != Variant::FlowPressureDown || params.hydraulics.model.is_paper()
    }

    /// `params` changed by the variant (see [`Self::applies_to`]).
    pub fn apply(self, mut params: VehicleParams) -> VehicleParams {
        let h = &mut params.hydraulics;
        match self {
            Variant::Nominal => {}
            Variant::FlowGainUp => h.scale_flow_gain(1.5),
            Variant::FlowPressureDown => h.flow_pressure_coeff *= 0.5,
            Variant::LeakageUp => h.scale_leakage(2.0),
        }
        params
    }
}

/// One run of the harness.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    pub controller: ControllerKind,
    pub scenario: ScenarioKind,
    pub variant: Variant,
    pub seed: u64,
    /// Keep the time series (for the figures).
    pub keep_series: bool,
}

impl Job {
    /// The scenario's name with the variant's suffix.
    pub fn scenario_name(&self) -> String {
        format!("{}{}", self.scenario.name(), self.variant.suffix())
    }
}

/// What one run gave.
#[derive(Debug, Clone)]
pub struct JobResult {
    pub job: Job,
    /// The scenario it ran.
    pub spec: ScenarioSpec,
    /// Metrics in [`EpisodeMetrics::values`] order.
    pub metrics: Vec<(String, f64)>,
    /// The series, if the job kept them.
    pub series: Option<Series>,
    /// Simulated time (s) and its wall time (s).
    pub sim_seconds: f64,
    pub wall_seconds: f64,
    /// The state became non-finite, and the run stopped there.
    pub non_finite: Option<String>,
}

/// Why the harness could not run.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BenchError {
    #[error("{controller} on {scenario} (seed {seed}): {reason}")]
    Job {
        controller: ControllerKind,
        scenario: String,
        seed: u64,
        reason: String,
    },
    #[error("cannot build the thread pool: {0}")]
    Pool(String),
}

/// Options shared by every job.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The reference parameters.
    pub params: VehicleParams,
    /// Rough-section length of the class-D roads (m). Paper: 200.
    pub length: f64,
    /// Obstacle-course duration (s). Paper: 10.
    pub duration: f64,
    /// The vehicle models of `params`' variants, shared by every job.
    pub models: Models,
}

/// Each variant's vehicle model, built from [`Settings::params`] by the
/// first job that needs it and shared by the others, so that each model
/// settles once ([`Vehicle::rest_state`]).
#[derive(Debug, Clone, Default)]
pub struct Models([OnceLock<Arc<Vehicle>>; 4]);

impl Models {
    /// `variant`'s model of `params`.
    fn get(&self, variant: Variant, params: &VehicleParams) -> Result<Arc<Vehicle>, String> {
        if !variant.applies_to(params) {
            return Err(format!(
                "the {} variant needs hydraulics.model = \"paper\"",
                variant.name()
            ));
        }
        let cell = &self.0[variant as usize];
        if let Some(model) = cell.get() {
            return Ok(model.clone());
        }
        let model = Vehicle::new(variant.apply(params.clone())).map_err(|e| e.to_string())?;
        Ok(cell.get_or_init(|| Arc::new(model)).clone())
    }
}

/// Runs `job`. The metrics window is the whole run on the obstacle course
/// and the rough section (from the hull's centre of mass reaching it) on
/// the class-D roads.
pub fn run_job(job: &Job, settings: &Settings) -> Result<JobResult, BenchError> {
    run_job_with(job, settings, None)
}

/// [`run_job`], with `gains` (both sides) replacing the envelope PID's
/// preset; the tuner's evaluation.
pub fn run_job_with(
    job: &Job,
    settings: &Settings,
    gains: Option<PidGains>,
) -> Result<JobResult, BenchError> {
    let fail = |reason: String| BenchError::Job {
        controller: job.controller,
        scenario: job.scenario_name(),
        seed: job.seed,
        reason,
    };
    let start = Instant::now();
    let nominal = Vehicle::new(settings.params.clone()).map_err(|e| fail(e.to_string()))?;
    let mut controller = match gains {
        Some(g) => Box::new(EnvelopePid::new(&nominal, [g; 2])),
        None => job.controller.build(&nominal).map_err(fail)?,
    };
    let spec = job
        .scenario
        .spec(job.seed, settings.length, settings.duration);
    let vehicle = settings
        .models
        .get(job.variant, &settings.params)
        .map_err(fail)?;
    let scenario = spec.build().map_err(|e| fail(e.to_string()))?;
    let mut run = Run::start(vehicle, scenario).map_err(|e| fail(e.to_string()))?;
    let h = settings.params.integration.step;
    let per_sample = (SAMPLE / h).round().max(1.0) as u64;
    let mut metrics = EpisodeMetrics::new(per_sample as f64 * h);
    let mut series = job.keep_series.then(Series::default);
    let mut non_finite = None;
    let mut steps = 0u64;
    loop {
        if steps.is_multiple_of(per_sample) {
            let m = run.measure();
            if run.scenario().measures(m.x) {
                metrics.record(&m);
                if let Some(s) = series.as_mut() {
                    s.push(run.data().time(), &m);
                }
            }
        }
        if run.finished() {
            break;
        }
        if let Err(e) = run.step_with(controller.as_mut()) {
            non_finite = Some(e.to_string());
            break;
        }
        steps += 1;
    }
    Ok(JobResult {
        job: job.clone(),
        spec,
        metrics: metrics.values(),
        series,
        sim_seconds: run.data().time(),
        wall_seconds: start.elapsed().as_secs_f64(),
        non_finite,
    })
}

/// Runs `jobs` on `threads` threads (0: one per core), calling `progress`
/// as each finishes (with the count done); results in `jobs` order.
pub fn run_all(
    jobs: &[Job],
    settings: &Settings,
    threads: usize,
    progress: &(dyn Fn(usize, &JobResult) + Sync),
) -> Result<Vec<JobResult>, BenchError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| BenchError::Pool(e.to_string()))?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    pool.install(|| {
        jobs.par_iter()
            .map(|job| {
                let result = run_job(job, settings)?;
                let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(k, &result);
                Ok(result)
            })
            .collect()
    })
}
