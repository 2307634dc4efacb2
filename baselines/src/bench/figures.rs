//! The harness's figures, in the spirit of the paper's: from the series of
//! the first seed of each run. Labels are ASCII ("theta", "L - L0"): the
//! charts' bitmap font covers Latin-1 only.

use std::path::{Path, PathBuf};

use crate::plot::{Chart, Histogram, LineChart, Series as Line, write_png};

use super::{ControllerKind, JobResult, ScenarioKind, Series, Variant};
use env_core::env::observation::SPAN_NAMES;

const WIDTH: u32 = 1400;
const PANEL_HEIGHT: u32 = 420;

fn line(label: impl Into<String>, t: &[f64], y: &[f64], scale: f64) -> Line {
    Line {
        label: label.into(),
        points: t.iter().zip(y).map(|(&t, &y)| (t, scale * y)).collect(),
    }
}

fn chart(title: impl Into<String>, y_label: &str, series: Vec<Line>) -> Chart {
    Chart::Line(LineChart {
        title: title.into(),
        x_label: "t (s)".into(),
        y_label: y_label.into(),
        series,
    })
}

/// The nominal runs of `scenario` with series, one per controller.
fn runs(results: &[JobResult], scenario: ScenarioKind) -> Vec<(&JobResult, &Series)> {
    results
        .iter()
        .filter(|r| r.job.scenario == scenario && r.job.variant == Variant::Nominal)
        .filter_map(|r| r.series.as_ref().map(|s| (r, s)))
        .collect()
}

fn save(dir: &Path, name: &str, charts: &[Chart], columns: usize) -> anyhow::Result<PathBuf> {
    let path = dir.join(name);
    let rows = charts.len().div_ceil(columns) as u32;
    write_png(&path, charts, columns, WIDTH, PANEL_HEIGHT * rows)?;
    Ok(path)
}

