//! The harness's scenario presets, written once: `obstacles` (the paper's
//! course at 30 km/h), `obstacles-var` (the seeded family of variants of
//! that course, one per seed, at 30 km/h), `dNN` (ISO 8608 class D at NN km/h, the paper's
//! random road), `flat` (flat road at 20 km/h) and `parked` (flat road at
//! 0.1 km/h), both as long as the obstacle runs: where a controller that
//! excites the vehicle by itself shows it. The Python CLI obtains them from
//! `tensiongym-sim scenarios` instead of declaring them again.

use std::str::FromStr;

use env_core::road::{Coherence, RoadClass};
use env_core::scenario::{MAX_SPEED_KMH, ScenarioSpec};

/// Cruising speed of the obstacle course (km/h). Paper, section 4.1: 30.
pub const OBSTACLES_SPEED_KMH: f64 = 30.0;
/// Cruising speed of the `flat` preset (km/h).
pub const FLAT_SPEED_KMH: f64 = 20.0;
/// Cruising speed of the `parked` preset (km/h): standing, to the
/// tensioner, but still a run with a speed schedule.
pub const PARKED_SPEED_KMH: f64 = 0.1;

/// A scenario preset of the harness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScenarioKind {
    /// The obstacle course.
    Obstacles,
    /// The obstacle course's variant of each seed
    /// ([`env_core::road::ObstacleCourse::variant_bumps`]).
    ObstacleVariants,
    /// Flat road at [`FLAT_SPEED_KMH`].
    Flat,
    /// Flat road at [`PARKED_SPEED_KMH`].
    Parked,
    /// Class D at this speed (km/h).
    ClassD(f64),
}

impl ScenarioKind {
    /// Its name, e.g. `obstacles` or `d20`.
    pub fn name(self) -> String {
        match self {
            ScenarioKind::Obstacles => "obstacles".into(),
            ScenarioKind::ObstacleVariants => "obstacles-var".into(),
            ScenarioKind::Flat => "flat".into(),
            ScenarioKind::Parked => "parked".into(),
            ScenarioKind::ClassD(v) => format!("d{v}"),
        }
    }

    /// The scenario for `seed` (the road's, or the obstacle variant's; the
    /// paper's obstacle course has none) with rough sections of `length` m
    /// and obstacle runs of `duration` s.
    pub fn spec(self, seed: u64, length: f64, duration: f64) -> ScenarioSpec {
        match self {
            ScenarioKind::Obstacles => ScenarioSpec::Obstacles {
                speed_kmh: OBSTACLES_SPEED_KMH,
                duration,
                variant: None,
                random_variant: false,
            },
            ScenarioKind::ObstacleVariants => ScenarioSpec::Obstacles {
                speed_kmh: OBSTACLES_SPEED_KMH,
                duration,
                variant: Some(seed),
                random_variant: false,
            },
            ScenarioKind::Flat => ScenarioSpec::Flat {
                speed_kmh: FLAT_SPEED_KMH,
                duration,
            },
            ScenarioKind::Parked => ScenarioSpec::Flat {
                speed_kmh: PARKED_SPEED_KMH,
                duration,
            },
            ScenarioKind::ClassD(speed) => ScenarioSpec::Iso8608 {
                class: RoadClass::D,
                speed_kmh: speed,
                length,
                seed: Some(seed),
                bumps: Vec::new(),
                coherence: Coherence::default(),
            },
        }
    }
}

impl FromStr for ScenarioKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "unknown scenario `{s}`: use obstacles, obstacles-var, flat, parked or dNN (class D at NN km/h, e.g. d20)"
            )
        };
        match s {
            "obstacles" => return Ok(ScenarioKind::Obstacles),
            "obstacles-var" => return Ok(ScenarioKind::ObstacleVariants),
            "flat" => return Ok(ScenarioKind::Flat),
            "parked" => return Ok(ScenarioKind::Parked),
            _ => {}
        }
        let speed: f64 = s
            .strip_prefix('d')
            .ok_or_else(bad)?
            .parse()
            .map_err(|_| bad())?;
        if !(speed > 0.0 && speed <= MAX_SPEED_KMH) {
            return Err(format!(
                "scenario `{s}`: the speed must be above 0 and at most {MAX_SPEED_KMH} km/h"
            ));
        }
        Ok(ScenarioKind::ClassD(speed))
    }
}
