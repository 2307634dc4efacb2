//! Reading a request out of shared memory that its client can write.
//!
//! A client owns the chunk its request sits in, header included, and may
//! rewrite any of it at any time, even while the server reads. So the
//! element count is read once and bounded by what the command allows before
//! anything else; the payload is then copied out in one go into memory of
//! the server's own, and only that copy is parsed. The copy goes through
//! `process_vm_readv` on the server's own address space, which reports an
//! unmapped byte as an error (EFAULT) instead of faulting: a count that
//! claims more than the client's segment holds is refused, never a crash.
//!
//! What iceoryx2 itself reads from shared memory (queue entries, chunk
//! offsets, the services' dynamic configs) is iceoryx2's to check; a client
//! that corrupts those can break its own connection, but a process that
//! can write another's shared memory can also attach a debugger to it, so
//! that is not a boundary this server can hold.

use std::fmt::Debug;

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::prelude::{IceoryxSend, ZeroCopySend};
use iceoryx2::service::header::payload_header::PayloadHeader;

use super::Ipc;

/// Copies the `[T]` payload of `request` into `out`, refusing a claimed
/// length above `max` elements or one that reaches outside mapped memory.
/// `T` must be valid for any bit pattern (`u8`, `f32`).
pub fn read_payload<T, H, P, R>(
    request: &ActiveRequest<Ipc, [T], H, P, R>,
    max: usize,
    out: &mut Vec<T>,
) -> Result<(), String>
where
    T: Debug + Copy + ZeroCopySend,
    H: Debug + ZeroCopySend,
    P: Debug + IceoryxSend + ?Sized,
    R: Debug + ZeroCopySend,
{
    // Read once: the client may change it after this line.
    let claimed = request.header().number_of_elements();
    if claimed > max as u64 {
        return Err(format!(
            "the request claims {claimed} elements; at most {max} are allowed here"
        ));
    }
    let count = claimed as usize;
    out.clear();
    if count == 0 {
        return Ok(());
    }
    out.reserve_exact(count);
    // Only the pointer is taken: iceoryx2 places the payload from the
    // chunk's layout, not from anything the client wrote. The slice length
    // it pairs it with is the client's claim, and is not used.
    let source = request.payload().as_ptr();
    let bytes = count * size_of::<T>();
    copy_from_own_memory(source.cast(), out.as_mut_ptr().cast(), bytes)?;
    // SAFETY: `bytes` bytes were written, and any bit pattern is a valid T.
    unsafe { out.set_len(count) };
    Ok(())
}

/// Copies `len` bytes from `source` to `target` (which has room for them),
/// failing instead of faulting where `source` is not mapped.
#[cfg(target_os = "linux")]
fn copy_from_own_memory(source: *const u8, target: *mut u8, len: usize) -> Result<(), String> {
    let local = libc::iovec {
        iov_base: target.cast(),
        iov_len: len,
    };
    let remote = libc::iovec {
        iov_base: source as *mut libc::c_void,
        iov_len: len,
    };
    // SAFETY: `local` is writable memory of `len` bytes that we own; the
    // kernel checks `remote` and reports what it cannot read.
    let copied = unsafe { libc::process_vm_readv(libc::getpid(), &local, 1, &remote, 1, 0) };
    if copied == len as isize {
        return Ok(());
    }
    let reason = if copied < 0 {
        std::io::Error::last_os_error().to_string()
    } else {
        format!("only {copied} bytes are readable")
    };
    Err(format!(
        "the request's payload of {len} bytes lies outside its shared memory ({reason})"
    ))
}

/// Elsewhere the copy is a plain one: the length was bounded, but a chunk
/// shorter than its claimed length is not detected.
#[cfg(not(target_os = "linux"))]
fn copy_from_own_memory(source: *const u8, target: *mut u8, len: usize) -> Result<(), String> {
    // SAFETY: bounded by the caller's limit; see the note above.
    unsafe { std::ptr::copy_nonoverlapping(source, target, len) };
    Ok(())
}
