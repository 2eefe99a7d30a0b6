//! `librtobd_reader.so`: rtobd's estimate reader ([`rtobd::ipc::EstimateSubscriber`])
//! behind a C ABI, so that Python (ctypes, `examples/python/read_estimates.py`) and other
//! languages read the daemon's shared memory with the same code as `rtob-log`.
//!
//! iceoryx2's own Python bindings speak only its standard service type, whose files in
//! `/dev/shm` are private to their creator; rtobd's service type keeps every file in the
//! daemon's directory, where readers in its group are let in (`rtobd::ipc::domain`). A
//! reader through this library is one of the daemon's `rtobd::ipc::MAX_READERS`.
//!
//! ```c
//! int status; char error[512];
//! rtobd_reader *r = rtobd_reader_open("/run/rtobd/control.sock", "rtobd/estimate",
//!                                     &status, error, sizeof error);
//! // status: RTOBD_READER_OK, RTOBD_READER_NO_DAEMON (try again later), RTOBD_READER_ERROR
//! while (rtobd_reader_wait(r, 100) >= 0)
//!     while (rtobd_reader_receive(r, &sample, sizeof sample) == 1) { ... }
//! rtobd_reader_close(r);
//! ```
//!
//! A reader is single-threaded (iceoryx2's ports are): use it from the thread that
//! opened it.

use rtobd::ipc::{EstimateSample, EstimateSubscriber, IpcDir, IpcError, ESTIMATE_LAYOUT_VERSION};
use std::ffi::{c_char, c_int, CStr};
use std::time::Duration;

/// `rtobd_reader_open` succeeded.
pub const RTOBD_READER_OK: c_int = 0;
/// The daemon's shared-memory directory does not exist (yet): no daemon on that socket.
pub const RTOBD_READER_NO_DAEMON: c_int = 1;
/// Any other failure (refused: not in the daemon's group; another layout; no free
/// reader slot); the message says which.
pub const RTOBD_READER_ERROR: c_int = 2;

/// An open reader (opaque to C).
pub struct RtobdReader(EstimateSubscriber);

fn text(p: *const c_char) -> Option<String> {
    // SAFETY: the caller passes a NUL-terminated string or null (checked).
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// The socket path as the caller's bytes (paths need not be UTF-8).
fn path(p: *const c_char) -> Option<std::path::PathBuf> {
    use std::os::unix::ffi::OsStrExt;
    // SAFETY: as for `text`.
    (!p.is_null())
        .then(|| std::ffi::OsStr::from_bytes(unsafe { CStr::from_ptr(p) }.to_bytes()).into())
}

/// Copies `message` into `buf` (`len` bytes, NUL-terminated, truncated to fit on a
/// character boundary, so the caller can always decode it as UTF-8).
fn write_message(buf: *mut c_char, len: usize, message: &str) {
    if buf.is_null() || len == 0 {
        return;
    }
    let mut n = message.len().min(len - 1);
    while !message.is_char_boundary(n) {
        n -= 1;
    }
    // SAFETY: the caller gives `len` writable bytes at `buf`; we write n + 1 <= len.
    unsafe {
        std::ptr::copy_nonoverlapping(message.as_ptr(), buf.cast::<u8>(), n);
        *buf.add(n) = 0;
    }
}

/// Opens the estimate service `service` (null: `rtobd/estimate`) of the daemon whose
/// control socket is `socket` (its directory holds the shared memory). Returns the
/// reader, or null with `*status` and a message in `error` (`error_len` bytes).
///
/// # Safety
/// `socket` and `service` are NUL-terminated strings or null; `status` is null or
/// writable; `error` is null or `error_len` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn rtobd_reader_open(
    socket: *const c_char,
    service: *const c_char,
    status: *mut c_int,
    error: *mut c_char,
    error_len: usize,
) -> *mut RtobdReader {
    let set_status = |s: c_int| {
        if !status.is_null() {
            // SAFETY: checked non-null, writable per the contract.
            unsafe { *status = s };
        }
    };
    let Some(socket) = path(socket) else {
        set_status(RTOBD_READER_ERROR);
        write_message(error, error_len, "no socket path given");
        return std::ptr::null_mut();
    };
    let service = text(service).unwrap_or_else(|| rtobd::ipc::ESTIMATE_SERVICE.to_string());
    let dir = IpcDir::beside_socket(&socket);
    // A panic must not cross into the caller's language (it would abort its process).
    let opened = std::panic::catch_unwind(|| EstimateSubscriber::new(&dir, &service))
        .unwrap_or_else(|_| {
            Err(IpcError::Port {
                name: service.clone(),
                reason: "the reader panicked while opening".into(),
            })
        });
    match opened {
        Ok(s) => {
            set_status(RTOBD_READER_OK);
            Box::into_raw(Box::new(RtobdReader(s)))
        }
        Err(e) => {
            let code = if matches!(e, IpcError::NoDaemon { .. }) {
                RTOBD_READER_NO_DAEMON
            } else {
                RTOBD_READER_ERROR
            };
            set_status(code);
            write_message(error, error_len, &e.to_string());
            std::ptr::null_mut()
        }
    }
}

/// Blocks until the daemon signals a new sample or `timeout_ms` passes; 1 when samples
/// are queued, 0 when none, -1 for a null reader.
///
/// # Safety
/// `reader` is null or from [`rtobd_reader_open`] and not closed.
#[no_mangle]
pub unsafe extern "C" fn rtobd_reader_wait(reader: *mut RtobdReader, timeout_ms: u32) -> c_int {
    // SAFETY: per the contract.
    let Some(r) = (unsafe { reader.as_mut() }) else {
        return -1;
    };
    c_int::from(r.0.wait(Duration::from_millis(u64::from(timeout_ms))))
}

/// Copies the oldest queued sample to `out` (`out_size` must be
/// [`rtobd_estimate_sample_size`]): 1 when copied, 0 when none is queued, -1 for a null
/// reader or a wrong size.
///
/// # Safety
/// `reader` as for [`rtobd_reader_wait`]; `out` is null or `out_size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn rtobd_reader_receive(
    reader: *mut RtobdReader,
    out: *mut EstimateSample,
    out_size: usize,
) -> c_int {
    // SAFETY: per the contract.
    let Some(r) = (unsafe { reader.as_mut() }) else {
        return -1;
    };
    if out.is_null() || out_size != std::mem::size_of::<EstimateSample>() {
        return -1;
    }
    match r.0.receive() {
        Some(s) => {
            // SAFETY: `out` points to `out_size` = size_of::<EstimateSample>() writable
            // bytes; write_unaligned does not assume the caller's alignment.
            unsafe { out.write_unaligned(s) };
            1
        }
        None => 0,
    }
}

/// Closes the reader (null is ignored).
///
/// # Safety
/// `reader` is null or from [`rtobd_reader_open`], closed at most once.
#[no_mangle]
pub unsafe extern "C" fn rtobd_reader_close(reader: *mut RtobdReader) {
    if !reader.is_null() {
        // SAFETY: from Box::into_raw in rtobd_reader_open, closed once per the contract.
        drop(unsafe { Box::from_raw(reader) });
    }
}

/// `sizeof` of the sample this library copies out, to check a caller's structure.
#[no_mangle]
pub extern "C" fn rtobd_estimate_sample_size() -> usize {
    std::mem::size_of::<EstimateSample>()
}

/// The sample layout version this library reads.
#[no_mangle]
pub extern "C" fn rtobd_estimate_layout_version() -> u32 {
    ESTIMATE_LAYOUT_VERSION
}
