//! Scenario and vehicle options shared by `run` and `render`.

use std::path::PathBuf;

use env_core::VehicleParams;
use env_core::road::RoadClass;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::params::Scheme;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ScenarioKind {
    /// The paper's obstacle course at 30 km/h, 10 s.
    Obstacles,
    /// Flat road.
    Flat,
    /// ISO 8608 random road.
    Iso8608,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Integrator {
    /// Classic Runge–Kutta 4 (the paper's).
    Rk4,
    /// Semi-implicit (symplectic) Euler.
    Symplectic,
}

#[derive(clap::Args)]
pub struct ScenarioArgs {
    /// Scenario.
    #[arg(long, value_enum, default_value = "obstacles")]
    scenario: ScenarioKind,
    /// ISO 8608 class (iso8608).
    #[arg(long, default_value = "D")]
    class: RoadClass,
    /// Cruising speed (km/h); obstacles default to 30, others to 20.
    #[arg(long)]
    speed_kmh: Option<f64>,
    /// Rough-section length (m, iso8608).
    #[arg(long, default_value_t = 200.0)]
    length: f64,
    /// Road seed (iso8608).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run length (s) for flat and obstacles.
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
    /// The scenario asked for.
    pub fn spec(&self) -> ScenarioSpec {
        match self.scenario {
            ScenarioKind::Obstacles => ScenarioSpec::Obstacles {
                speed_kmh: self.speed_kmh.unwrap_or(30.0),
                duration: self.duration,
            },
            ScenarioKind::Flat => ScenarioSpec::Flat {
                speed_kmh: self.speed_kmh.unwrap_or(20.0),
                duration: self.duration,
            },
            ScenarioKind::Iso8608 => ScenarioSpec::Iso8608 {
                class: self.class,
                speed_kmh: self.speed_kmh.unwrap_or(20.0),
                length: self.length,
                seed: self.seed,
                bumps: Vec::new(),
            },
        }
    }

    /// The vehicle parameters, with the integrator override applied.
    pub fn params(&self) -> anyhow::Result<VehicleParams> {
        let mut params = super::load_params(self.params.as_deref())?;
        if let Some(i) = self.integrator {
            params.integration.scheme = match i {
                Integrator::Rk4 => Scheme::Rk4,
                Integrator::Symplectic => Scheme::Symplectic,
            };
        }
        Ok(params)
    }
}
