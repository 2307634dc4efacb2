//! The server from outside: a client process (this test) over iceoryx2,
//! against an in-process batch of the same config, bit for bit.

use std::process::{Child, Command as Process, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use env_core::batch::{AutoresetMode, Batch};
use env_core::control::NoControllers;
use env_core::env::{EnvConfig, ResetOptions};
use env_server::protocol::{
    self, Command, ControlRequest, ControlResponse, PROTOCOL_VERSION, StepRequest, StepResponse,
};
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use serde_json::{Value, json};

struct Server(Child);

/// Where server `name` writes its log, for the failure messages.
fn log_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("{name}.log"))
}

/// Server `name`'s log so far.
fn server_log(name: &str) -> String {
    std::fs::read_to_string(log_path(name)).unwrap_or_default()
}

impl Server {
    fn start(name: &str) -> Self {
        let log = std::fs::File::create(log_path(name)).unwrap();
        Self(
            Process::new(env!("CARGO_BIN_EXE_tensiongym-server"))
                .args(["--name", name])
                .stderr(Stdio::from(log))
                .spawn()
                .expect("server starts"),
        )
    }

    /// SIGINT, then the exit status.
    fn interrupt(mut self) -> std::process::ExitStatus {
        Process::new("kill")
            .args(["-INT", &self.0.id().to_string()])
            .status()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = self.0.try_wait().unwrap() {
                return status;
            }
            assert!(Instant::now() < deadline, "the server ignored SIGINT");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

struct Connection {
    node: Node<ipc::Service>,
    control: Client<ipc::Service, [u8], ControlRequest, [u8], ControlResponse>,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    name: String,
}

fn service(name: String) -> ServiceName {
    ServiceName::new(&name).unwrap()
}

impl Connection {
    /// Opens the server's services, waiting up to 20 s for it to start.
    fn open(name: &str) -> Self {
        set_log_level_from_env_or(LogLevel::Error);
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        let control = loop {
            let opened = node
                .service_builder(&service(protocol::control_service(name)))
                .request_response::<[u8], [u8]>()
                .request_user_header::<ControlRequest>()
                .response_user_header::<ControlResponse>()
                .open();
            match opened {
                Ok(s) => break s,
                Err(e) => {
                    assert!(Instant::now() < deadline, "no server: {e:?}");
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        };
        let control = control
            .client_builder()
            .initial_max_slice_len(256 * 1024)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .unwrap();
        let event = |n: String| {
            node.service_builder(&service(n))
                .event()
                .open_or_create()
                .unwrap()
        };
        let notifier = event(protocol::request_event(name))
            .notifier_builder()
            .create()
            .unwrap();
        let listener = event(protocol::response_event(name))
            .listener_builder()
            .create()
            .unwrap();
        Self {
            node,
            control,
            notifier,
            listener,
            name: name.into(),
        }
    }

    /// A control call: (status, batch, reply).
    fn call(&self, command: u32, batch: u64, body: Value) -> (u32, u64, Value) {
        let bytes = serde_json::to_vec(&body).unwrap();
        let (status, batch, reply) = self.call_raw(command, batch, 0, &bytes);
        (status, batch, serde_json::from_slice(&reply).unwrap())
    }

    /// A control call with raw bytes both ways, on env `env`.
    fn call_raw(&self, command: u32, batch: u64, env: u32, bytes: &[u8]) -> (u32, u64, Vec<u8>) {
        let mut request = self.control.loan_slice_uninit(bytes.len()).unwrap();
        *request.user_header_mut() = ControlRequest {
            version: PROTOCOL_VERSION,
            command,
            batch,
            env,
            reserved: 0,
        };
        let pending = request.write_from_slice(bytes).send().unwrap();
        self.notifier.notify().unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if let Some(response) = pending.receive().unwrap() {
                let h = *response.user_header();
                return (h.status, h.batch, response.payload().to_vec());
            }
            assert!(
                Instant::now() < deadline,
                "no control response to command {command}; server log:\n{}",
                server_log(&self.name)
            );
            self.listener
                .timed_wait(|_| {}, Duration::from_millis(100))
                .unwrap();
        }
    }
}

/// A batch's step client.
struct Stepper<'a> {
    connection: &'a Connection,
    client: Client<ipc::Service, [f32], StepRequest, [u8], StepResponse>,
    batch: u64,
}

impl<'a> Stepper<'a> {
    fn open(connection: &'a Connection, batch: u64) -> Self {
        let client = connection
            .node
            .service_builder(&service(protocol::step_service(&connection.name, batch)))
            .request_response::<[f32], [u8]>()
            .request_user_header::<StepRequest>()
            .response_user_header::<StepResponse>()
            .open()
            .unwrap()
            .client_builder()
            .initial_max_slice_len(64)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .unwrap();
        Self {
            connection,
            client,
            batch,
        }
    }

    /// Steps; the response header and body.
    fn step(&self, actions: &[f32], seq: u64) -> (StepResponse, Vec<u8>) {
        let mut request = self.client.loan_slice_uninit(actions.len()).unwrap();
        *request.user_header_mut() = StepRequest {
            version: PROTOCOL_VERSION,
            reserved: 0,
            batch: self.batch,
            seq,
        };
        let pending = request.write_from_slice(actions).send().unwrap();
        self.connection.notifier.notify().unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if let Some(response) = pending.receive().unwrap() {
                return (*response.user_header(), response.payload().to_vec());
            }
            assert!(
                Instant::now() < deadline,
                "no step response to {seq}; server log:\n{}",
                server_log(&self.connection.name)
            );
            self.connection
                .listener
                .timed_wait(|_| {}, Duration::from_millis(100))
                .unwrap();
        }
    }
}

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn config() -> Value {
    json!({
        "action_mode": "valve",
        "scenario": {"kind": "flat", "speed_kmh": 20, "duration": 0.03},
    })
}

#[test]
fn a_client_steps_a_batch_bit_identically_to_an_in_process_one() {
    let name = format!("tensiongym-test-{}-a", std::process::id());
    let server = Server::start(&name);
    let c = Connection::open(&name);
    let (status, _, hello) = c.call(Command::Handshake as u32, 0, json!({}));
    assert_eq!((status, hello["protocol_version"].as_u64()), (0, Some(1)));

    let (status, batch, spec) = c.call(
        Command::Create as u32,
        0,
        json!({"config": config(), "num_envs": 2, "threads": 1, "autoreset": "same_step"}),
    );
    assert_eq!(status, 0, "{spec}");
    let n_obs = spec["observation"]["shape"][0].as_u64().unwrap() as usize;
    assert_eq!(spec["num_envs"], 2);
    assert_eq!(spec["autoreset"], "same_step");

    let mut local = Batch::new(
        EnvConfig::from_json(&config().to_string()).unwrap(),
        Arc::new(NoControllers),
        2,
        1,
        AutoresetMode::SameStep,
    )
    .unwrap();
    local
        .reset(Some(9), &ResetOptions::default(), None)
        .unwrap();
    let (status, _, reset) = c.call(Command::Reset as u32, batch, json!({"seed": 9}));
    assert_eq!(status, 0, "{reset}");
    let remote: Vec<f32> = serde_json::from_value(reset["observations"].clone()).unwrap();
    assert_eq!(remote, local.buffers().observations);

    let stepper = Stepper::open(&c, batch);
    for k in 0..4u64 {
        let actions = [0.1, -0.2, 0.3, 0.4];
        let (h, body) = stepper.step(&actions, k);
        local.step(&actions).unwrap();
        assert_eq!((h.status, h.seq, h.num_envs as usize), (0, k, 2));
        assert_eq!(h.observation_len as usize, n_obs);
        let section =
            |i: usize, len: usize| &body[h.offsets[i] as usize..h.offsets[i] as usize + len];
        let b = local.buffers();
        let obs = f32s(section(0, 4 * 2 * n_obs));
        assert!(
            obs.iter()
                .zip(&b.observations)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        assert_eq!(f64s(section(1, 16)), b.rewards);
        assert_eq!(section(3, 2), &b.truncated[..]);
        assert_eq!(section(7, 2), &b.final_mask[..]);
    }

    // A snapshot of env 1 restored later continues bit-identically.
    let (status, _, snapshot) = c.call_raw(Command::Snapshot as u32, batch, 1, &[]);
    assert_eq!(status, 0);
    let (_, after) = stepper.step(&[0.1, 0.1, 0.2, 0.2], 10);
    stepper.step(&[0.5, 0.5, 0.5, 0.5], 11);
    let (status, _, _) = c.call_raw(Command::Restore as u32, batch, 1, &snapshot);
    assert_eq!(status, 0);
    let (h, again) = stepper.step(&[0.1, 0.1, 0.2, 0.2], 12);
    let env1 = |body: &[u8]| {
        let at = h.offsets[0] as usize + 4 * n_obs;
        body[at..at + 4 * n_obs].to_vec()
    };
    assert_eq!(env1(&after), env1(&again));
    let (status, _, e) = c.call_raw(Command::Restore as u32, batch, 1, b"garbage");
    assert_eq!(status, 1);
    assert!(String::from_utf8_lossy(&e).contains("not an env snapshot"));
    let (status, _, e) = c.call_raw(Command::Snapshot as u32, batch, 5, &[]);
    assert_eq!(status, 1);
    assert!(String::from_utf8_lossy(&e).contains("env 5 is not in the batch of 2"));
    let size = serde_json::to_vec(&json!({"width": 64, "height": 48})).unwrap();
    let (status, _, image) = c.call_raw(Command::Render as u32, batch, 0, &size);
    assert_eq!((status, image.len()), (0, 64 * 48 * 3));

    // A config field set for future resets; fixed sections are refused.
    let (status, _, tree) = c.call(
        Command::SetConfig as u32,
        batch,
        json!({"field": "randomisation.hull_mass", "value": [0.9, 1.1]}),
    );
    assert_eq!(status, 0, "{tree}");
    assert_eq!(tree["randomisation"]["hull_mass"], json!([0.9, 1.1]));
    let (status, _, e) = c.call(
        Command::SetConfig as u32,
        batch,
        json!({"field": "action_mode", "value": "setpoint"}),
    );
    assert!(
        status == 1
            && e["error"]
                .as_str()
                .unwrap()
                .contains("`action_mode` cannot change"),
        "{e}"
    );
    let (status, _, e) = c.call(
        Command::SetConfig as u32,
        batch,
        json!({"field": "randomisation.hull_mass", "value": [1.5, 0.5]}),
    );
    assert!(
        status == 1 && e["error"].as_str().unwrap().contains("hull_mass[0] = 1.5"),
        "{e}"
    );
    let (status, _, e) = c.call(
        Command::SetConfig as u32,
        batch,
        json!({"field": "randomisation.nonsense", "value": 1}),
    );
    assert!(
        status == 1 && e["error"].as_str().unwrap().contains("no field"),
        "{e}"
    );

    // Bad input is refused with a message; nothing is lost.
    let (h, body) = stepper.step(&[0.0; 3], 9);
    assert_eq!(h.status, 1);
    assert!(String::from_utf8_lossy(&body).contains("actions have 3 values"));
    let (status, _, e) = c.call(99, 0, json!({}));
    assert_eq!(status, 1);
    assert!(e["error"].as_str().unwrap().contains("unknown command 99"));
    let (status, _, e) = c.call(Command::Reset as u32, 77, json!({}));
    assert!(status == 1 && e["error"].as_str().unwrap().contains("no batch 77"));
    let (status, _, e) = c.call(
        Command::Create as u32,
        0,
        json!({"config": {"control_period": -1}, "num_envs": 1}),
    );
    assert!(
        status == 1 && e["error"].as_str().unwrap().contains("control_period = -1"),
        "{e}"
    );
    let (status, _, _) = c.call(Command::Describe as u32, batch, json!({}));
    assert_eq!(status, 0);
    let (status, _, _) = c.call(Command::Close as u32, batch, json!({}));
    assert_eq!(status, 0);
    let (status, _, e) = c.call(Command::Describe as u32, batch, json!({}));
    assert!(status == 1 && e["error"].as_str().unwrap().contains("no batch"));
    drop(stepper);
    drop(c);
    assert!(
        server.interrupt().success(),
        "SIGINT shuts the server down cleanly"
    );
}

#[test]
fn a_second_server_with_the_same_name_is_refused() {
    let name = format!("tensiongym-test-{}-b", std::process::id());
    let first = Server::start(&name);
    let c = Connection::open(&name);
    let (status, _, _) = c.call(Command::Handshake as u32, 0, json!({}));
    assert_eq!(status, 0);
    let second = Process::new(env!("CARGO_BIN_EXE_tensiongym-server"))
        .args(["--name", &name])
        .output()
        .unwrap();
    assert!(!second.status.success());
    assert!(String::from_utf8_lossy(&second.stderr).contains("another server"));
    drop(c);
    assert!(first.interrupt().success());
}

#[test]
fn a_departed_clients_batches_are_freed_and_the_others_kept() {
    let name = format!("tensiongym-test-{}-c", std::process::id());
    let server = Server::start(&name);
    let staying = Connection::open(&name);
    let create = json!({"config": config(), "num_envs": 1});
    let (status, kept, _) = staying.call(Command::Create as u32, 0, create.clone());
    assert_eq!(status, 0);
    let leaving = Connection::open(&name);
    let (status, gone, _) = leaving.call(Command::Create as u32, 0, create);
    assert_eq!(status, 0);
    drop(leaving);
    // Freed at the next housekeeping tick (every second).
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let (status, _, e) = staying.call(Command::Describe as u32, gone, json!({}));
        if status == 1 {
            assert!(e["error"].as_str().unwrap().contains("no batch"));
            break;
        }
        assert!(
            Instant::now() < deadline,
            "batch {gone} outlived its client"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let (status, _, _) = staying.call(Command::Describe as u32, kept, json!({}));
    assert_eq!(status, 0, "the staying client's batch is kept");
    drop(staying);
    assert!(server.interrupt().success());
}
