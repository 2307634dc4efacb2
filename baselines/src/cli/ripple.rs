//! `tensiongym-sim ripple`: the fast tension dynamics at steady speed on
//! flat ground, sampled at the physics rate: the track's torque on each
//! sprocket, the sprocket's speed and the upper spans' tensions, with their
//! statistics and spectra (issue 18's measurements).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::Context;
use baselines::bench::ControllerKind;
use baselines::spectrum::{self, Spectrum, Stats};
use env_core::Side;
use env_core::scenario::ScenarioSpec;
use env_core::vehicle::SIDES;
use env_core::vehicle::Vehicle;
use env_core::vehicle::layout::HULL_PITCH;
use env_core::vehicle::measure::UPPER_SPANS;
use env_core::vehicle::params::ToothProfile;
use serde::Serialize;
use serde_json::json;

use super::InputContext;

#[derive(clap::Args)]
pub struct Args {
    /// Cruising speed (km/h), above 0 and at most 80.
    #[arg(long, default_value_t = 10.0)]
    speed_kmh: f64,
    /// Time to reach and settle at speed before measuring (s); the
    /// scenario accelerates at 2.5 m/s². 0 to 600.
    #[arg(long, default_value_t = 8.0)]
    warmup: f64,
    /// Measured time (s), above 0 and at most 600.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Physics steps per sample, 1 (every step) to 1000.
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Tensioner control: locked, envelope-pid, envelope-pid-paper, huh or link.
    #[arg(long, default_value = "locked")]
    tensioner: ControllerKind,
    /// Vehicle parameters (TOML); the reference vehicle if omitted. With
    /// `[drive] line = "compliant"` the engine sides' speeds are reported
    /// too.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Sprocket tooth profile, overriding the parameters'
    /// `contact.tooth_profile`: notch or arcs.
    #[arg(long)]
    tooth_profile: Option<Profile>,
    /// Write the samples here (CSV: t_s, then per side the torque,
    /// the sprocket speed and the upper spans' tensions).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write the spectra here (JSON: per side, the half-order frequency of shoe passing and, per signal, frequencies and PSD).
    #[arg(long)]
    spectra: Option<PathBuf>,
}

/// `--tooth-profile`.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Profile {
    Notch,
    Arcs,
}

/// One side's samples.
#[derive(Default)]
struct Series {
    /// The track's torque on the sprocket (N m).
    torque: Vec<f64>,
    /// The sprocket's speed relative to the hull, magnitude (rad/s).
    speed: Vec<f64>,
    /// Upper-span tensions, span 1 (sprocket side) … 5 (N).
    spans: [Vec<f64>; UPPER_SPANS],
    /// Pins engaged with the sprocket's teeth.
    engaged: Vec<f64>,
    /// With the compliant drive line: the engine side's speed relative to
    /// the hull, reflected to the sprocket, magnitude (rad/s).
    engine_speed: Vec<f64>,
    /// Pins the teeth push on (non-zero contact force).
    loaded: Vec<usize>,
    /// Pins riding on a tooth's tip.
    on_tips: Vec<usize>,
}

/// Welch segment: 16384 samples, 5.5 s at the default 1/3000 s step.
const SEGMENT: usize = 1 << 14;
/// Half-width of a spectral line when its share is summed, as a fraction
/// of the lines' spacing: the lines blur by the speed's own variation (a
/// few %), and a spectrum spread evenly would put 20 % of its variance
/// within them.
const LINE: f64 = 0.1;

#[derive(Serialize)]
struct SideSummary {
    side: &'static str,
    sprocket_torque_nm: Stats,
    /// Share of the samples with |torque| below 100 N m.
    torque_below_100nm: f64,
    /// Share of the samples with |torque| below 10 % of its mean magnitude.
    torque_below_tenth_of_mean: f64,
    sprocket_speed_rad_s: Stats,
    /// std / mean of the sprocket speed (%).
    sprocket_speed_std_percent: f64,
    engaged_pins_mean: f64,
    /// With the compliant drive line: the engine side's speed, reflected to
    /// the sprocket (rad/s), and its std / mean (%).
    #[serde(skip_serializing_if = "Option::is_none")]
    engine_speed_rad_s: Option<Stats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    engine_speed_std_percent: Option<f64>,
    /// Mean of the pins carrying load (non-zero contact force).
    loaded_pins_mean: f64,
    /// Share of the samples with k = 0, 1, 2, … loaded pins.
    loaded_pins_distribution: Vec<f64>,
    /// Share of the samples with some pin on a tooth's tip (disengaged).
    pins_on_tips_share: f64,
    torque_main_line_hz: f64,
    /// Share of the torque's variance at multiples of half the shoe-passing
    /// frequency, within ±10 % of half of it.
    torque_share_at_half_orders: f64,
    /// The same at the odd multiples only (rattle; the even ones are the
    /// whole orders of shoe passing, where chordal action shows too).
    torque_share_at_odd_half_orders: f64,
    upper_span_n: Vec<Stats>,
    upper_span_main_line_hz: Vec<f64>,
    upper_span_share_at_half_orders: Vec<f64>,
    upper_span_share_at_odd_half_orders: Vec<f64>,
}

