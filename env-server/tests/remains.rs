//! Clients SIGKILLed while they connect leave iceoryx2 files that its own
//! dead-node cleanup never removes (a node folder with only its
//! `node.details`, monitor files without a folder, service tags of a node
//! the services never registered): the server's housekeeping removes them,
//! and never anything of a live node.

mod common;

use std::collections::BTreeSet;
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use common::*;
use env_server::client::Connection;
use env_server::protocol::Command;
use rand::{RngExt, SeedableRng};
use serde_json::json;

/// Run by `clients_killed_while_connecting_leave_nothing` as a child
/// process: connects to the server named in `TENSIONGYM_TEST_SERVER` and
/// disconnects, over and over, until it is killed.
#[test]
#[ignore = "a child process of clients_killed_while_connecting_leave_nothing"]
fn child_that_connects_until_killed() {
    let Ok(name) = std::env::var("TENSIONGYM_TEST_SERVER") else {
        return;
    };
    loop {
        drop(Connection::open(&name, Duration::from_secs(20)));
    }
}

/// The entries of `listing` that belong to none of the `kept` entries.
fn extra(listing: &BTreeSet<String>, kept: &BTreeSet<String>) -> Vec<String> {
    listing.difference(kept).cloned().collect()
}

/// What iceoryx2 says of each node that has files in `paths`: its state in
/// `Node::list` (or "unlisted") and the process id its id carries.
fn node_states(sandbox: &Sandbox, paths: &[String]) -> Vec<String> {
    use iceoryx2::node::{NodeState, NodeView};
    use iceoryx2::prelude::*;
    let config = env_server::ipc_config::load(Some(&sandbox.config)).unwrap();
    let mut states = std::collections::BTreeMap::new();
    let _ = Node::<ipc::Service>::list(&config, |state| {
        let (id, what) = match &state {
            NodeState::Alive(v) => (v.id().value(), "alive"),
            NodeState::Dead(v) => (v.id().value(), "dead"),
            NodeState::Inaccessible(id) => (id.value(), "inaccessible"),
            NodeState::Undefined(id) => (id.value(), "undefined"),
        };
        states.insert(id.to_string(), what);
        CallbackProgression::Continue
    });
    let mut ids = BTreeSet::new();
    for path in paths {
        let Some(rest) = path.strip_prefix("nodes/") else {
            continue;
        };
        let first = rest.split('/').next().unwrap();
        let id = first
            .strip_prefix(&sandbox.prefix)
            .map_or(first, |f| f.split('.').next().unwrap());
        ids.insert(id.to_string());
    }
    ids.into_iter()
        .map(|id| {
            let pid = id.parse::<u128>().map_or(0, |v| (v >> 64) as u32);
            format!(
                "{id}: {}, pid {pid}",
                states.get(&id).copied().unwrap_or("unlisted")
            )
        })
        .collect()
}

/// `paths` with their modes (a half-made iceoryx2 file is mode 600, a
/// finished one 400).
fn with_modes(sandbox: &Sandbox, paths: &[String]) -> Vec<String> {
    use std::os::unix::fs::MetadataExt;
    paths
        .iter()
        .map(|p| {
            let full = match p.strip_prefix("shm/") {
                Some(name) => std::path::Path::new("/dev/shm").join(name),
                None => sandbox.root.join(p),
            };
            match std::fs::symlink_metadata(full) {
                Ok(m) => format!("{p} ({:o})", m.mode() & 0o7777),
                Err(_) => format!("{p} (gone)"),
            }
        })
        .collect()
}

/// How many kills: 20, or `TENSIONGYM_REMAINS_KILLS` (for measuring).
fn kills() -> usize {
    std::env::var("TENSIONGYM_REMAINS_KILLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20)
}

#[test]
fn clients_killed_while_connecting_leave_nothing() {
    let sandbox = Sandbox::new("k");
    let name = unique("remains");
    let server = sandbox.server(&name);
    let live = sandbox.connect(&name);
    let spec = create(&live, 1);
    let batch = id(&spec);
    live.call(Command::Reset, batch, &json!({"seed": 1}))
        .unwrap();
    let mut stepper = live.stepper(&spec).unwrap();
    stepper.step(&[0.0; 2]).unwrap();
    // What the server and the live client hold.
    std::thread::sleep(Duration::from_millis(200));
    let baseline = sandbox.listing();
    let live_node: Vec<String> = baseline
        .iter()
        .filter(|p| p.starts_with("nodes/"))
        .cloned()
        .collect();
    assert!(
        live_node.iter().any(|p| p.ends_with("node.details")),
        "{baseline:#?}"
    );

    let seed = rand::random::<u64>();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let started = Instant::now();
    for _ in 0..kills() {
        let mut child = Process::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "child_that_connects_until_killed",
                "--ignored",
                "--nocapture",
            ])
            .env("TENSIONGYM_TEST_SERVER", &name)
            .env(env_server::ipc_config::CONFIG_VARIABLE, &sandbox.config)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_micros(rng.random_range(0..50_000)));
        child.kill().unwrap(); // SIGKILL, wherever it is
        child.wait().unwrap();
        // The live client keeps working while the kills go on.
        stepper.step(&[0.0; 2]).unwrap();
        live.call(Command::Describe, batch, &json!({})).unwrap();
    }
    let killing = started.elapsed();
    let left = sandbox.listing();
    // A few housekeeping ticks (one a second), past the grace period.
    let deadline = Instant::now() + Duration::from_secs(8);
    let remains = loop {
        std::thread::sleep(Duration::from_millis(500));
        let remains = extra(&sandbox.listing(), &baseline);
        if remains.is_empty() || Instant::now() >= deadline {
            break remains;
        }
    };
    let listing = sandbox.listing();
    let log = server_log(&name);
    eprintln!(
        "{} kills in {killing:?} (seed {seed}); left right after: {:#?}",
        kills(),
        extra(&left, &baseline)
    );
    assert!(
        remains.is_empty(),
        "the killed clients left {} files after housekeeping: {:#?}\nnodes: {:#?}\nserver log:\n{log}",
        remains.len(),
        with_modes(&sandbox, &remains),
        node_states(&sandbox, &remains)
    );
    // The live client's node is untouched and it still works.
    for path in &live_node {
        assert!(listing.contains(path), "the live client lost {path}");
    }
    stepper.step(&[0.0; 2]).unwrap();
    live.call(Command::Describe, batch, &json!({})).unwrap();
    drop(stepper);
    drop(live);
    assert!(server.interrupt().success(), "{log}");
}
