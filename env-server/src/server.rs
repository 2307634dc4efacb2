//! The server loop: one iceoryx2 node, a control service, a step service
//! per batch, and a WaitSet that sleeps until a client's request event (or
//! the housekeeping tick) wakes it.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use baselines::factory::Controllers;
use env_core::batch::{AutoresetMode, Batch};
use env_core::env::{ACTION_LEN, EnvConfig, INFO_LEN, OBS_BOUND, ResetOptions, info_columns};
use env_core::metrics::metric_names;
use iceoryx2::identifiers::UniqueClientId;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use serde::Deserialize;
use serde_json::{Value, json};

use crate::protocol::{
    self, Command, ControlRequest, ControlResponse, PROTOCOL_VERSION, StepRequest, StepResponse,
};

/// Control replies that fit the control service's first segment (bytes).
const CONTROL_REPLY_BYTES: usize = 256 * 1024;

type ControlServer = Server<ipc::Service, [u8], ControlRequest, [u8], ControlResponse>;
type StepServer = Server<ipc::Service, [f32], StepRequest, [u8], StepResponse>;

/// Server settings.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Service-name prefix.
    pub name: String,
    /// Most envs in one batch.
    pub max_envs: usize,
    /// Clients the control service admits (each step service admits one,
    /// its batch's owner).
    pub max_clients: usize,
    /// How long to busy-poll for the next request after answering one
    /// before blocking on the request event (0: block at once).
    pub spin: Duration,
    /// Answer step requests without stepping the envs (actions are still
    /// checked; the sections repeat the last reset's): for measuring the
    /// transport's overhead alone.
    pub transport_only: bool,
    /// Shut down when this process is gone (checked every second): a
    /// private server of a client dies with it.
    pub parent_pid: Option<u32>,
}

/// How often dead clients are looked for and their batches freed.
const HOUSEKEEPING: Duration = Duration::from_secs(1);

/// How often a busy serving loop checks for SIGINT/SIGTERM.
const SIGNAL_CHECK: Duration = Duration::from_millis(10);

/// Whether process `pid` exists (Linux: its `/proc` entry; elsewhere
/// assumed alive).
fn process_alive(pid: u32) -> bool {
    !cfg!(target_os = "linux") || std::path::Path::new(&format!("/proc/{pid}")).exists()
}

/// A hosted batch and its step service.
struct Hosted {
    batch: Batch,
    server: StepServer,
    /// The control client that created it: when that client is gone (closed,
    /// or its process died and iceoryx2 cleaned up after it), so is the batch.
    owner: UniqueClientId,
    /// The step reply body, reused from step to step.
    body: Vec<u8>,
}

/// The body of a create request.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CreateBody {
    #[serde(default)]
    config: Value,
    num_envs: usize,
    #[serde(default)]
    threads: usize,
    #[serde(default)]
    autoreset: AutoresetMode,
}

/// The body of a reset request.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ResetBody {
    #[serde(default)]
    seed: Option<u64>,
    #[serde(default)]
    options: Option<ResetOptions>,
    #[serde(default)]
    mask: Option<Vec<bool>>,
}

/// A control reply body.
enum Reply {
    /// Sent as JSON.
    Json(Value),
    /// Sent as they are (snapshots, images).
    Bytes(Vec<u8>),
}

struct State {
    settings: Settings,
    batches: BTreeMap<u64, Hosted>,
    next_id: u64,
}

