//! One bus master at a time, and a control socket nobody else can swap.
//!
//! Before anything is touched (bus, shared memory, socket), the daemon and `rtobd
//! calibrate` take exclusive `flock`s:
//! - one next to the control socket (`<socket>.lock`): one daemon per configuration;
//! - one per CAN interface (`/run/lock/rtobd-can-<iface>.lock`): one master per bus,
//!   whatever configuration or user started it.
//!
//! A `flock` is released by the kernel when its holder exits, however it exits, so a
//! crashed daemon never leaves a stale lock behind. The holder writes its PID into the
//! file, so a refused start names who holds the bus.
//!
//! The socket's directory is created by the daemon with its own owner and mode, or, if it
//! exists, must belong to the daemon's user (or root) and be writable by nobody else:
//! otherwise another local user could move the real socket aside and serve a fake one.
//! Every ancestor must likewise be writable only by its owner, or be sticky (`/tmp`).
//!
//! `flock(2)` and `fstat(2)` come from libc: `std` has no advisory locks, and the
//! well-kept crates (fs2, fd-lock) add nothing here but a dependency.

use std::ffi::CString;
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::{AsRawFd, FromRawFd};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Where the per-interface locks live (shared by every user; falls back to /tmp).
const INTERFACE_LOCK_DIRS: [&str; 2] = ["/run/lock", "/tmp"];

/// Held locks; dropping releases them.
#[derive(Debug)]
pub struct InstanceLock {
    _files: Vec<File>,
    pub paths: Vec<PathBuf>,
}

/// Why this instance may not start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InstanceError {
    #[error("{what} is held by PID {pid} (lock {path}): stop that process first")]
    Held {
        what: String,
        pid: String,
        path: String,
    },
    #[error("{path}: {why}")]
    Untrusted { path: String, why: String },
    #[error("{path}: {why}")]
    Io { path: String, why: String },
}

/// What a bus master (the daemon, calibration) must lock: this control socket and each
/// of these SocketCAN interfaces (none for simulated buses).
pub fn acquire(
    socket: &Path,
    can_interfaces: &[&str],
    group_id: Option<u32>,
) -> Result<InstanceLock, InstanceError> {
    let dir = socket.parent().unwrap_or(Path::new("/"));
    prepare_private_dir(dir, group_id)?;
    let name = socket
        .file_name()
        .map_or("control.sock".into(), |n| n.to_string_lossy().into_owned());
    let mut paths = vec![dir.join(format!("{name}.lock"))];
    let mut files = vec![lock_file(
        &paths[0],
        &format!("the control socket {}", socket.display()),
    )?];
    let lock_dir = INTERFACE_LOCK_DIRS
        .iter()
        .map(Path::new)
        .find(|d| d.is_dir())
        .unwrap_or(Path::new("/tmp"));
    for iface in can_interfaces {
        let path = lock_dir.join(format!("rtobd-can-{iface}.lock"));
        files.push(lock_file(&path, &format!("CAN interface {iface}"))?);
        paths.push(path);
    }
    Ok(InstanceLock {
        _files: files,
        paths,
    })
}

/// Take `path`'s exclusive lock without waiting, then write our PID into it.
fn lock_file(path: &Path, what: &str) -> Result<File, InstanceError> {
    let io = |e: std::io::Error| InstanceError::Io {
        path: path.display().to_string(),
        why: e.to_string(),
    };
    let mut file = open_lock(path).map_err(io)?;
    // SAFETY: a valid open descriptor.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        let mut pid = String::new();
        let _ = file.read_to_string(&mut pid);
        let pid = pid.trim();
        return Err(InstanceError::Held {
            what: what.to_owned(),
            pid: if pid.is_empty() {
                "?".into()
            } else {
                pid.into()
            },
            path: path.display().to_string(),
        });
    }
    if file.set_len(0).is_ok() {
        let _ = file.rewind();
        let _ = write!(file, "{}", std::process::id());
    }
    Ok(file)
}

