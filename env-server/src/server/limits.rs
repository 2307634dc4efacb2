//! What one request and one client may ask of the server. Each limit is
//! enforced before the work starts and refused with a message naming it;
//! the handshake reply lists them (see [`Limits::describe`]).

use serde_json::{Value, json};

/// Most bytes of a control request body (JSON, or a snapshot's bytes). A
/// reset mask of 65,536 envs is about 400 KB of JSON; a snapshot about
/// 40 KB.
pub const MAX_BODY_BYTES: usize = 1 << 20;

/// Most pixels on either side of a rendered image.
pub const MAX_RENDER_SIDE: u32 = 2048;

/// Most pixels of a rendered image (width × height): 2 Mpx (1920 × 1080
/// fits), a 6 MiB reply. Every control reply chunk grows to the largest
/// reply sent, so this also bounds the control service's shared memory.
pub const MAX_RENDER_PIXELS: u64 = 1 << 21;

/// Most memory the road tables of one client's envs may take (bytes):
/// each env holds its episode's road, two sides of 8-byte heights, up to
/// `EnvConfig::road_points` each. 4096 envs of the paper's 200 m class-D
/// roads take about 0.7 GiB.
pub const MAX_ROAD_BYTES_PER_CLIENT: f64 = 1024.0 * 1024.0 * 1024.0;

/// Most batches one client may hold at once.
pub const MAX_BATCHES_PER_CLIENT: usize = 16;

/// Longest error text a reply carries (bytes); a longer one is cut, saying
/// by how much, so that a refusal never echoes a huge input back.
pub const MAX_ERROR_BYTES: usize = 1024;

/// Most clients a server may admit (`--max-clients`): iceoryx2 sizes every
/// service's shared memory by it.
pub const MAX_CLIENTS: usize = 64;

/// The limits a server is started with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Clients the control service admits (`--max-clients`, 1 …
    /// [`MAX_CLIENTS`]).
    pub max_clients: usize,
    /// Most envs one client may hold over all its batches (`--max-envs`);
    /// a batch may have at most this many.
    pub max_envs: usize,
    /// Physics threads over all batches (`--max-threads`, default: the
    /// cores). A batch asks for `threads` and is refused when fewer are
    /// free; `threads = 0` takes all that are free, and one when none is.
    pub max_threads: usize,
}

impl Limits {
    /// The limits as JSON, for the handshake.
    pub fn describe(&self) -> Value {
        json!({
            "max_clients": self.max_clients,
            "max_envs_per_client": self.max_envs,
            "max_threads": self.max_threads,
            "max_batches_per_client": MAX_BATCHES_PER_CLIENT,
            "max_road_bytes_per_client": MAX_ROAD_BYTES_PER_CLIENT,
            "max_body_bytes": MAX_BODY_BYTES,
            "max_render_side": MAX_RENDER_SIDE,
            "max_render_pixels": MAX_RENDER_PIXELS,
            "max_error_bytes": MAX_ERROR_BYTES,
        })
    }
}

/// `message`, cut to [`MAX_ERROR_BYTES`] at a character boundary.
pub fn truncate_error(message: String) -> String {
    if message.len() <= MAX_ERROR_BYTES {
        return message;
    }
    let mut end = MAX_ERROR_BYTES;
    while !message.is_char_boundary(end) {
        end -= 1;
    }
    format!(
        "{}… ({} more bytes cut)",
        &message[..end],
        message.len() - end
    )
}

/// Checks a render size against the limits.
pub fn check_render_size(width: u32, height: u32) -> Result<(), String> {
    for (field, value) in [("width", width), ("height", height)] {
        if !(1..=MAX_RENDER_SIDE).contains(&value) {
            return Err(format!(
                "render: {field} = {value} px; it must be 1 … {MAX_RENDER_SIDE}"
            ));
        }
    }
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_RENDER_PIXELS {
        return Err(format!(
            "render: {width} × {height} = {pixels} px; at most {MAX_RENDER_PIXELS} px are allowed"
        ));
    }
    Ok(())
}
