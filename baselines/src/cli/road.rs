//! `tensiongym-sim road`: write a road profile as CSV.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::Context;
use env_core::VehicleParams;
use env_core::road::{self, Coherence, Iso8608, ObstacleCourse, RoadClass};

use super::scenario_args::CoherenceKind;
use super::{InputContext, bad};

#[derive(Clone, Copy, clap::ValueEnum)]
enum ProfileKind {
    /// ISO 8608 random road (harmonic superposition).
    Iso8608,
    /// The paper's obstacle course: 50 m run-up, four triangular bumps.
    Obstacles,
    /// Flat road.
    Flat,
}

/// Most rows a CSV may have: 100 km (the longest road) at the default
/// 0.05 m, about 100 MB.
const MAX_ROWS: f64 = 2e6;

#[derive(clap::Args)]
pub struct Args {
    /// Kind of profile.
    #[arg(long, value_enum, default_value = "iso8608")]
    profile: ProfileKind,
    /// ISO 8608 class, A (smoothest) to H.
    #[arg(long, default_value = "D")]
    class: RoadClass,
    /// Length of the profile (m), above 0 and at most 100000 (ISO 8608:
    /// 200, flat: 100 if omitted); the obstacle course sets its own.
    #[arg(long)]
    length: Option<f64>,
    /// Sample spacing (m), above 0; the file has at most 2e6 rows.
    #[arg(long, default_value_t = 0.05)]
    dx: f64,
    /// Random seed (ISO 8608).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Correlation of the right track's profile with the left's, in [0, 1].
    #[arg(long, default_value_t = 0.0)]
    correlation: f64,
    /// Coherence of the left and right tracks, wavenumber by wavenumber
    /// (ISO 8608); isotropic (the default) is over the reference vehicle's
    /// gauge and excludes --correlation, which needs independent.
    #[arg(long, value_enum, default_value = "isotropic")]
    coherence: CoherenceKind,
    /// Output file.
    #[arg(long)]
    csv: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.dx.is_finite() && args.dx > 0.0) {
        return Err(bad(format!(
            "--dx = {}: must be a positive number of metres",
            args.dx
        )));
    }
    if let Some(length) = args.length
        && !(length > 0.0 && length <= road::MAX_LENGTH)
    {
        return Err(bad(format!(
            "--length = {length}: must be above 0 and at most {} m",
            road::MAX_LENGTH
        )));
    }
    if !(0.0..=1.0).contains(&args.correlation) {
        return Err(bad(format!(
            "--correlation = {}: must be in [0, 1]",
            args.correlation
        )));
    }
    let coherence = match args.coherence {
        CoherenceKind::Independent => Coherence::Independent,
        CoherenceKind::Isotropic if args.correlation != 0.0 => {
            return Err(bad(format!(
                "--coherence isotropic --correlation {}: give one of them (the isotropic \
                 coherence, the default, sets the correlation at every wavenumber; add \
                 --coherence independent for a constant correlation)",
                args.correlation
            )));
        }
        CoherenceKind::Isotropic => Coherence::Isotropic {
            track_width: VehicleParams::default().hull.gauge,
        },
    };
    let course = ObstacleCourse {
        dx: args.dx,
        ..ObstacleCourse::default()
    };
    let length = match args.profile {
        ProfileKind::Iso8608 => args.length.unwrap_or(Iso8608::default().length),
        ProfileKind::Obstacles => {
            if args.length.is_some() {
                return Err(bad(
                    "--length does not apply to --profile obstacles: the course sets its own \
                     (50 m run-up, 4 bumps, 30 m run-out)",
                ));
            }
            course.length()
        }
        ProfileKind::Flat => args.length.unwrap_or(100.0),
    };
    let rows = (length / args.dx + 1e-9).floor() + 1.0;
    if rows > MAX_ROWS {
        return Err(bad(format!(
            "--dx = {}: {rows:.3e} rows over {length} m; at most {MAX_ROWS:.0e}",
            args.dx
        )));
    }
    let road = match args.profile {
        ProfileKind::Iso8608 => Iso8608 {
            class: args.class,
            length,
            dx: args.dx,
            correlation: args.correlation,
            coherence,
            ..Iso8608::default()
        }
        .build(args.seed),
        ProfileKind::Obstacles => course.build(),
        ProfileKind::Flat => road::flat(length),
    }
    .input_context(|| {
        format!(
            "--length {length} --dx {} --correlation {}: invalid road",
            args.dx, args.correlation
        )
    })?;

    // The file samples the road at --dx; for ISO 8608 and the obstacle course
    // that is the table's own grid, so the values are the table's.
    let points = (road.length() / args.dx + 1e-9).floor() as usize + 1;
    let file = File::create(&args.csv)
        .input_context(|| format!("--csv {}: cannot write", args.csv.display()))?;
    let mut out = BufWriter::new(file);
    let write_err = || format!("writing {}", args.csv.display());
    writeln!(out, "x,h_left,h_right").with_context(write_err)?;
    for i in 0..points {
        let x = i as f64 * args.dx;
        writeln!(out, "{x},{},{}", road.left.height(x), road.right.height(x))
            .with_context(write_err)?;
    }
    out.flush().with_context(write_err)?;
    Ok(())
}
