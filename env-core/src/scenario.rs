//! Scenarios: a road, where the vehicle starts on it, the speed it is asked
//! to drive, and when the run ends. One type, [`ScenarioSpec`], says what
//! to drive both in an env's config (where its random parts are drawn at
//! every reset: an ISO 8608 road without a seed, the training mix) and in
//! a drawn episode ([`ScenarioSpec::sample`] makes it concrete; only a
//! concrete one [`ScenarioSpec::build`]s).
//!
//! Every scenario starts the vehicle at rest on flat road and asks it to
//! accelerate at a fixed rate to its cruising speed, then hold it:
//! - `flat`: flat road at a speed, for a duration;
//! - `obstacles`: the paper's obstacle course (section 4.1): the centre of
//!   mass starts 10 m into the 50 m run-up, the schedule reaches 30 km/h at
//!   2.5 m/s² (3.3 s, 14 m), so the front road wheel meets the first bump at
//!   about t = 6 s, and the run lasts 10 s, as the paper's; with a `variant`
//!   seed, one of a family of courses around it (bumps moved and resized,
//!   [`ObstacleCourse::variant_bumps`]), so that a peak over many variants
//!   is a statistic rather than one chaotic sample;
//! - `iso8608`: a class-D (or other) road of a given length at a speed, after
//!   a flat lead-in long enough to reach that speed, with a 5 m fade-in; it
//!   ends when the centre of mass leaves the rough section; its two tracks
//!   independent, or coherent by a published model ([`Coherence`]);
//! - `train`: the training mix, an ISO 8608 road of random class, speed and
//!   bumps ([`TrainMix`]), drawn afresh at every reset.

use std::sync::Arc;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{self, ParamError};
use crate::road::{self, Bump, Coherence, Iso8608, ObstacleCourse, Road, RoadClass};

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

/// A scenario: what an env's config asks every episode to drive, or what
/// one episode was drawn to drive. Its JSON is tagged by `kind`.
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
    /// The paper's obstacle course (section 4.1).
    Obstacles {
        /// Cruising speed (km/h). Paper: 30.
        speed_kmh: f64,
        /// Run length (s). Paper: 10.
        duration: f64,
        /// Variant seed: none (default) is the paper's course, a seed one of
        /// its variants ([`ObstacleCourse::variant_bumps`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        variant: Option<u64>,
        /// Draw a fresh variant seed at every reset (training on the
        /// family); `variant` must then be none.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        random_variant: bool,
    },
    /// An ISO 8608 random road.
    Iso8608 {
        /// Roughness class.
        class: RoadClass,
        /// Cruising speed (km/h).
        speed_kmh: f64,
        /// Length of the rough section (m). Paper: 200.
        length: f64,
        /// Road seed; none draws a fresh road from the env's RNG at every
        /// reset.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Bumps laid on the rough section, at most [`MAX_BUMPS`]; each
        /// `start` is measured from the start of the rough section (m).
        /// None by default.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        bumps: Vec<Bump>,
        /// Coherence of the left and right tracks; isotropic over the
        /// reference vehicle's gauge by default ([`Coherence::default`]).
        #[serde(default, skip_serializing_if = "Coherence::is_default")]
        coherence: Coherence,
    },
    /// The training mix: every episode a random class, speed and set of
    /// bumps.
    Train(TrainMix),
}

impl Default for ScenarioSpec {
    /// The training mix.
    fn default() -> Self {
        ScenarioSpec::Train(TrainMix::default())
    }
}