fn summary(side: Side, s: &Series, rate: f64, half_order: f64) -> (SideSummary, serde_json::Value) {
    let torque = Stats::of(&s.torque);
    let speed = Stats::of(&s.speed);
    let engine = (!s.engine_speed.is_empty()).then(|| Stats::of(&s.engine_speed));
    let mean_magnitude = s.torque.iter().map(|t| t.abs()).sum::<f64>() / s.torque.len() as f64;
    let torque_psd = spectrum::welch(&s.torque, rate, SEGMENT);
    let span_psd: Vec<Spectrum> = s
        .spans
        .iter()
        .map(|x| spectrum::welch(x, rate, SEGMENT))
        .collect();
    let name = side_name(side);
    let spectra = json!({
        "side": name,
        "half_order_hz": half_order,
        "torque": &torque_psd,
        "upper_spans": &span_psd,
    });
    (
        SideSummary {
            side: name,
            sprocket_torque_nm: torque,
            torque_below_100nm: spectrum::fraction_below(&s.torque, 100.0),
            torque_below_tenth_of_mean: spectrum::fraction_below(&s.torque, 0.1 * mean_magnitude),
            sprocket_speed_rad_s: speed,
            sprocket_speed_std_percent: 100.0 * speed.std / speed.mean,
            engaged_pins_mean: s.engaged.iter().sum::<f64>() / s.engaged.len() as f64,
            engine_speed_rad_s: engine,
            engine_speed_std_percent: engine.map(|e| 100.0 * e.std / e.mean),
            loaded_pins_mean: s.loaded.iter().sum::<usize>() as f64 / s.loaded.len() as f64,
            loaded_pins_distribution: distribution(&s.loaded),
            pins_on_tips_share: s.on_tips.iter().filter(|k| **k > 0).count() as f64
                / s.on_tips.len() as f64,
            torque_main_line_hz: torque_psd.main_line(1.0),
            torque_share_at_half_orders: torque_psd
                .share_at_harmonics(half_order, LINE * half_order),
            torque_share_at_odd_half_orders: odd_half_orders(&torque_psd, half_order),
            upper_span_n: s.spans.iter().map(|x| Stats::of(x)).collect(),
            upper_span_main_line_hz: span_psd.iter().map(|p| p.main_line(1.0)).collect(),
            upper_span_share_at_half_orders: span_psd
                .iter()
                .map(|p| p.share_at_harmonics(half_order, LINE * half_order))
                .collect(),
            upper_span_share_at_odd_half_orders: span_psd
                .iter()
                .map(|p| odd_half_orders(p, half_order))
                .collect(),
        },
        spectra,
    )
}

/// Share of `counts` equal to 0, 1, … up to their largest.
fn distribution(counts: &[usize]) -> Vec<f64> {
    let top = counts.iter().copied().max().unwrap_or(0);
    let mut share = vec![0.0; top + 1];
    for &k in counts {
        share[k] += 1.0 / counts.len() as f64;
    }
    share
}

/// The share of `psd`'s variance at the odd multiples of `half_order`
/// (Hz), the rattle's signature: all its half orders less the whole orders
/// of shoe passing, where chordal (polygon) action shows too.
fn odd_half_orders(psd: &Spectrum, half_order: f64) -> f64 {
    psd.share_at_harmonics(half_order, LINE * half_order)
        - psd.share_at_harmonics(2.0 * half_order, LINE * half_order)
}

