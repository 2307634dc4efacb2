//! The harness's tables: `metrics.json`, `metrics.csv`, and the headline
//! table printed at the end.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde_json::{Map, Value, json};

use super::JobResult;

/// A row of the tables: `controller`, `scenario`, `seed` (a number, or
/// "mean" for the aggregate over seeds), then the metrics.
#[derive(Debug, Clone)]
pub struct Row {
    pub controller: String,
    pub scenario: String,
    pub seed: String,
    /// Run bookkeeping and metrics, in column order.
    pub values: Vec<(String, f64)>,
}

impl Row {
    /// The value of `key`, if the row has it.
    pub fn get(&self, key: &str) -> Option<f64> {
        self.values.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }
}

/// One row per result.
pub fn rows(results: &[JobResult]) -> Vec<Row> {
    results
        .iter()
        .map(|r| {
            let mut values = vec![
                ("sim_seconds".to_string(), r.sim_seconds),
                ("wall_seconds".to_string(), r.wall_seconds),
                (
                    "non_finite".to_string(),
                    f64::from(u8::from(r.non_finite.is_some())),
                ),
            ];
            values.extend(r.metrics.iter().cloned());
            Row {
                controller: r.job.controller.name().into(),
                scenario: r.job.scenario_name(),
                seed: r.job.seed.to_string(),
                values,
            }
        })
        .collect()
}

/// The mean over seeds of every (controller, scenario), in first-seen
/// order; flags average to the fraction of seeds that raised them.
pub fn aggregates(rows: &[Row]) -> Vec<Row> {
    let mut groups: Vec<(String, String, Vec<&Row>)> = Vec::new();
    for row in rows {
        match groups
            .iter_mut()
            .find(|(c, s, _)| *c == row.controller && *s == row.scenario)
        {
            Some((_, _, members)) => members.push(row),
            None => groups.push((row.controller.clone(), row.scenario.clone(), vec![row])),
        }
    }
    groups
        .into_iter()
        .map(|(controller, scenario, members)| {
            let n = members.len() as f64;
            let mut values = vec![("seeds".to_string(), n)];
            values.extend(members[0].values.iter().map(|(key, _)| {
                let sum: f64 = members.iter().filter_map(|m| m.get(key)).sum();
                (key.clone(), sum / n)
            }));
            Row {
                controller,
                scenario,
                seed: "mean".into(),
                values,
            }
        })
        .collect()
}

fn to_json(row: &Row) -> Value {
    let mut map = Map::new();
    map.insert("controller".into(), json!(row.controller));
    map.insert("scenario".into(), json!(row.scenario));
    let seed = row
        .seed
        .parse::<u64>()
        .map_or_else(|_| json!(row.seed), |s| json!(s));
    map.insert("seed".into(), seed);
    for (k, v) in &row.values {
        // JSON has no NaN: an unmeasured metric is null.
        map.insert(
            k.clone(),
            if v.is_finite() { json!(v) } else { Value::Null },
        );
    }
    Value::Object(map)
}

/// Writes `metrics.json` (`rows`, `aggregates`, and `meta`) and
/// `metrics.csv` (rows, then aggregates with seed "mean") into `dir`.
pub fn write(dir: &Path, rows: &[Row], aggregates: &[Row], meta: Value) -> anyhow::Result<()> {
    let json = json!({
        "meta": meta,
        "rows": rows.iter().map(to_json).collect::<Vec<_>>(),
        "aggregates": aggregates.iter().map(to_json).collect::<Vec<_>>(),
    });
    let path = dir.join("metrics.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    // Aggregates have a `seeds` column that rows do not; rows leave it empty.
    let keys: Vec<&str> = rows
        .first()
        .map(|r| r.values.iter().map(|(k, _)| k.as_str()).collect())
        .unwrap_or_default();
    let mut csv = String::from("controller,scenario,seed,seeds");
    for k in &keys {
        csv.push(',');
        csv.push_str(k);
    }
    csv.push('\n');
    for row in rows.iter().chain(aggregates) {
        let seeds = row.get("seeds").map_or(String::new(), |n| n.to_string());
        write!(
            csv,
            "{},{},{},{seeds}",
            row.controller, row.scenario, row.seed
        )?;
        for k in &keys {
            match row.get(k) {
                Some(v) if v.is_finite() => write!(csv, ",{v}")?,
                _ => csv.push(','),
            }
        }
        csv.push('\n');
    }
    let path = dir.join("metrics.csv");
    std::fs::write(&path, csv).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// The largest of `row`'s values whose key starts with `prefix`.
fn max_of(row: &Row, prefix: &str) -> f64 {
    row.values
        .iter()
        .filter(|(k, _)| k.starts_with(prefix))
        .map(|(_, v)| *v)
        .fold(f64::NAN, f64::max)
}

/// The headline table over the aggregates, each a mean over seeds of the
/// per-run metric, worse side: RMS and max |L − L0| (mm), the peak
/// upper-span tension over the five spans (kN), the time with a road wheel
/// off the track (s), tooth disengagements, the fraction of seeds that
/// derailed, and the RMS vertical acceleration (m/s²).
pub fn headline(aggregates: &[Row]) -> String {
    let mut out = format!(
        "{:<20} {:<20} {:>10} {:>10} {:>10} {:>9} {:>7} {:>11} {:>9}\n",
        "controller",
        "scenario",
        "L_rms_mm",
        "L_max_mm",
        "T_peak_kN",
        "off_s",
        "teeth",
        "derail_frac",
        "acc_rms"
    );
    for row in aggregates {
        let _ = writeln!(
            out,
            "{:<20} {:<20} {:>10.2} {:>10.2} {:>10.1} {:>9.2} {:>7.1} {:>11.2} {:>9.3}",
            row.controller,
            row.scenario,
            1e3 * max_of(row, "L_err_rms_m_"),
            1e3 * max_of(row, "L_err_max_m_"),
            1e-3 * max_of(row, "span_tension_peak_N_"),
            max_of(row, "wheel_off_time_s_"),
            max_of(row, "tooth_disengagements_"),
            max_of(row, "derailed_"),
            row.get("vertical_accel_rms_m_s2").unwrap_or(f64::NAN),
        );
    }
    out
}
