//! `tensiongym-sim road`: write a road profile as CSV.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{Context, bail};
use env_core::road::{self, Iso8608, ObstacleCourse, RoadClass};

#[derive(Clone, Copy, clap::ValueEnum)]
enum ProfileKind {
    /// ISO 8608 random road (harmonic superposition).
    Iso8608,
    /// The paper's obstacle course: 50 m run-up, four triangular bumps.
    Obstacles,
    /// Flat road.
    Flat,
}

#[derive(clap::Args)]
pub struct Args {
    /// Kind of profile.
    #[arg(long, value_enum, default_value = "iso8608")]
    profile: ProfileKind,
    /// ISO 8608 class, A (smoothest) to H.
    #[arg(long, default_value = "D")]
    class: RoadClass,
    /// Length of the profile (m); the obstacle course sets its own.
    #[arg(long)]
    length: Option<f64>,
    /// Sample spacing (m).
    #[arg(long, default_value_t = 0.05)]
    dx: f64,
    /// Random seed (ISO 8608).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Correlation of the right track's profile with the left's, in [0, 1].
    #[arg(long, default_value_t = 0.0)]
    correlation: f64,
    /// Output file.
    #[arg(long)]
    csv: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.dx.is_finite() && args.dx > 0.0) {
        bail!("--dx = {}: must be a positive number of metres", args.dx);
    }
    let road = match args.profile {
        ProfileKind::Iso8608 => Iso8608 {
            class: args.class,
            length: args.length.unwrap_or(Iso8608::default().length),
            dx: args.dx,
            correlation: args.correlation,
            ..Iso8608::default()
        }
        .build(args.seed),
        ProfileKind::Obstacles => {
            if args.length.is_some() {
                bail!(
                    "--length does not apply to --profile obstacles: the course sets its own \
                     (50 m run-up, 4 bumps, 30 m run-out)"
                );
            }
            ObstacleCourse {
                dx: args.dx,
                ..ObstacleCourse::default()
            }
            .build()
        }
        ProfileKind::Flat => road::flat(args.length.unwrap_or(100.0)),
    }
    .context("invalid road")?;

    // The file samples the road at --dx; for ISO 8608 and the obstacle course
    // that is the table's own grid, so the values are the table's.
    let length = road.length();
    let points = (length / args.dx + 1e-9).floor() as usize + 1;
    let file =
        File::create(&args.csv).with_context(|| format!("cannot write {}", args.csv.display()))?;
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
