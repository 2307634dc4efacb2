//! The gain search: a genetic algorithm over the envelope PID's (Kp, Ki,
//! Kd), after the paper's (section 3.2), on this vehicle.
//!
//! Objective, to minimise (documented in the README):
//!
//! J = Σ_scenarios [ RMS|L − L0| / 1 mm + w_u RMS(spool) / spool_max ]
//!     where a run that derails or becomes non-finite counts 1000 instead,
//!
//! with the RMS over both sides and the run's metrics window, on the
//! obstacle course, a class-D road at 20 km/h, and flat road at 0.1 km/h,
//! nearly parked (where only a loop that excites the vehicle by itself has
//! an error: searches without it, or with flat road at 20 km/h instead,
//! chose gains that rock the parked hull at about 1.3 Hz, growing). Genes are log10 of each
//! gain within [`Bounds`]; selection is by binary tournament, crossover is
//! BLX-0.5 per gene, mutation adds N(0, σ²) decades to each gene with
//! probability 1/3, and the best `elite` carry over unchanged. The same seed
//! gives the same gains: the RNG is ChaCha8 and the evaluations, though run
//! in parallel, are collected in population order.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::bench::{ControllerKind, Job, ScenarioKind, Settings, Variant};
use env_core::control::pid::PidGains;

/// log10 ranges of the genes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    pub kp: [f64; 2],
    pub ki: [f64; 2],
    pub kd: [f64; 2],
}

impl Default for Bounds {
    fn default() -> Self {
        // Around the crossover of the servo's plant, 2.7e3 rad/s per metre
        // of spool: Kp 1e-3 … 1e-1 m/rad spans 3 … 300 rad/s.
        Self {
            kp: [-3.0, -1.0],
            ki: [-3.0, 0.0],
            kd: [-7.0, -3.0],
        }
    }
}

/// Search settings.
#[derive(Debug, Clone, Serialize)]
pub struct TuneSettings {
    pub population: usize,
    pub generations: usize,
    pub elite: usize,
    /// Mutation step (decades).
    pub sigma: f64,
    /// Weight of the spool effort.
    pub effort_weight: f64,
    pub bounds: Bounds,
    pub seed: u64,
    /// Scenarios of the objective.
    #[serde(skip)]
    pub scenarios: Vec<ScenarioKind>,
}

impl Default for TuneSettings {
    fn default() -> Self {
        Self {
            population: 16,
            generations: 10,
            elite: 2,
            sigma: 0.15,
            effort_weight: 1.0,
            bounds: Bounds::default(),
            seed: 1,
            scenarios: vec![
                ScenarioKind::Obstacles,
                ScenarioKind::ClassD(20.0),
                ScenarioKind::Parked,
            ],
        }
    }
}

/// What the search found.
#[derive(Debug, Clone, Serialize)]
pub struct TuneResult {
    pub gains: PidGains,
    pub objective: f64,
    /// Best objective after each generation.
    pub history: Vec<f64>,
    pub evaluations: usize,
}

fn gains(genes: &[f64; 3]) -> PidGains {
    PidGains {
        kp: 10f64.powf(genes[0]),
        ki: 10f64.powf(genes[1]),
        kd: 10f64.powf(genes[2]),
    }
}

/// J for `gains` (see the module docs).
pub fn objective(gains: PidGains, settings: &TuneSettings, runs: &Settings) -> f64 {
    let spool_max = runs.params.hydraulics.spool_max;
    let mut total = 0.0;
    for &scenario in &settings.scenarios {
        let job = Job {
            controller: ControllerKind::EnvelopePid,
            scenario,
            variant: Variant::Nominal,
            seed: settings.seed,
            keep_series: false,
        };
        let Ok(result) = crate::bench::run_job_with(&job, runs, Some(gains)) else {
            total += 1000.0;
            continue;
        };
        let get = |key: &str| {
            result
                .metrics
                .iter()
                .find(|(k, _)| k == key)
                .map_or(f64::NAN, |(_, v)| *v)
        };
        let rms = |key: &str| {
            ((get(&format!("{key}_left")).powi(2) + get(&format!("{key}_right")).powi(2)) / 2.0)
                .sqrt()
        };
        let failed = result.non_finite.is_some()
            || get("derailed_left") > 0.0
            || get("derailed_right") > 0.0;
        let j = rms("L_err_rms_m") / 1e-3 + settings.effort_weight * rms("spool_rms_m") / spool_max;
        total += if failed || !j.is_finite() { 1000.0 } else { j };
    }
    total
}

/// Runs the search.
pub fn search(
    settings: &TuneSettings,
    runs: &Settings,
    progress: &(dyn Fn(usize, f64, PidGains) + Sync),
) -> TuneResult {
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let b = settings.bounds;
    let ranges = [b.kp, b.ki, b.kd];
    let clamp = |g: &mut [f64; 3]| {
        for (x, r) in g.iter_mut().zip(ranges) {
            *x = x.clamp(r[0], r[1]);
        }
    };
    let mut population: Vec<[f64; 3]> = (0..settings.population)
        .map(|_| ranges.map(|r| r[0] + (r[1] - r[0]) * rng.random::<f64>()))
        .collect();
    let evaluate = |pop: &[[f64; 3]]| -> Vec<f64> {
        pop.par_iter()
            .map(|g| objective(gains(g), settings, runs))
            .collect()
    };
    let mut scores = evaluate(&population);
    let mut evaluations = population.len();
    let mut history = Vec::new();
    for generation in 0..settings.generations {
        let mut order: Vec<usize> = (0..population.len()).collect();
        order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]));
        history.push(scores[order[0]]);
        progress(generation, scores[order[0]], gains(&population[order[0]]));
        if generation + 1 == settings.generations {
            break;
        }
        let mut next: Vec<[f64; 3]> = order
            .iter()
            .take(settings.elite)
            .map(|&i| population[i])
            .collect();
        let pick = |rng: &mut ChaCha8Rng| {
            let (a, b) = (
                rng.random_range(0..population.len()),
                rng.random_range(0..population.len()),
            );
            if scores[a] <= scores[b] {
                population[a]
            } else {
                population[b]
            }
        };
        while next.len() < settings.population {
            let (p, q) = (pick(&mut rng), pick(&mut rng));
            let mut child = [0.0; 3];
            for k in 0..3 {
                let (lo, hi) = (p[k].min(q[k]), p[k].max(q[k]));
                let spread = hi - lo;
                child[k] = lo - 0.5 * spread + 2.0 * spread * rng.random::<f64>();
                if rng.random::<f64>() < 1.0 / 3.0 {
                    // Box–Muller.
                    let (u1, u2) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
                    child[k] += settings.sigma
                        * (-2.0 * u1.ln()).sqrt()
                        * (std::f64::consts::TAU * u2).cos();
                }
            }
            clamp(&mut child);
            next.push(child);
        }
        let fresh = evaluate(&next[settings.elite..]);
        evaluations += fresh.len();
        let mut new_scores: Vec<f64> = order
            .iter()
            .take(settings.elite)
            .map(|&i| scores[i])
            .collect();
        new_scores.extend(fresh);
        population = next;
        scores = new_scores;
    }
    let best = (0..population.len())
        .min_by(|&a, &b| scores[a].total_cmp(&scores[b]))
        .unwrap_or(0);
    TuneResult {
        gains: gains(&population[best]),
        objective: scores[best],
        history,
        evaluations,
    }
}