/// The randomised training mix: an ISO 8608 road of a class drawn from
/// `classes`, at a speed drawn uniformly from `speed_kmh`, with 0 …
/// `max_bumps` triangular bumps (height and base uniform in their ranges)
/// at uniform positions on the rough section, each 5 m clear of its ends;
/// bumps that overlap add up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainMix {
    /// Road classes, drawn with equal probability.
    pub classes: Vec<RoadClass>,
    /// Cruising-speed range (km/h).
    pub speed_kmh: [f64; 2],
    /// Length of the rough section (m).
    pub length: f64,
    /// Most bumps per road, at most [`MAX_BUMPS`].
    pub max_bumps: usize,
    /// Bump-height range (m).
    pub bump_height: [f64; 2],
    /// Bump-base range (m).
    pub bump_base: [f64; 2],
    /// Coherence of the left and right tracks of every road; isotropic by
    /// default ([`Coherence::default`]).
    pub coherence: Coherence,
}

impl Default for TrainMix {
    fn default() -> Self {
        Self {
            classes: vec![RoadClass::B, RoadClass::C, RoadClass::D, RoadClass::E],
            speed_kmh: [10.0, 40.0],
            length: 100.0,
            max_bumps: 3,
            bump_height: [0.05, 0.15],
            bump_base: [0.5, 1.5],
            coherence: Coherence::default(),
        }
    }
}

impl TrainMix {
    /// Checks every field (named `scenario.<field>`).
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.classes.is_empty() {
            return Err(error::out_of_range(
                "scenario.classes",
                0.0,
                "name at least one road class",
            ));
        }
        range("scenario.speed_kmh", self.speed_kmh, f64::MIN_POSITIVE)?;
        speed("scenario.speed_kmh[1]", self.speed_kmh[1])?;
        error::positive("scenario.length", self.length)?;
        if self.length < 20.0 {
            return Err(error::out_of_range(
                "scenario.length",
                self.length,
                format!(
                    "at least 20 m, so bumps up to {MAX_BUMP_BASE} m long fit 5 m clear of the ends"
                ),
            ));
        }
        if self.max_bumps > MAX_BUMPS {
            return Err(error::out_of_range(
                "scenario.max_bumps",
                self.max_bumps as f64,
                format!("at most {MAX_BUMPS}: each reset adds every bump to every road point"),
            ));
        }
        range("scenario.bump_height", self.bump_height, 0.0)?;
        range("scenario.bump_base", self.bump_base, f64::MIN_POSITIVE)?;
        if self.bump_base[1] > MAX_BUMP_BASE {
            return Err(error::out_of_range(
                "scenario.bump_base[1]",
                self.bump_base[1],
                format!("at most {MAX_BUMP_BASE} m"),
            ));
        }
        self.coherence.validate("scenario.coherence")
    }
}

/// Longest bump of the training mix (m).
pub const MAX_BUMP_BASE: f64 = 5.0;

/// Most bumps per road: every reset adds each bump to every point of the
/// road's table, so the work grows with their number.
pub const MAX_BUMPS: usize = 100;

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
fn iso_road(
    class: RoadClass,
    schedule: SpeedSchedule,
    length: f64,
    coherence: Coherence,
) -> Iso8608 {
    Iso8608 {
        class,
        coherence,
        length: length + 10.0,
        lead_in: (START_X + schedule.run_up() + 15.0).ceil(),
        fade_in: 5.0,
        ..Iso8608::default()
    }
}

/// Checks a range `[low, high]` of a scenario field: finite, ordered and
/// with its low end at least `min`.
pub(crate) fn range(field: &str, r: [f64; 2], min: f64) -> Result<(), ParamError> {
    for (i, v) in r.iter().enumerate() {
        error::finite(&format!("{field}[{i}]"), *v)?;
    }
    if r[0] > r[1] {
        return Err(error::out_of_range(
            &format!("{field}[0]"),
            r[0],
            format!("the range's low end must not exceed its high end {}", r[1]),
        ));
    }
    if r[0] < min {
        return Err(error::out_of_range(
            &format!("{field}[0]"),
            r[0],
            format!("must be at least {min}"),
        ));
    }
    Ok(())
}

