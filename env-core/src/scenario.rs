//! Scenarios: a road, where the vehicle starts on it, the speed it is asked
//! to drive, and when the run ends.
//!
//! Every scenario starts the vehicle at rest on flat road and asks it to
//! accelerate at a fixed rate to its cruising speed, then hold it:
//! - `flat`: flat road at a speed, for a duration;
//! - `obstacles`: the paper's obstacle course (section 4.1): the centre of
//!   mass starts 10 m into the 50 m run-up, the schedule reaches 30 km/h at
//!   2.5 m/s² (3.3 s, 14 m), so the front road wheel meets the first bump at
//!   about t = 6 s, and the run lasts 10 s, as the paper's;
//! - `iso8608`: a class-D (or other) road of a given length at a speed, after
//!   a flat lead-in long enough to reach that speed, with a 5 m fade-in; it
//!   ends when the centre of mass leaves the rough section.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::{self, ParamError};
use crate::road::{self, Bump, Iso8608, ObstacleCourse, Road, RoadClass};

/// The speed schedule: accelerate at `acceleration` to `target`, then hold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedSchedule {
    /// Cruising speed (m/s).
    pub target: f64,
    /// Acceleration to it (m/s²).
    pub acceleration: f64,
}

impl SpeedSchedule {
    /// The reference speed at time `t` (m/s).
    pub fn at(&self, t: f64) -> f64 {
        (self.acceleration * t).min(self.target)
    }
    /// Distance covered until the target speed is reached (m).
    pub fn run_up(&self) -> f64 {
        0.5 * self.target * self.target / self.acceleration
    }
}

/// Fastest cruising speed a scenario accepts (km/h).
pub const MAX_SPEED_KMH: f64 = 80.0;

/// Acceleration of every schedule (m/s²), within what the engine gives this
/// vehicle at 30 km/h (735 kW / 33.8 t / 8.3 m/s ≈ 2.6 m/s²).
pub const ACCELERATION: f64 = 2.5;

/// A scenario as configured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ScenarioSpec {
    /// Flat road.
    Flat {
        /// Cruising speed (km/h).
        speed_kmh: f64,
        /// Run length (s).
        duration: f64,
    },
    /// The paper's obstacle course.
    Obstacles {
        /// Cruising speed (km/h). Paper: 30.
        speed_kmh: f64,
        /// Run length (s). Paper: 10.
        duration: f64,
    },
    /// An ISO 8608 random road.
    Iso8608 {
        /// Roughness class.
        class: RoadClass,
        /// Cruising speed (km/h).
        speed_kmh: f64,
        /// Length of the rough section (m). Paper: 200.
        length: f64,
        /// Road seed.
        seed: u64,
        /// Bumps laid on the rough section; each `start` is measured from
        /// the start of the rough section (m). None by default.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        bumps: Vec<Bump>,
    },
}

/// A scenario ready to run.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name, e.g. "obstacles" or "iso8608-D-20kmh".
    pub name: String,
    /// The road.
    pub road: Arc<Road>,
    /// Where the hull's centre of mass starts (m).
    pub start_x: f64,
    /// The run ends when the centre of mass passes this x (m) …
    pub end_x: f64,
    /// … or after this long (s).
    pub duration: f64,
    /// Episode metrics count the samples taken with the centre of mass at
    /// or past this x (m) and short of `end_x` (see [`Scenario::measures`]):
    /// the rough section of an ISO 8608 road, not its flat run-up; −∞ on
    /// the other roads.
    pub measure_from_x: f64,
    /// The speed schedule.
    pub speed: SpeedSchedule,
}

/// Where the centre of mass starts on every road (m): the road's first
/// metres are flat, and the track's rear end (5.5 m behind the centre of
/// mass at most) stays on them.
const START_X: f64 = 10.0;

impl Scenario {
    /// Whether a sample with the centre of mass at `x` (m) counts in the
    /// episode metrics: on the measured stretch, `measure_from_x` ≤ x <
    /// `end_x`. The env and the bench harness both use this, so that an
    /// episode is measured on the same samples however it is stepped.
    pub fn measures(&self, x: f64) -> bool {
        x >= self.measure_from_x && x < self.end_x
    }
}

/// The ISO 8608 road of a scenario with `length` m of roughness driven on
/// `schedule`: it reaches speed on the flat, then 10 m more before the
/// front wheel (about 4 m ahead of the centre of mass) meets roughness.
fn iso_road(class: RoadClass, schedule: SpeedSchedule, length: f64) -> Iso8608 {
    Iso8608 {
        class,
        length: length + 10.0,
        lead_in: (START_X + schedule.run_up() + 15.0).ceil(),
        fade_in: 5.0,
        ..Iso8608::default()
    }
}

