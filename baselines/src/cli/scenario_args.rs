//! Scenario and vehicle options shared by `run` and `render`: a road kind
//! with free speed, class, length and seed. The obstacle course and flat
//! road default to the bench presets' speeds (`baselines::bench::scenarios`).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use baselines::bench::scenarios::{FLAT_SPEED_KMH, OBSTACLES_SPEED_KMH};
use env_core::VehicleParams;
use env_core::road::{Coherence, RoadClass};
use env_core::scenario::{Scenario, ScenarioSpec};
use env_core::vehicle::Vehicle;
use env_core::vehicle::params::Scheme;
use env_core::vehicle::run::{Run, RunError};
use env_core::vehicle::settle::SettleError;

use super::InputContext;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ScenarioKind {
    /// The paper's obstacle course at 30 km/h, 10 s.
    Obstacles,
    /// Flat road.
    Flat,
    /// ISO 8608 random road.
    Iso8608,
}

/// How the two tracks of an ISO 8608 road relate.
#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
pub enum CoherenceKind {
    /// Independent tracks (the default up to model version 2).
    Independent,
    /// An isotropic surface, over the vehicle's gauge (`hull.gauge`): the
    /// default.
    Isotropic,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Integrator {
    /// Classic Runge–Kutta 4 (the paper's).
    Rk4,
    /// Semi-implicit (symplectic) Euler.
    Symplectic,
}

impl Integrator {
    pub fn scheme(self) -> Scheme {
        match self {
            Integrator::Rk4 => Scheme::Rk4,
            Integrator::Symplectic => Scheme::Symplectic,
        }
    }
}

#[derive(clap::Args)]
pub struct ScenarioArgs {
    /// Scenario.
    #[arg(long, value_enum, default_value = "obstacles")]
    scenario: ScenarioKind,
    /// ISO 8608 class (iso8608).
    #[arg(long, default_value = "D")]
    class: RoadClass,
    /// Cruising speed (km/h), above 0 and at most 80; obstacles default to
    /// 30, others to 20.
    #[arg(long)]
    speed_kmh: Option<f64>,
    /// Rough-section length (m, iso8608), above 0 and at most 10000.
    #[arg(long, default_value_t = 200.0)]
    length: f64,
    /// Road seed (iso8608).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Coherence of the left and right tracks (iso8608).
    #[arg(long, value_enum, default_value = "isotropic")]
    coherence: CoherenceKind,
    /// Variant seed of the obstacle course (obstacles); the paper's course
    /// if omitted.
    #[arg(long)]
    variant: Option<u64>,
    /// Run length (s) for flat and obstacles, above 0 and at most 3600. Any
    /// run is limited to 3.6e7 physics steps: 3600 s at a 1e-4 s
    /// integration step, less at a finer one.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Time-stepping scheme; the parameters' default if omitted.
    #[arg(long, value_enum)]
    integrator: Option<Integrator>,
    /// Vehicle parameters (TOML); the reference vehicle if omitted.
    #[arg(long)]
    params: Option<PathBuf>,
}

impl ScenarioArgs {
    /// The scenario asked for, on a vehicle of `gauge` (m) between its
    /// tracks' centre lines.
    fn spec(&self, gauge: f64) -> ScenarioSpec {
        match self.scenario {
            ScenarioKind::Obstacles => ScenarioSpec::Obstacles {
                speed_kmh: self.speed_kmh.unwrap_or(OBSTACLES_SPEED_KMH),
                duration: self.duration,
                variant: self.variant,
                random_variant: false,
            },
            ScenarioKind::Flat => {
                ScenarioSpec::flat(self.speed_kmh.unwrap_or(FLAT_SPEED_KMH), self.duration)
            }
            ScenarioKind::Iso8608 => ScenarioSpec::Iso8608 {
                class: self.class,
                speed_kmh: self.speed_kmh.unwrap_or(20.0),
                length: self.length,
                seed: Some(self.seed),
                bumps: Vec::new(),
                coherence: match self.coherence {
                    CoherenceKind::Independent => Coherence::Independent,
                    CoherenceKind::Isotropic => Coherence::Isotropic { track_width: gauge },
                },
            },
        }
    }

    /// The scenario's flags and their values, for messages.
    pub fn describe(&self) -> String {
        // The gauge does not show in the flags.
        let spec = self.spec(f64::NAN);
        match (self.scenario, &spec) {
            (
                ScenarioKind::Obstacles,
                ScenarioSpec::Obstacles {
                    speed_kmh,
                    duration,
                    variant,
                    ..
                },
            ) => format!(
                "--scenario obstacles --speed-kmh {speed_kmh} --duration {duration}{}",
                variant.map_or(String::new(), |v| format!(" --variant {v}"))
            ),
            (
                ScenarioKind::Flat,
                ScenarioSpec::Flat {
                    speed_kmh,
                    duration,
                },
            ) => format!("--scenario flat --speed-kmh {speed_kmh} --duration {duration}"),
            (
                ScenarioKind::Iso8608,
                ScenarioSpec::Iso8608 {
                    class,
                    speed_kmh,
                    length,
                    ..
                },
            ) => format!(
                "--scenario iso8608 --class {class} --speed-kmh {speed_kmh} --length {length}{}",
                match self.coherence {
                    CoherenceKind::Independent => " --coherence independent",
                    CoherenceKind::Isotropic => "",
                }
            ),
            // `spec` makes the kind's own scenario.
            _ => format!("{spec:?}"),
        }
    }

    /// Checks every value: the vehicle parameters (with the integrator
    /// override) and the built scenario.
    pub fn checked(&self) -> anyhow::Result<(VehicleParams, Scenario)> {
        super::check_run_lengths(self.length, self.duration)?;
        let params = super::load_params(self.params.as_deref(), self.integrator)?;
        let scenario = self
            .spec(params.hull.gauge)
            .build()
            .input_context(|| self.describe())?;
        Ok((params, scenario))
    }

    /// Places the settled vehicle at the start of `scenario`. A chain that
    /// does not fit the wheels is the parameter file's fault; a vehicle that
    /// does not settle is a failure of the model.
    pub fn start(&self, params: VehicleParams, scenario: Scenario) -> anyhow::Result<Run> {
        let vehicle = Arc::new(Vehicle::new(params).context("invalid parameters")?);
        match Run::start(vehicle, scenario) {
            Ok(run) => Ok(run),
            Err(
                e @ RunError::Settle(SettleError::ChainLength { .. } | SettleError::Envelope(_)),
            ) => Err(e).input_context(|| match &self.params {
                Some(path) => format!("--params {}", path.display()),
                None => "the reference vehicle".into(),
            }),
            Err(e) => Err(e).context("cannot start the run"),
        }
    }
}
