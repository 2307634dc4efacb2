//! `tensiongym-server`: hosts batches of tensiongym environments for local
//! clients over iceoryx2 shared memory (see `protocol` for the services).

use std::process::ExitCode;

use clap::Parser;

use env_server::server;

/// Hosts batches of tensiongym environments over shared memory.
#[derive(Parser)]
#[command(version, about)]
struct Args {
    /// Service-name prefix, so several servers can run side by side.
    #[arg(long, default_value = "tensiongym")]
    name: String,
    /// Most envs in one batch.
    #[arg(long, default_value_t = 4096)]
    max_envs: usize,
    /// Clients the control service admits (one per env, vector env or
    /// process).
    #[arg(long, default_value_t = 16)]
    max_clients: usize,
    /// Busy-poll for the next request this many microseconds after
    /// answering one, before blocking (lower latency, one core kept busy
    /// while clients step).
    #[arg(long, default_value_t = 0)]
    spin_us: u64,
    /// Answer steps without stepping the physics (actions are still
    /// checked; replies repeat the last reset's values): for measuring the
    /// transport's own overhead. Not for training.
    #[arg(long)]
    transport_only: bool,
    /// Shut down when the process with this id is gone (checked every
    /// second; Linux). The Python client passes its own.
    #[arg(long)]
    parent_pid: Option<u32>,
    /// Print the wire headers' type names, sizes and offsets as JSON and exit.
    #[arg(long)]
    describe_protocol: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.describe_protocol {
        println!("{:#}", env_server::protocol::describe());
        return ExitCode::SUCCESS;
    }
    let settings = server::Settings {
        name: args.name,
        max_envs: args.max_envs,
        max_clients: args.max_clients,
        spin: std::time::Duration::from_micros(args.spin_us),
        transport_only: args.transport_only,
        parent_pid: args.parent_pid,
    };
    match server::run(settings) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tensiongym-server: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