/// Open an existing lock file (read-write if we may, else read-only: `flock` works on
/// either), or create it. Never `O_CREAT` on an existing file: in a sticky directory the
/// kernel refuses that for another user's file (`fs.protected_regular`).
fn open_lock(path: &Path) -> std::io::Result<File> {
    let c = CString::new(path.as_os_str().as_encoded_bytes())
        .map_err(|_| std::io::Error::other("NUL in path"))?;
    let flags = libc::O_CLOEXEC | libc::O_NOFOLLOW;
    for _ in 0..3 {
        for access in [libc::O_RDWR, libc::O_RDONLY] {
            // SAFETY: valid C string; the returned descriptor is owned by the File.
            let fd = unsafe { libc::open(c.as_ptr(), access | flags) };
            if fd >= 0 {
                return Ok(unsafe { File::from_raw_fd(fd) });
            }
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::ENOENT) {
                break;
            }
            if access == libc::O_RDONLY {
                return Err(e);
            }
        }
        // SAFETY: as above.
        let fd = unsafe {
            libc::open(
                c.as_ptr(),
                libc::O_RDWR | libc::O_CREAT | libc::O_EXCL | flags,
                0o644 as libc::c_uint,
            )
        };
        if fd >= 0 {
            return Ok(unsafe { File::from_raw_fd(fd) });
        }
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EEXIST) {
            return Err(e);
        }
    }
    Err(std::io::Error::other("the lock file keeps changing"))
}

/// Create `dir` (0700, or 0750 with group `group_id` so members reach the socket) or
/// check that the existing one is ours and writable by nobody else; its ancestors must be
/// writable only by their owners (root or us), or sticky.
///
/// An existing directory is left as it is (it may be /run itself, when the daemon runs as
/// root with its socket there); `host_checks` warns when its group or mode keeps
/// `command-group` out.
pub fn prepare_private_dir(dir: &Path, group_id: Option<u32>) -> Result<(), InstanceError> {
    if check_private_dir(dir)? {
        return Ok(());
    }
    let untrusted = |why: String| InstanceError::Untrusted {
        path: dir.display().to_string(),
        why,
    };
    let mode = if group_id.is_some() { 0o750 } else { 0o700 };
    create_dir_whole(dir, mode, group_id).map_err(untrusted)
}

/// Creates `dir` with exactly `mode` and group `group_id`, all at once: it is made under a
/// temporary name, given its group and mode, then renamed into place, so a reader waiting
/// for it never finds it half made (its group or mode not yet set reads as a refusal).
fn create_dir_whole(dir: &Path, mode: u32, group_id: Option<u32>) -> Result<(), String> {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let _ = std::fs::remove_dir(&tmp);
    std::fs::DirBuilder::new()
        .mode(0o700)
        .create(&tmp)
        .map_err(|e| format!("cannot create it: {e}"))?;
    let finish = || -> Result<(), String> {
        if let Some(g) = group_id {
            std::os::unix::fs::chown(&tmp, None, Some(g))
                .map_err(|e| format!("cannot give it to gid {g}: {e}"))?;
        }
        // Exactly what is meant, whatever the umask.
        std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(mode))
            .map_err(|e| e.to_string())?;
        // rename(2) onto an existing empty directory would replace it: refuse instead.
        if std::fs::symlink_metadata(dir).is_ok() {
            return Err("appeared while it was being created: start again".into());
        }
        std::fs::rename(&tmp, dir).map_err(|e| format!("cannot create it: {e}"))
    };
    finish().inspect_err(|_| {
        let _ = std::fs::remove_dir(&tmp);
    })
}

/// The shared-memory directory `dir` inside the control socket's directory, which is
/// made private first ([`prepare_private_dir`], with the same group): `dir` is 0700, or
/// 0770 with group `group_id` (readers create their own connection files in it). It is
/// the fence: iceoryx2's files inside are open to all, and only the daemon's user, the
/// group and root can enter; a 0750 socket directory around it is a second one.
pub fn prepare_ipc_dir(dir: &Path, group_id: Option<u32>) -> Result<(), InstanceError> {
    let untrusted = |why: String| InstanceError::Untrusted {
        path: dir.display().to_string(),
        why,
    };
    prepare_private_dir(dir.parent().unwrap_or(Path::new("/")), group_id)?;
    let mode = if group_id.is_some() { 0o770 } else { 0o700 };
    // SAFETY: plain getter.
    let me = unsafe { libc::geteuid() };
    match std::fs::symlink_metadata(dir) {
        Ok(m) if !m.is_dir() || m.uid() != me => {
            return Err(untrusted(format!(
                "exists but is not a directory of uid {me} (a {} of uid {}): remove it",
                if m.is_dir() {
                    "directory"
                } else {
                    "file or link"
                },
                m.uid()
            )))
        }
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return create_dir_whole(dir, mode, group_id).map_err(untrusted)
        }
        Err(e) => return Err(untrusted(e.to_string())),
    }
    // Our own directory from an earlier run: the group and mode of this one.
    if let Some(g) = group_id {
        std::os::unix::fs::chown(dir, None, Some(g))
            .map_err(|e| untrusted(format!("cannot give it to gid {g}: {e}")))?;
    }
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(mode))
        .map_err(|e| untrusted(e.to_string()))
}