impl ScenarioSpec {
    /// The points of each side of the road table [`ScenarioSpec::build`]
    /// makes, known without building it (as a float: unvalidated fields
    /// may give any number).
    pub fn road_points(&self) -> f64 {
        match self {
            ScenarioSpec::Flat { .. } => 2.0,
            ScenarioSpec::Obstacles { .. } => ObstacleCourse::default().table_points(),
            &ScenarioSpec::Iso8608 {
                class,
                speed_kmh,
                length,
                ..
            } => {
                let schedule = SpeedSchedule {
                    target: speed_kmh / 3.6,
                    acceleration: ACCELERATION,
                };
                iso_road(class, schedule, length).table_points()
            }
        }
    }

    /// The paper's obstacle scenario.
    pub fn obstacles() -> Self {
        ScenarioSpec::Obstacles {
            speed_kmh: 30.0,
            duration: 10.0,
        }
    }

    /// The paper's random-road scenario at `speed_kmh`: 200 m of class D.
    pub fn class_d(speed_kmh: f64, seed: u64) -> Self {
        ScenarioSpec::Iso8608 {
            class: RoadClass::D,
            speed_kmh,
            length: 200.0,
            seed,
            bumps: Vec::new(),
        }
    }

    /// Checks the fields and builds the road.
    pub fn build(&self) -> Result<Scenario, ParamError> {
        let speed = |kmh: f64| -> Result<SpeedSchedule, ParamError> {
            error::positive("scenario.speed_kmh", kmh)?;
            if kmh > MAX_SPEED_KMH {
                return Err(error::out_of_range(
                    "scenario.speed_kmh",
                    kmh,
                    format!(
                        "above {MAX_SPEED_KMH} km/h, beyond what this vehicle's model is meant for"
                    ),
                ));
            }
            Ok(SpeedSchedule {
                target: kmh / 3.6,
                acceleration: ACCELERATION,
            })
        };
        match self {
            &ScenarioSpec::Flat {
                speed_kmh,
                duration,
            } => {
                let schedule = speed(speed_kmh)?;
                error::positive("scenario.duration", duration)?;
                let length = START_X + schedule.target * duration + 20.0;
                Ok(Scenario {
                    name: format!("flat-{speed_kmh}kmh"),
                    road: Arc::new(road::flat(length)?),
                    start_x: START_X,
                    end_x: f64::INFINITY,
                    duration,
                    measure_from_x: f64::NEG_INFINITY,
                    speed: schedule,
                })
            }
            &ScenarioSpec::Obstacles {
                speed_kmh,
                duration,
            } => {
                let schedule = speed(speed_kmh)?;
                error::positive("scenario.duration", duration)?;
                let course = ObstacleCourse::default();
                Ok(Scenario {
                    name: "obstacles".into(),
                    road: Arc::new(course.build()?),
                    start_x: START_X,
                    end_x: f64::INFINITY,
                    duration,
                    measure_from_x: f64::NEG_INFINITY,
                    speed: schedule,
                })
            }
            ScenarioSpec::Iso8608 {
                class,
                speed_kmh,
                length,
                seed,
                bumps,
            } => {
                let (class, speed_kmh, length, seed) = (*class, *speed_kmh, *length, *seed);
                let schedule = speed(speed_kmh)?;
                error::positive("scenario.length", length)?;
                let spec = iso_road(class, schedule, length);
                let lead_in = spec.lead_in;
                let end_x = lead_in + length;
                let mut road = spec.build(seed)?;
                let placed: Vec<Bump> = bumps
                    .iter()
                    .map(|b| Bump {
                        start: lead_in + b.start,
                        ..*b
                    })
                    .collect();
                road.add_bumps(&placed)?;
                let name = match bumps.len() {
                    0 => format!("iso8608-{class}-{speed_kmh}kmh"),
                    n => format!("iso8608-{class}-{speed_kmh}kmh-{n}bumps"),
                };
                Ok(Scenario {
                    name,
                    road: Arc::new(road),
                    start_x: START_X,
                    end_x,
                    duration: (end_x - START_X) / schedule.target
                        + schedule.target / schedule.acceleration
                        + 5.0,
                    measure_from_x: lead_in,
                    speed: schedule,
                })
            }
        }
    }
}
