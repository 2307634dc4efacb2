//! Which signals stop the server: SIGINT and SIGTERM, and no other.
//!
//! iceoryx2's own handling is switched off (it installs a handler for every
//! catchable signal, so SIGCONT, SIGURG, SIGWINCH or SIGCHLD interrupt its
//! waits, and its wait set reports every interruption as `Interrupt`). Here
//! SIGINT and SIGTERM only raise a flag; an interrupted wait checks it and
//! waits again when it is not raised, and a stop/continue (Ctrl-Z, `fg`, a
//! debugger attaching) is just another interruption. Worker threads block
//! every signal, so signals reach the serving thread.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Raised by SIGINT or SIGTERM.
#[derive(Clone)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// Installs the handlers.
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(signal, flag.clone())?;
        }
        Ok(Self(flag))
    }

    /// Whether a stop was asked for.
    pub fn raised(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Blocks every signal in the calling thread (and the threads it starts),
/// so that they are delivered to the serving thread instead.
pub fn block_in_this_thread() {
    // SIGSEGV and the like still kill the process: a synchronous fault is
    // delivered to the faulting thread whatever its mask.
    // SAFETY: a zeroed sigset_t is a valid argument to sigfillset, and the
    // mask change concerns this thread only.
    unsafe {
        let mut all: libc::sigset_t = std::mem::zeroed();
        libc::sigfillset(&mut all);
        libc::pthread_sigmask(libc::SIG_BLOCK, &all, std::ptr::null_mut());
    }
}