/// Writes every figure the results have data for into `dir`; returns the
/// files written.
pub fn write_all(dir: &Path, results: &[JobResult]) -> anyhow::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let sides = ["left", "right"];
    let obstacles = runs(results, ScenarioKind::Obstacles);

    // Fig. 8: idler angle against θref, envelope PID on the obstacles.
    if let Some((_, s)) = obstacles
        .iter()
        .find(|(r, _)| r.job.controller == ControllerKind::EnvelopePid)
    {
        let charts: Vec<Chart> = (0..2)
            .map(|k| {
                chart(
                    format!(
                        "Envelope PID, obstacles, {}: idler angle theta and theta_ref (solved at each sample)",
                        sides[k]
                    ),
                    "angle (deg)",
                    vec![
                        line("theta", &s.time, &s.idler_angle[k], 180.0 / std::f64::consts::PI),
                        line("theta_ref", &s.time, &s.theta_ref[k], 180.0 / std::f64::consts::PI),
                    ],
                )
            })
            .collect();
        written.push(save(dir, "fig08_idler_vs_theta_ref.png", &charts, 1)?);
    }

    // Fig. 9: L − L0 for every controller, per scenario with series.
    let mut scenarios: Vec<ScenarioKind> = Vec::new();
    for r in results {
        if r.series.is_some() && !scenarios.contains(&r.job.scenario) {
            scenarios.push(r.job.scenario);
        }
    }
    let charts: Vec<Chart> = scenarios
        .iter()
        .map(|&sc| {
            let lines = runs(results, sc)
                .iter()
                .map(|(r, s)| line(r.job.controller.name(), &s.time, &s.envelope_error[0], 1e3))
                .collect();
            chart(format!("L - L0, left, {}", sc.name()), "L - L0 (mm)", lines)
        })
        .collect();
    if !charts.is_empty() {
        written.push(save(dir, "fig09_envelope_length.png", &charts, 1)?);
    }

    // Fig. 10: the envelope PID on the obstacles with changed hydraulics.
    let mut robustness: Vec<&JobResult> = results
        .iter()
        .filter(|r| {
            r.job.controller == ControllerKind::EnvelopePid
                && r.job.scenario == ScenarioKind::Obstacles
                && r.series.is_some()
        })
        .collect();
    // The nominal run last, so that it is drawn on top.
    robustness.sort_by_key(|r| r.job.variant == Variant::Nominal);
    if robustness.iter().any(|r| r.job.variant != Variant::Nominal) {
        let label = |r: &JobResult| match r.job.variant {
            Variant::Nominal => "nominal".to_string(),
            v => v.suffix().trim_start_matches('_').to_string(),
        };
        let envelope = robustness
            .iter()
            .filter_map(|r| {
                r.series
                    .as_ref()
                    .map(|s| line(label(r), &s.time, &s.envelope_error[0], 1e3))
            })
            .collect();
        let tracking = robustness
            .iter()
            .filter_map(|r| {
                r.series.as_ref().map(|s| {
                    let e: Vec<f64> = s.idler_angle[0]
                        .iter()
                        .zip(&s.theta_ref[0])
                        .map(|(a, b)| a - b)
                        .collect();
                    line(label(r), &s.time, &e, 180.0 / std::f64::consts::PI)
                })
            })
            .collect();
        let charts = [
            chart(
                "Envelope PID, obstacles, left: L - L0",
                "L - L0 (mm)",
                envelope,
            ),
            chart(
                "Envelope PID, obstacles, left: theta - theta_ref",
                "theta - theta_ref (deg)",
                tracking,
            ),
        ];
        written.push(save(dir, "fig10_robustness.png", &charts, 1)?);
    }

    // Fig. 13: the five upper-span tensions, one panel per controller.
    let charts: Vec<Chart> = obstacles
        .iter()
        .map(|(r, s)| {
            let lines = SPAN_NAMES
                .iter()
                .enumerate()
                .map(|(k, n)| line(*n, &s.time, &s.span_tensions[0][k], 1e-3))
                .collect();
            chart(
                format!("{}, obstacles, left: upper-span tensions", r.job.controller),
                "tension (kN)",
                lines,
            )
        })
        .collect();
    if !charts.is_empty() {
        written.push(save(dir, "fig13_span_tensions.png", &charts, 2)?);
    }

    // Fig. 14: ride.
    if !obstacles.is_empty() {
        let heave = obstacles
            .iter()
            .map(|(r, s)| line(r.job.controller.name(), &s.time, &s.heave, 1e3))
            .collect();
        let acc = obstacles
            .iter()
            .map(|(r, s)| {
                line(
                    r.job.controller.name(),
                    &s.time,
                    &s.vertical_acceleration,
                    1.0,
                )
            })
            .collect();
        let charts = [
            chart("Hull heave, obstacles", "heave (mm)", heave),
            chart(
                "Hull vertical acceleration, obstacles",
                "acceleration (m/s^2)",
                acc,
            ),
        ];
        written.push(save(dir, "fig14_ride.png", &charts, 1)?);
    }

    // Fig. 15: distributions of L − L0 on the class-D roads.
    let charts: Vec<Chart> = scenarios
        .iter()
        .filter(|sc| matches!(sc, ScenarioKind::ClassD(_)))
        .map(|&sc| {
            Chart::Histogram(Histogram {
                title: format!("L - L0, left, {}", sc.name()),
                x_label: "L - L0 (mm)".into(),
                groups: runs(results, sc)
                    .iter()
                    .map(|(r, s)| {
                        (
                            r.job.controller.name().to_string(),
                            s.envelope_error[0].iter().map(|e| 1e3 * e).collect(),
                        )
                    })
                    .collect(),
                bins: 40,
            })
        })
        .collect();
    if !charts.is_empty() {
        written.push(save(dir, "fig15_L_distributions.png", &charts, 2)?);
    }
    Ok(written)
}
