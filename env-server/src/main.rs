//! `tensiongym-server`: will host batches of tensiongym environments over
//! iceoryx2 shared memory (issue 6). Until then it only reports that.

use clap::Parser;
use std::process::ExitCode;

/// Hosts batches of tensiongym environments over shared memory.
#[derive(Parser)]
#[command(version, about)]
struct Args {
    /// Service-name prefix, so several servers can run side by side.
    #[arg(long, default_value = "tensiongym")]
    name: String,
}

fn main() -> ExitCode {
    let args = Args::parse();
    eprintln!(
        "tensiongym-server {}: the shared-memory service is not built yet (issue 6); \
         nothing is served under {:?}",
        env!("CARGO_PKG_VERSION"),
        args.name
    );
    ExitCode::FAILURE
}
