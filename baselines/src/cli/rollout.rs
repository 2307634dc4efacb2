//! `tensiongym-sim rollout`: step an in-process batch with given actions
//! and write what it returns, as raw little-endian bytes: the reference
//! that clients of `tensiongym-server` compare their results with.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, bail};
use baselines::factory::Controllers;
use env_core::batch::{AutoresetMode, Batch};
use env_core::env::{EnvConfig, ResetOptions};

#[derive(clap::Args)]
pub struct Args {
    /// The env config (the server's create config), a JSON file.
    #[arg(long)]
    config: PathBuf,
    /// Envs in the batch.
    #[arg(long)]
    num_envs: usize,
    /// Reset seed (env i draws from seed + i).
    #[arg(long)]
    seed: u64,
    /// next_step, same_step or disabled.
    #[arg(long, default_value = "next_step")]
    autoreset: String,
    /// The actions: raw little-endian f32, steps × num_envs × 2.
    #[arg(long)]
    actions: PathBuf,
    /// Output: the reset's observations (f32), then per step the
    /// observations (f32), rewards (f64), terminated and truncated (u8).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("cannot read {}", args.config.display()))?;
    let config =
        EnvConfig::from_json(&text).with_context(|| format!("in {}", args.config.display()))?;
    let autoreset: AutoresetMode = serde_json::from_value(serde_json::json!(args.autoreset))
        .with_context(|| format!("--autoreset = {:?}", args.autoreset))?;
    let bytes = std::fs::read(&args.actions)
        .with_context(|| format!("cannot read {}", args.actions.display()))?;
    let per_step = 4 * 2 * args.num_envs;
    if args.num_envs == 0 || bytes.is_empty() || bytes.len() % per_step != 0 {
        bail!(
            "{}: {} bytes is not a whole number of steps of {} envs × 2 f32",
            args.actions.display(),
            bytes.len(),
            args.num_envs
        );
    }
    let actions: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let mut batch = Batch::new(
        config,
        Arc::new(Controllers::default()),
        args.num_envs,
        1,
        autoreset,
    )?;
    batch.reset(Some(args.seed), &ResetOptions::default(), None)?;
    let mut out = Vec::new();
    let put_f32 = |out: &mut Vec<u8>, v: &[f32]| out.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    put_f32(&mut out, &batch.buffers().observations);
    for step in actions.chunks_exact(2 * args.num_envs) {
        batch.step(step)?;
        let b = batch.buffers();
        put_f32(&mut out, &b.observations);
        out.extend(b.rewards.iter().flat_map(|x| x.to_le_bytes()));
        out.extend(&b.terminated);
        out.extend(&b.truncated);
    }
    std::fs::File::create(&args.out)
        .and_then(|mut f| f.write_all(&out))
        .with_context(|| format!("cannot write {}", args.out.display()))
}