/// [`prepare_private_dir`]'s checks without creating anything (`check-config`): Ok(true)
/// if `dir` exists and is trusted, Ok(false) if it does not exist yet.
pub fn check_private_dir(dir: &Path) -> Result<bool, InstanceError> {
    // SAFETY: plain getter.
    let me = unsafe { libc::geteuid() };
    let untrusted = |p: &Path, why: String| InstanceError::Untrusted {
        path: p.display().to_string(),
        why,
    };
    for a in dir.ancestors().skip(1) {
        let Ok(m) = std::fs::metadata(a) else {
            continue;
        };
        let shared_write = m.mode() & 0o022 != 0 && m.mode() & 0o1000 == 0;
        if (m.uid() != 0 && m.uid() != me) || shared_write {
            return Err(untrusted(
                a,
                format!(
                    "the control socket's parent directories must belong to root or uid {me} \
                     and be writable only by their owner (or sticky, as /tmp); this one is \
                     uid {} mode {:o}: put the socket elsewhere, e.g. $XDG_RUNTIME_DIR/rtobd/",
                    m.uid(),
                    m.mode() & 0o7777
                ),
            ));
        }
    }
    match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(untrusted(dir, e.to_string())),
        Ok(m) if !m.is_dir() => Err(untrusted(
            dir,
            "is not a directory (a symbolic link or file someone put there?): remove it or \
             choose another command-socket"
                .into(),
        )),
        Ok(m) if m.uid() != me && m.uid() != 0 => Err(untrusted(
            dir,
            format!(
                "belongs to uid {}, not to this daemon's uid {me}: another user could serve a \
                 fake control socket there; remove it or choose another command-socket",
                m.uid()
            ),
        )),
        Ok(m) if m.mode() & 0o022 != 0 => Err(untrusted(
            dir,
            format!(
                "is writable by group or others (mode {:o}): another user could replace the \
                 control socket; chmod go-w it or choose another command-socket",
                m.mode() & 0o7777
            ),
        )),
        Ok(_) => Ok(true),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rtobd-instance-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid_and_gets_it_after_release() {
        let dir = scratch("lock");
        let socket = dir.join("control.sock");
        let first = acquire(&socket, &[], None).unwrap();
        let mode = std::fs::metadata(&dir).unwrap().mode() & 0o7777;
        assert_eq!(mode, 0o700, "created private");
        // flock conflicts between open file descriptions, even in one process.
        let e = acquire(&socket, &[], None).unwrap_err();
        let InstanceError::Held { pid, what, .. } = &e else {
            panic!("{e}")
        };
        assert_eq!(pid, &std::process::id().to_string());
        assert!(what.contains("control.sock"), "{e}");
        drop(first);
        let again = acquire(&socket, &[], None).unwrap();
        assert_eq!(again.paths, [dir.join("control.sock.lock")]);
        drop(again);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_directory_others_can_write_or_a_symlink_is_refused() {
        let dir = scratch("dir");
        std::fs::create_dir(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = prepare_private_dir(&dir, None).unwrap_err();
        assert!(
            e.to_string()
                .contains("writable by group or others (mode 777)"),
            "{e}"
        );
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        prepare_private_dir(&dir, None).unwrap();
        let link = scratch("link");
        std::os::unix::fs::symlink(&dir, &link).unwrap();
        let e = prepare_private_dir(&link, None).unwrap_err();
        assert!(e.to_string().contains("is not a directory"), "{e}");
        // Inside a directory others may write (not sticky): refused, whoever owns the leaf.
        let inner = dir.join("sock");
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = prepare_private_dir(&inner, None).unwrap_err();
        assert!(e.to_string().contains("parent directories"), "{e}");
        std::fs::remove_file(&link).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