/// Serves until SIGINT or SIGTERM.
pub fn run(settings: Settings) -> anyhow::Result<()> {
    // iceoryx2 warns that no config file was found; say only what matters.
    set_log_level_from_env_or(LogLevel::Error);
    let node = NodeBuilder::new()
        .name(&"tensiongym-server".try_into()?)
        .create::<ipc::Service>()
        .context("cannot create the iceoryx2 node")?;
    let name = settings.name.clone();
    let service_name = |s: String| -> anyhow::Result<ServiceName> {
        ServiceName::new(&s).map_err(|e| anyhow!("invalid service name {s:?}: {e:?}"))
    };
    // The events first: a client that finds the control service must find
    // the request listener too, or its first notification is lost.
    // Every client has a notifier, a listener and a node; the server one of
    // each, and a spare for tools.
    let ports = settings.max_clients + 2;
    let requests = node
        .service_builder(&service_name(protocol::request_event(&name))?)
        .event()
        .max_notifiers(ports)
        .max_listeners(2)
        .max_nodes(ports)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the request event: {e:?}"))?;
    let listener = requests
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("cannot listen for requests: {e:?}"))?;
    let responses = node
        .service_builder(&service_name(protocol::response_event(&name))?)
        .event()
        .max_notifiers(2)
        .max_listeners(ports)
        .max_nodes(ports)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the response event: {e:?}"))?;
    let notifier = responses
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("cannot notify responses: {e:?}"))?;
    let control = node
        .service_builder(&service_name(protocol::control_service(&name))?)
        .request_response::<[u8], [u8]>()
        .request_user_header::<ControlRequest>()
        .response_user_header::<ControlResponse>()
        .max_clients(settings.max_clients)
        .max_nodes(ports)
        .max_servers(1)
        .max_active_requests_per_client(1)
        .max_response_buffer_size(1)
        .max_borrowed_responses_per_pending_response(1)
        .max_loaned_requests(1)
        .create()
        .map_err(|e| {
            anyhow!("cannot serve {name:?} (is another server using that --name?): {e:?}")
        })?;
    let control_server = control
        .server_builder()
        // Replies up to 256 KiB (specs, resets of a few hundred envs,
        // snapshots) fit without growing the segment; larger ones (renders,
        // big resets) grow it. With one request in flight per client that is
        // 16 clients × 2 × 3 chunks × 256 KiB = 24 MiB of shared memory.
        .initial_max_slice_len(CONTROL_REPLY_BYTES)
        .max_loaned_responses_per_request(1)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| anyhow!("cannot create the control server: {e:?}"))?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("cannot create the wait set: {e:?}"))?;
    let request_guard = waitset
        .attach_notification(&listener)
        .map_err(|e| anyhow!("cannot wait for requests: {e:?}"))?;
    let tick = waitset
        .attach_interval(HOUSEKEEPING)
        .map_err(|e| anyhow!("cannot attach the housekeeping tick: {e:?}"))?;
    eprintln!("tensiongym-server: serving {name:?} (protocol {PROTOCOL_VERSION})");
    let mut state = State {
        settings,
        batches: BTreeMap::new(),
        next_id: 1,
    };
    let mut failure = None;
    let mut interrupted = false;
    let mut orphaned = false;
    let mut housekept = Instant::now();
    let housekeep = |state: &mut State| -> bool {
        node.try_cleanup_dead_nodes();
        let mut live = Vec::new();
        control.dynamic_config().list_clients(|client| {
            live.push(client.client_id);
            CallbackProgression::Continue
        });
        state.free_orphans(&live);
        state
            .settings
            .parent_pid
            .is_some_and(|pid| !process_alive(pid))
    };
    let result = waitset.wait_and_process(|id| {
        if id.has_event_from(&request_guard) {
            // Drain the notifications, or the wait set wakes at once again.
            let _ = listener.try_wait(|_| {});
            let spin = state.settings.spin;
            let mut answered = Instant::now();
            let mut last_signal_check = Instant::now();
            loop {
                match state.serve(&node, &control_server, &notifier) {
                    Ok(true) => answered = Instant::now(),
                    Ok(false) if answered.elapsed() >= spin => break,
                    Ok(false) => std::hint::spin_loop(),
                    Err(e) => {
                        failure = Some(e);
                        return CallbackProgression::Stop;
                    }
                }
                // A client stepping without pause keeps this loop going: look
                // after the others, and for SIGINT/SIGTERM, meanwhile.
                if housekept.elapsed() >= HOUSEKEEPING {
                    orphaned = housekeep(&mut state);
                    housekept = Instant::now();
                    if orphaned {
                        return CallbackProgression::Stop;
                    }
                }
                if last_signal_check.elapsed() >= SIGNAL_CHECK {
                    last_signal_check = Instant::now();
                    if node.wait(Duration::ZERO).is_err() {
                        interrupted = true;
                        return CallbackProgression::Stop;
                    }
                }
            }
            if !spin.is_zero() {
                // Drain, then look once more: a request that came after the
                // last pass has its notification drained here.
                let _ = listener.try_wait(|_| {});
                if let Err(e) = state.serve(&node, &control_server, &notifier) {
                    failure = Some(e);
                    return CallbackProgression::Stop;
                }
            }
        }
        if id.has_event_from(&tick) {
            orphaned = housekeep(&mut state);
            housekept = Instant::now();
            if orphaned {
                return CallbackProgression::Stop;
            }
            // A safety net: nothing waits longer than a tick, whatever
            // happened to its notification.
            if let Err(e) = state.serve(&node, &control_server, &notifier) {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    });
    if let Some(e) = failure {
        return Err(e);
    }
    if orphaned {
        eprintln!("tensiongym-server: the parent process is gone, shutting down");
        return Ok(());
    }
    if interrupted {
        eprintln!("tensiongym-server: interrupted, shutting down");
        return Ok(());
    }
    match result {
        Ok(WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest) => {
            eprintln!("tensiongym-server: interrupted, shutting down");
            Ok(())
        }
        Ok(_) => Ok(()),
        Err(e) => Err(anyhow!("waiting failed: {e:?}")),
    }
}

impl State {
    /// Answers every pending control and step request; whether there was
    /// any.
    fn serve(
        &mut self,
        node: &Node<ipc::Service>,
        control: &ControlServer,
        notifier: &Notifier<ipc::Service>,
    ) -> anyhow::Result<bool> {
        let mut answered = false;
        while let Some(request) = control
            .receive()
            .map_err(|e| anyhow!("control receive: {e:?}"))?
        {
            let header = *request.user_header();
            let origin = request.origin();
            let (status, batch, bytes) = match self.control(node, header, origin, request.payload())
            {
                Ok((batch, Reply::Json(body))) => (0, batch, serde_json::to_vec(&body)?),
                Ok((batch, Reply::Bytes(bytes))) => (0, batch, bytes),
                Err(message) => (
                    1,
                    header.batch,
                    serde_json::to_vec(&json!({ "error": message }))?,
                ),
            };
            // A reply that cannot go out (its client left, or shared memory
            // ran out) is that client's loss, not the server's: log it and
            // serve the others.
            let sent = request
                .loan_slice_uninit(bytes.len())
                .map_err(|e| format!("{e:?}"))
                .and_then(|mut response| {
                    *response.user_header_mut() = ControlResponse {
                        version: PROTOCOL_VERSION,
                        status,
                        batch,
                    };
                    response
                        .write_from_slice(&bytes)
                        .send()
                        .map_err(|e| format!("{e:?}"))
                });
            match sent {
                Ok(()) => answered = true,
                Err(e) => eprintln!("tensiongym-server: control reply not sent: {e}"),
            }
        }
        let transport_only = self.settings.transport_only;
        for (&id, hosted) in &mut self.batches {
            while let Some(request) = hosted
                .server
                .receive()
                .map_err(|e| anyhow!("step receive: {e:?}"))?
            {
                let header = *request.user_header();
                let (status, reply) =
                    match step(id, hosted, header, request.payload(), transport_only) {
                        Ok(reply) => (0, reply),
                        Err(message) => {
                            hosted.body = message.into_bytes();
                            (1, StepResponse::default())
                        }
                    };
                let reply = StepResponse {
                    version: PROTOCOL_VERSION,
                    status,
                    seq: header.seq,
                    ..reply
                };
                let body = &hosted.body;
                let sent = request
                    .loan_slice_uninit(body.len())
                    .map_err(|e| format!("{e:?}"))
                    .and_then(|mut response| {
                        *response.user_header_mut() = reply;
                        response
                            .write_from_slice(body)
                            .send()
                            .map_err(|e| format!("{e:?}"))
                    });
                match sent {
                    Ok(()) => answered = true,
                    Err(e) => eprintln!("tensiongym-server: batch {id}'s step reply not sent: {e}"),
                }
            }
        }
        if answered {
            notifier.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
        }
        Ok(answered)
    }

    /// One control request: the batch it concerns and the reply body, or
    /// the message of a refusal.
    fn control(
        &mut self,
        node: &Node<ipc::Service>,
        header: ControlRequest,
        origin: UniqueClientId,
        body: &[u8],
    ) -> Result<(u64, Reply), String> {
        if header.version != PROTOCOL_VERSION {
            return Err(format!(
                "protocol version {} is not this server's {PROTOCOL_VERSION}",
                header.version
            ));
        }
        let command = Command::from_u32(header.command)
            .ok_or_else(|| format!("unknown command {}", header.command))?;
        let parse = |what: &str| -> Result<Value, String> {
            if body.is_empty() {
                return Ok(json!({}));
            }
            serde_json::from_slice(body).map_err(|e| format!("{what}: the body is not JSON: {e}"))
        };
        let json = |batch: u64, value: Value| Ok((batch, Reply::Json(value)));
        match command {
            Command::Handshake => json(
                0,
                json!({
                    "protocol_version": PROTOCOL_VERSION,
                    "server_version": env!("CARGO_PKG_VERSION"),
                }),
            ),
            Command::Create => {
                let create: CreateBody =
                    serde_json::from_value(parse("create")?).map_err(|e| format!("create: {e}"))?;
                if create.num_envs == 0 || create.num_envs > self.settings.max_envs {
                    return Err(format!(
                        "create: num_envs = {} must be 1 … {}",
                        create.num_envs, self.settings.max_envs
                    ));
                }
                let config_text = if create.config.is_null() {
                    "{}".to_string()
                } else {
                    create.config.to_string()
                };
                let config = EnvConfig::from_json(&config_text)
                    .map_err(|e| format!("create: config: {e}"))?;
                let batch = Batch::new(
                    config,
                    Arc::new(Controllers::default()),
                    create.num_envs,
                    create.threads,
                    create.autoreset,
                )
                .map_err(|e| format!("create: {e}"))?;
                let id = self.next_id;
                let server = self
                    .step_server(node, id, &batch)
                    .map_err(|e| format!("create: {e}"))?;
                self.next_id += 1;
                let description = describe(id, &batch);
                self.batches.insert(
                    id,
                    Hosted {
                        batch,
                        server,
                        owner: origin,
                        body: Vec::new(),
                    },
                );
                json(id, description)
            }
            Command::Reset => {
                let hosted = self.hosted(header.batch)?;
                let reset: ResetBody =
                    serde_json::from_value(parse("reset")?).map_err(|e| format!("reset: {e}"))?;
                hosted
                    .batch
                    .reset(
                        reset.seed,
                        &reset.options.unwrap_or_default(),
                        reset.mask.as_deref(),
                    )
                    .map_err(|e| format!("reset: {e}"))?;
                let b = hosted.batch.buffers();
                // f64 values of the f32s, so that any JSON reader gets them exactly.
                let observations: Vec<f64> = b.observations.iter().map(|&x| f64::from(x)).collect();
                json(
                    header.batch,
                    json!({ "observations": observations, "infos": b.infos }),
                )
            }
            Command::Close => {
                self.batches
                    .remove(&header.batch)
                    .ok_or_else(|| format!("close: no batch {}", header.batch))?;
                json(header.batch, json!({}))
            }
            Command::Describe => {
                let hosted = self.hosted(header.batch)?;
                json(header.batch, describe(header.batch, &hosted.batch))
            }
            Command::Snapshot => {
                let env = self.env(header)?;
                let bytes = env.snapshot().map_err(|e| format!("snapshot: {e}"))?;
                Ok((header.batch, Reply::Bytes(bytes)))
            }
            Command::Restore => {
                let env = self.env(header)?;
                env.restore(body).map_err(|e| format!("restore: {e}"))?;
                json(header.batch, json!({}))
            }
            Command::SetConfig => {
                #[derive(Deserialize)]
                #[serde(deny_unknown_fields)]
                struct Set {
                    field: String,
                    value: Value,
                }
                let set: Set = serde_json::from_value(parse("set_config")?)
                    .map_err(|e| format!("set_config: {e}"))?;
                let hosted = self.hosted(header.batch)?;
                let current = hosted
                    .batch
                    .env(0)
                    .map(|env| env.config().clone())
                    .ok_or("set_config: the batch has no env")?;
                let mut tree = serde_json::to_value(&current).map_err(|e| e.to_string())?;
                let mut slot = &mut tree;
                for key in set.field.split('.') {
                    slot = slot.get_mut(key).ok_or_else(|| {
                        format!("set_config: no field `{}` in the config", set.field)
                    })?;
                }
                *slot = set.value;
                let config = EnvConfig::from_json(&tree.to_string())
                    .map_err(|e| format!("set_config: {e}"))?;
                hosted
                    .batch
                    .set_config(config)
                    .map_err(|e| format!("set_config: {e}"))?;
                json(header.batch, tree)
            }
            Command::Render => {
                #[derive(Deserialize)]
                #[serde(deny_unknown_fields)]
                struct Size {
                    width: u32,
                    height: u32,
                }
                let size: Size =
                    serde_json::from_value(parse("render")?).map_err(|e| format!("render: {e}"))?;
                let env = self.env(header)?;
                let image = env
                    .render(size.width, size.height)
                    .map_err(|e| format!("render: {e}"))?;
                Ok((header.batch, Reply::Bytes(image.data)))
            }
        }
    }

    /// Frees the batches whose creating client is not among `live`.
    fn free_orphans(&mut self, live: &[UniqueClientId]) {
        self.batches.retain(|id, hosted| {
            let alive = live.contains(&hosted.owner);
            if !alive {
                eprintln!("tensiongym-server: batch {id}'s client is gone; freed");
            }
            alive
        });
    }

    /// The env a request names.
    fn env(&mut self, header: ControlRequest) -> Result<&mut env_core::env::Env, String> {
        let hosted = self.hosted(header.batch)?;
        let n = hosted.batch.num_envs();
        hosted
            .batch
            .env_mut(header.env as usize)
            .ok_or_else(|| format!("env {} is not in the batch of {n}", header.env))
    }

    fn hosted(&mut self, id: u64) -> Result<&mut Hosted, String> {
        self.batches
            .get_mut(&id)
            .ok_or_else(|| format!("no batch {id}"))
    }

    /// The step service of batch `id`, sized for it.
    fn step_server(
        &self,
        node: &Node<ipc::Service>,
        id: u64,
        batch: &Batch,
    ) -> Result<StepServer, String> {
        let name = protocol::step_service(&self.settings.name, id);
        let service = node
            .service_builder(&ServiceName::new(&name).map_err(|e| format!("{e:?}"))?)
            .request_response::<[f32], [u8]>()
            .request_user_header::<StepRequest>()
            .response_user_header::<StepResponse>()
            // One stepping client per batch: its response segment then
            // holds 1 × 2 × 1 × 3 = 6 bodies (iceoryx2's sizing rule), 6 ×
            // 6.4 MB for 4096 envs, not the 384 of the defaults.
            .max_clients(1)
            .max_servers(1)
            .max_active_requests_per_client(1)
            .max_response_buffer_size(1)
            .max_loaned_requests(1)
            .max_borrowed_responses_per_pending_response(1)
            .open_or_create()
            .map_err(|e| format!("step service {name:?}: {e:?}"))?;
        let (_, bytes) = protocol::layout(
            batch.num_envs(),
            batch.observation_len(),
            INFO_LEN,
            metric_names().len(),
        );
        service
            .server_builder()
            .initial_max_slice_len(bytes)
            .max_loaned_responses_per_request(1)
            .create()
            .map_err(|e| format!("step server {name:?}: {e:?}"))
    }
}

/// Steps `hosted` with `actions` (or only checks them, `transport_only`)
/// and writes the reply body into `hosted.body`: the response header, or
/// the message of a refusal (nothing stepped).
fn step(
    id: u64,
    hosted: &mut Hosted,
    header: StepRequest,
    actions: &[f32],
    transport_only: bool,
) -> Result<StepResponse, String> {
    if header.version != PROTOCOL_VERSION {
        return Err(format!(
            "protocol version {} is not this server's {PROTOCOL_VERSION}",
            header.version
        ));
    }
    if header.batch != id {
        return Err(format!(
            "step request for batch {} on batch {id}'s service",
            header.batch
        ));
    }
    if transport_only {
        hosted.batch.check_actions(actions)
    } else {
        hosted.batch.step(actions)
    }
    .map_err(|e| e.to_string())?;
    let batch = &hosted.batch;
    let b = batch.buffers();
    let metrics_len = b.episode_metrics.len() / batch.num_envs();
    let (offsets, total) = protocol::layout(
        batch.num_envs(),
        batch.observation_len(),
        INFO_LEN,
        metrics_len,
    );
    let body = &mut hosted.body;
    body.clear();
    body.resize(total, 0);
    let [
        o_obs,
        o_rew,
        o_term,
        o_trunc,
        o_info,
        o_fobs,
        o_finfo,
        o_fmask,
        o_met,
        o_mmask,
    ] = offsets.map(|o| o as usize);
    put(&mut body[o_obs..], &b.observations);
    put(&mut body[o_rew..], &b.rewards);
    put(&mut body[o_term..], &b.terminated);
    put(&mut body[o_trunc..], &b.truncated);
    put(&mut body[o_info..], &b.infos);
    put(&mut body[o_fobs..], &b.final_observations);
    put(&mut body[o_finfo..], &b.final_infos);
    put(&mut body[o_fmask..], &b.final_mask);
    put(&mut body[o_met..], &b.episode_metrics);
    put(&mut body[o_mmask..], &b.metrics_mask);
    Ok(StepResponse {
        num_envs: batch.num_envs() as u32,
        observation_len: batch.observation_len() as u32,
        info_len: INFO_LEN as u32,
        metrics_len: metrics_len as u32,
        offsets,
        ..StepResponse::default()
    })
}

/// A number that goes into a step section as little-endian bytes.
trait Wire: Copy {
    const SIZE: usize;
    fn write(self, to: &mut [u8]);
}

impl Wire for f32 {
    const SIZE: usize = 4;
    fn write(self, to: &mut [u8]) {
        to.copy_from_slice(&self.to_le_bytes());
    }
}

impl Wire for f64 {
    const SIZE: usize = 8;
    fn write(self, to: &mut [u8]) {
        to.copy_from_slice(&self.to_le_bytes());
    }
}

impl Wire for u8 {
    const SIZE: usize = 1;
    fn write(self, to: &mut [u8]) {
        to[0] = self;
    }
}

/// Writes `values` at the start of `to`.
fn put<T: Wire>(to: &mut [u8], values: &[T]) {
    for (chunk, &value) in to.chunks_exact_mut(T::SIZE).zip(values) {
        value.write(chunk);
    }
}

/// What a client needs to build its spaces and read the step sections.
fn describe(id: u64, batch: &Batch) -> Value {
    // A batch has at least one env (Batch::new refuses zero).
    let Some(env) = batch.env(0) else {
        return json!({});
    };
    let features: Vec<Value> = env
        .features()
        .iter()
        .map(|f| json!({"name": f.name, "unit": f.unit, "offset": f.offset, "scale": f.scale, "description": f.description}))
        .collect();
    json!({
        "batch": id,
        "num_envs": batch.num_envs(),
        "autoreset": batch.autoreset(),
        "observation": {
            "shape": [batch.observation_len()],
            "dtype": "float32",
            "low": -OBS_BOUND,
            "high": OBS_BOUND,
            "features": features,
        },
        "action": {
            "shape": [ACTION_LEN],
            "dtype": "float32",
            "low": -1.0,
            "high": 1.0,
            "names": ["left", "right"],
            "mode": env.config().action_mode,
        },
        "info_columns": info_columns().into_iter().map(|(n, u)| json!({"name": n, "unit": u})).collect::<Vec<_>>(),
        "metric_names": metric_names(),
        "step_sections": protocol::SECTION_LAYOUT
            .iter()
            .map(|(name, dtype, length)| json!({"name": name, "dtype": dtype, "length": length}))
            .collect::<Vec<_>>(),
    })
}