fn side_name(side: Side) -> &'static str {
    match side {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// A bad flag: exit code 2 with its value and why.
fn bad(flag: &str, value: String, why: &str) -> anyhow::Result<()> {
    Err(anyhow::Error::msg(format!("{flag} = {value}: {why}")))
        .input_context(|| "tensiongym-sim ripple".into())
}

fn check(args: &Args) -> anyhow::Result<()> {
    if !(args.warmup.is_finite() && (0.0..=600.0).contains(&args.warmup)) {
        return bad("--warmup", args.warmup.to_string(), "must be 0 … 600 s");
    }
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 600.0) {
        return bad(
            "--duration",
            args.duration.to_string(),
            "must be above 0 and at most 600 s",
        );
    }
    if !(1..=1000).contains(&args.every) {
        return bad(
            "--every",
            args.every.to_string(),
            "must be 1 … 1000 physics steps",
        );
    }
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    check(&args)?;
    let mut params = super::load_params(args.params.as_deref(), None)?;
    if let Some(profile) = args.tooth_profile {
        params.contact.tooth_profile = match profile {
            Profile::Notch => ToothProfile::Notch,
            Profile::Arcs => ToothProfile::Arcs,
        };
        params
            .validate()
            .input_context(|| "--tooth-profile".into())?;
    }
    let h = params.integration.step;
    let spec = ScenarioSpec::flat(args.speed_kmh, args.warmup + args.duration);
    let scenario = spec
        .build()
        .input_context(|| format!("--speed-kmh {}", args.speed_kmh))?;
    super::check_steps("tensiongym-sim ripple", scenario.duration, h)?;
    let vehicle = std::sync::Arc::new(Vehicle::new(params.clone()).context("invalid parameters")?);
    let mut controller = args.tensioner.build(&vehicle).map_err(anyhow::Error::msg)?;
    let mut run = env_core::vehicle::run::Run::start(vehicle.clone(), scenario)
        .context("cannot start the run")?;
    let layout = vehicle.layout();
    let nq = layout.nq();
    let warmup_steps = (args.warmup / h).round() as u64;
    let measured_steps = (args.duration / h).round() as u64;
    let mut series: [Series; 2] = Default::default();
    let mut times = Vec::new();
    for step in 0..warmup_steps + measured_steps {
        run.step_with(controller.as_mut())
            .context("the run failed")?;
        if step < warmup_steps || !(step - warmup_steps).is_multiple_of(args.every as u64) {
            continue;
        }
        let m = run.measure();
        let (y, probe) = (run.data().state(), run.data().probe());
        times.push(run.data().time());
        for ((s, side), (out, sm)) in SIDES
            .iter()
            .enumerate()
            .zip(series.iter_mut().zip(&m.sides))
        {
            out.torque.push(probe.sprocket_torque[s]);
            out.speed
                .push((y[nq + layout.sprocket(*side)] - y[nq + HULL_PITCH]).abs());
            out.engaged.push(probe.engaged_pins[s] as f64);
            if layout.compliant_drive {
                out.engine_speed.push(y[nq + layout.engine(*side)].abs());
            }
            out.loaded.push(probe.loaded_pins[s]);
            out.on_tips.push(probe.pins_on_tips[s]);
            for (k, t) in out.spans.iter_mut().zip(sm.span_tensions) {
                k.push(t);
            }
        }
    }
    let rate = 1.0 / (h * args.every as f64);
    let v = args.speed_kmh / 3.6;
    let pitch = params.track.pitch;
    // Shoe passing: v / pitch; rattle shows at its half orders.
    let half_order = v / (2.0 * pitch);
    let (sides, spectra): (Vec<_>, Vec<_>) = SIDES
        .iter()
        .zip(&series)
        .map(|(&side, s)| summary(side, s, rate, half_order))
        .unzip();
    if let Some(path) = &args.csv {
        write_csv(path, &times, &series)?;
    }
    if let Some(path) = &args.spectra {
        std::fs::write(path, serde_json::to_string(&spectra)?)
            .input_context(|| format!("--spectra {}: cannot write", path.display()))?;
    }
    let out = json!({
        "speed_kmh": args.speed_kmh,
        "tensioner": args.tensioner.name(),
        "tooth_profile": params.contact.tooth_profile,
        "warmup_s": args.warmup,
        "duration_s": args.duration,
        "sample_rate_hz": rate,
        "shoe_passing_hz": v / pitch,
        "samples": times.len(),
        "sides": sides,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn write_csv(path: &PathBuf, times: &[f64], series: &[Series; 2]) -> anyhow::Result<()> {
    let file =
        File::create(path).input_context(|| format!("--csv {}: cannot write", path.display()))?;
    let mut w = BufWriter::new(file);
    let mut header = vec!["t_s".to_string()];
    for side in SIDES {
        let s = side_name(side);
        header.extend([format!("torque_Nm_{s}"), format!("sprocket_rad_s_{s}")]);
        header.extend((1..=UPPER_SPANS).map(|k| format!("T{k}_N_{s}")));
    }
    writeln!(w, "{}", header.join(","))?;
    for (i, t) in times.iter().enumerate() {
        let mut row = vec![t.to_string()];
        for s in series {
            row.extend([s.torque[i].to_string(), s.speed[i].to_string()]);
            row.extend(s.spans.iter().map(|k| k[i].to_string()));
        }
        writeln!(w, "{}", row.join(","))?;
    }
    w.flush()?;
    Ok(())
}