/// Checks a cruising speed (km/h).
fn speed(field: &str, kmh: f64) -> Result<(), ParamError> {
    error::positive(field, kmh)?;
    if kmh > MAX_SPEED_KMH {
        return Err(error::out_of_range(
            field,
            kmh,
            format!(
                "at most {MAX_SPEED_KMH} km/h, beyond which this vehicle's model is not meant to go"
            ),
        ));
    }
    Ok(())
}

/// The speed schedule to `kmh`.
fn schedule(kmh: f64) -> SpeedSchedule {
    SpeedSchedule {
        target: kmh / 3.6,
        acceleration: ACCELERATION,
    }
}

impl ScenarioSpec {
    /// The most points of each side of the road table that
    /// [`ScenarioSpec::build`] makes of this scenario or of any draw of it
    /// (the road of the highest speed has the longest lead-in), known
    /// without building it: a server bounds the memory of a batch's roads
    /// by it. A float, as unvalidated fields may give any number.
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
                iso_road(class, schedule(speed_kmh), length, Coherence::Independent).table_points()
            }
            // The class does not change the table; the top speed does.
            ScenarioSpec::Train(mix) => iso_road(
                RoadClass::D,
                schedule(mix.speed_kmh[1]),
                mix.length,
                Coherence::Independent,
            )
            .table_points(),
        }
    }

    /// Whether an episode of this scenario is drawn at each reset (an ISO
    /// 8608 road without a seed, the training mix, obstacle variants drawn
    /// at random), not given.
    pub fn is_random(&self) -> bool {
        matches!(
            self,
            ScenarioSpec::Iso8608 { seed: None, .. }
                | ScenarioSpec::Train(_)
                | ScenarioSpec::Obstacles {
                    random_variant: true,
                    ..
                }
        )
    }

    /// The concrete scenario of one episode: the scenario itself, or with
    /// its random parts drawn from `rng` (a road seed; the training mix's
    /// class, speed and bumps, then its seed; an obstacle variant's seed). A concrete scenario draws
    /// nothing. [`ScenarioSpec::validate`] it first: a training mix with no
    /// class cannot be drawn from.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> ScenarioSpec {
        match self {
            &ScenarioSpec::Iso8608 {
                class,
                speed_kmh,
                length,
                seed: None,
                ref bumps,
                coherence,
            } => ScenarioSpec::Iso8608 {
                class,
                speed_kmh,
                length,
                seed: Some(rng.random()),
                bumps: bumps.clone(),
                coherence,
            },
            ScenarioSpec::Train(mix) => {
                let class = mix.classes[rng.random_range(0..mix.classes.len())];
                let mut uniform = |r: [f64; 2]| r[0] + (r[1] - r[0]) * rng.random::<f64>();
                let speed_kmh = uniform(mix.speed_kmh);
                let count =
                    (uniform([0.0, mix.max_bumps as f64 + 1.0]) as usize).min(mix.max_bumps);
                let bumps = (0..count)
                    .map(|_| {
                        let height = uniform(mix.bump_height);
                        let base = uniform(mix.bump_base);
                        // 5 m clear of the rough section's ends.
                        let start = uniform([5.0, mix.length - 5.0 - base]);
                        Bump {
                            start,
                            height,
                            base,
                        }
                    })
                    .collect();
                ScenarioSpec::Iso8608 {
                    class,
                    speed_kmh,
                    length: mix.length,
                    seed: Some(rng.random()),
                    bumps,
                    coherence: mix.coherence,
                }
            }
            &ScenarioSpec::Obstacles {
                speed_kmh,
                duration,
                random_variant: true,
                ..
            } => ScenarioSpec::Obstacles {
                speed_kmh,
                duration,
                variant: Some(rng.random()),
                random_variant: false,
            },
            concrete => concrete.clone(),
        }
    }

    /// Checks every field (named `scenario.<field>`).
    pub fn validate(&self) -> Result<(), ParamError> {
        match self {
            ScenarioSpec::Flat {
                speed_kmh,
                duration,
            }
            | ScenarioSpec::Obstacles {
                speed_kmh,
                duration,
                variant: None,
                ..
            }
            | ScenarioSpec::Obstacles {
                speed_kmh,
                duration,
                random_variant: false,
                ..
            } => {
                speed("scenario.speed_kmh", *speed_kmh)?;
                error::positive("scenario.duration", *duration)
            }
            ScenarioSpec::Obstacles {
                variant: Some(v), ..
            } => Err(error::out_of_range(
                "scenario.variant",
                *v as f64,
                "a fixed variant and random_variant = true exclude each other",
            )),
            ScenarioSpec::Iso8608 {
                speed_kmh,
                length,
                bumps,
                coherence,
                ..
            } => {
                coherence.validate("scenario.coherence")?;
                speed("scenario.speed_kmh", *speed_kmh)?;
                error::positive("scenario.length", *length)?;
                if bumps.len() > MAX_BUMPS {
                    return Err(error::out_of_range(
                        "scenario.bumps",
                        bumps.len() as f64,
                        format!(
                            "bumps; at most {MAX_BUMPS}: each reset adds every bump to every road point"
                        ),
                    ));
                }
                bumps.iter().try_for_each(Bump::validate)
            }
            ScenarioSpec::Train(mix) => mix.validate(),
        }
    }

    /// Flat road at `speed_kmh` (km/h) for `duration` (s).
    pub fn flat(speed_kmh: f64, duration: f64) -> Self {
        ScenarioSpec::Flat {
            speed_kmh,
            duration,
        }
    }

    /// The paper's obstacle course at `speed_kmh` (km/h) for `duration` (s).
    pub fn obstacle_course(speed_kmh: f64, duration: f64) -> Self {
        ScenarioSpec::Obstacles {
            speed_kmh,
            duration,
            variant: None,
            random_variant: false,
        }
    }

    /// The paper's obstacle scenario: 30 km/h for 10 s.
    pub fn obstacles() -> Self {
        ScenarioSpec::obstacle_course(30.0, 10.0)
    }

    /// The paper's random-road scenario at `speed_kmh`: 200 m of class D.
    pub fn class_d(speed_kmh: f64, seed: u64) -> Self {
        ScenarioSpec::Iso8608 {
            class: RoadClass::D,
            speed_kmh,
            length: 200.0,
            seed: Some(seed),
            bumps: Vec::new(),
            coherence: Coherence::default(),
        }
    }

    /// Checks the fields and builds the road of a concrete scenario (a
    /// random one is refused: [`ScenarioSpec::sample`] it first).
    pub fn build(&self) -> Result<Scenario, ParamError> {
        self.validate()?;
        match self {
            &ScenarioSpec::Flat {
                speed_kmh,
                duration,
            } => {
                let schedule = schedule(speed_kmh);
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
                variant,
                random_variant: false,
            } => {
                let schedule = schedule(speed_kmh);
                let course = ObstacleCourse::default();
                let (name, road) = match variant {
                    None => ("obstacles".into(), course.build()?),
                    Some(v) => (format!("obstacles-v{v}"), course.build_variant(v)?),
                };
                Ok(Scenario {
                    name,
                    road: Arc::new(road),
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
                seed: Some(seed),
                bumps,
                coherence,
            } => {
                let (class, speed_kmh, length, seed) = (*class, *speed_kmh, *length, *seed);
                let schedule = schedule(speed_kmh);
                let spec = iso_road(class, schedule, length, *coherence);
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
            ScenarioSpec::Iso8608 { seed: None, .. }
            | ScenarioSpec::Train(_)
            | ScenarioSpec::Obstacles {
                random_variant: true,
                ..
            } => Err(error::out_of_range(
                "scenario.seed",
                f64::NAN,
                "none: a scenario drawn at every reset (`train`, `iso8608` without a seed, \
                 obstacles with random_variant) is built only once drawn",
            )),
        }
    }
}
