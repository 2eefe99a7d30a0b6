//! Where one daemon's shared memory lives, and who may reach it.
//!
//! iceoryx2's standard `ipc::Service` puts its shared memory in `/dev/shm` and creates
//! every file for its creator alone (mode 0600): a logger running as another user than
//! the daemon gets `InternalError`, or, as root, connects and never receives a sample
//! (the daemon cannot open root's files). Its only alternative, the `dev_permissions`
//! feature, makes every file readable and writable by everyone, and `/dev/shm` cannot be
//! fenced.
//!
//! So rtobd defines its own service type, [`Fenced`]: the same iceoryx2 building blocks
//! as `ipc::Service`, but every resource (static and dynamic service configuration, data
//! segments, connections, event state and sockets, node records) is a file under one
//! root directory, an [`IpcDir`]. rtobd builds iceoryx2 with `dev_permissions`, so those
//! files are open to all, and the directory is the fence: the daemon creates it 0700, or
//! 0770 with its command group (`[daemon] command-group`), so members of that group read
//! (and could disturb) the telemetry and nobody else can enter. The directory sits beside
//! the control socket (`<command-socket's directory>/iceoryx2`): one address, the socket,
//! names a daemon for commands and for telemetry alike.
//!
//! The directory should be on a RAM file system (tmpfs: `/run`, `/dev/shm`,
//! `$XDG_RUNTIME_DIR`). On a disk, the kernel writes the shared pages back, and the first
//! write to a page after its writeback faults, which can stall the real-time thread on
//! the file system's journal ([`ram_backed`] lets the daemon say so).
//!
//! A reader outside the group is refused when it opens the directory, with a message
//! naming the directory, its owner, group and mode ([`IpcDir::check_readable`]).

use super::IpcError;
use iceoryx2::config::Config;
use iceoryx2::prelude::Path as IoxPath;
use iceoryx2::prelude::SemanticString;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::event::trigger::unix_datagram_socket::GenericUnixDatagramSocketTrigger;
use iceoryx2_cal::event::trigger::State;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// rtobd's iceoryx2 service type: `ipc::Service` with every resource file-backed under
/// the [`IpcDir`] (nothing in `/dev/shm`), see the module documentation.
#[derive(Debug, Clone)]
pub struct Fenced {}

type FileStorage<T> = dynamic_storage::file::Storage<T>;
type FileMemory<A> = shared_memory::file::Memory<A>;

impl iceoryx2::service::Service for Fenced {
    type StaticStorage = static_storage::file::Storage;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<
        T: core::fmt::Debug + Send + Sync + iceoryx2::prelude::ZeroCopySend + 'static,
    > = FileStorage<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<
        T: core::fmt::Debug + Send + Sync + iceoryx2::prelude::ZeroCopySend + 'static,
    > = FileStorage<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = FileMemory<PoolAllocator>;
    type ResizableSharedMemory =
        resizable_shared_memory::dynamic::DynamicMemory<PoolAllocator, FileMemory<PoolAllocator>>;
    type Connection = zero_copy_connection::file::Connection;
    type Event = GenericUnixDatagramSocketTrigger<
        RelocatableCountingBitSet,
        FileStorage<State<RelocatableCountingBitSet, ()>>,
    >;
    type Monitoring = monitoring::file_lock::FileLockMonitoring;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<
        T: Send + core::fmt::Debug + iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable,
    > = arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<
        KeyType: Send + Sync + core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
    > = FileStorage<KeyType>;
    type BlackboardPayload = FileMemory<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<Fenced> for Fenced {}

/// Longest directory path accepted: iceoryx2's event sockets inside it, named
/// `iox2_<id>.event` with a decimal u128 id (up to 39 digits), must fit a Unix socket
/// address (107 bytes and a NUL): 107 - 5 - 39 - 6 - 1 (the separating slash).
pub const MAX_IPC_DIR_BYTES: usize = 56;

/// The root directory of one daemon's iceoryx2 resources.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcDir(PathBuf);

impl IpcDir {
    /// The directory of the daemon whose control socket is `socket`:
    /// `<socket's directory>/iceoryx2`.
    pub fn beside_socket(socket: &Path) -> Self {
        let parent = socket.parent().unwrap_or_else(|| Path::new("."));
        Self(parent.join("iceoryx2"))
    }

    /// A directory given directly (tests, benchmarks).
    pub fn at(dir: impl Into<PathBuf>) -> Self {
        Self(dir.into())
    }

    pub fn path(&self) -> &Path {
        &self.0
    }

    /// Why this path cannot hold the resources (not absolute, not UTF-8, too long), or
    /// `None`. Pure: `check-config` runs it.
    pub fn invalid_reason(&self) -> Option<String> {
        let Some(s) = self.0.to_str() else {
            return Some(format!("{:?} is not valid UTF-8", self.0));
        };
        if !self.0.is_absolute() {
            return Some(format!("{s:?} is not an absolute path"));
        }
        if s.len() > MAX_IPC_DIR_BYTES {
            return Some(format!(
                "{s:?} is {} bytes, more than {MAX_IPC_DIR_BYTES}: iceoryx2's event sockets \
                 inside it would not fit a Unix socket address; choose a shorter \
                 command-socket path",
                s.len()
            ));
        }
        None
    }

    /// The iceoryx2 configuration that puts everything under this directory.
    pub(crate) fn config(&self) -> Result<Config, IpcError> {
        let bad = |reason: String| IpcError::Directory {
            dir: self.0.display().to_string(),
            reason,
        };
        if let Some(reason) = self.invalid_reason() {
            return Err(bad(reason));
        }
        let mut text = self.0.display().to_string();
        if !text.ends_with('/') {
            text.push('/');
        }
        let root = IoxPath::new(text.as_bytes()).map_err(|e| bad(format!("{e:?}")))?;
        let mut config = Config::default();
        config.global.set_root_path(&root);
        Ok(config)
    }

    /// For readers: fails with a message a user can act on when the directory does not
    /// exist (no daemon, or another socket: [`IpcError::NoDaemon`]), when this user may
    /// not enter it (not in the daemon's group: the message names the directory that
    /// refused, its owner, group and mode), or when it is not a daemon's: it must belong
    /// to root, this user or the `rtobd` user (whom `rtobctl` trusts too) and be writable
    /// by nobody else, so that a directory someone else put in its place (e.g. under
    /// /dev/shm before the daemon started) serves no forged telemetry.
    pub fn check_readable(&self) -> Result<(), IpcError> {
        use std::os::unix::ffi::OsStrExt;
        let fail = |reason: String| IpcError::Directory {
            dir: self.0.display().to_string(),
            reason,
        };
        // The outermost directory this user cannot pass, if any.
        let mut ancestors: Vec<&Path> = self.0.ancestors().collect();
        ancestors.reverse();
        for a in ancestors {
            let meta = match std::fs::metadata(a) {
                Ok(m) => m,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    return Err(IpcError::NoDaemon {
                        dir: self.0.display().to_string(),
                        socket_dir: self.0.parent().unwrap_or(&self.0).display().to_string(),
                    })
                }
                Err(e) => return Err(fail(format!("{}: {e}", a.display()))),
            };
            let c = std::ffi::CString::new(a.as_os_str().as_bytes()).unwrap_or_default();
            // The directory itself must be listable; its ancestors only passable.
            let need = if a == self.0 {
                libc::R_OK | libc::X_OK
            } else {
                libc::X_OK
            };
            // SAFETY: `c` is a NUL-terminated path.
            if unsafe { libc::access(c.as_ptr(), need) } != 0 {
                let gid = meta.gid();
                let group = crate::daemon::server::group_name(gid);
                return Err(fail(format!(
                    "cannot enter {} ({}): it belongs to uid {} group {} (mode {:o}); only \
                     the daemon's user and the members of its command group read its \
                     telemetry (`usermod -aG {} $USER`, then log in again)",
                    a.display(),
                    std::io::Error::last_os_error(),
                    meta.uid(),
                    group.clone().unwrap_or_else(|| format!("gid {gid}")),
                    meta.mode() & 0o7777,
                    group.unwrap_or_else(|| gid.to_string()),
                )));
            }
            if a == self.0 {
                let trusted = crate::daemon::server::trusted_daemon_uids();
                if !trusted.contains(&Some(meta.uid())) || meta.mode() & 0o002 != 0 {
                    return Err(fail(format!(
                        "belongs to uid {} with mode {:o}: not a daemon's (it must belong to \
                         root, you or the `rtobd` user and be writable by nobody else); \
                         someone may have put it there to serve forged telemetry",
                        meta.uid(),
                        meta.mode() & 0o7777
                    )));
                }
            }
        }
        Ok(())
    }
}

/// Whether `dir` (or its nearest existing ancestor) is on a RAM file system (tmpfs or
/// ramfs); `None` when that cannot be told.
pub fn ram_backed(dir: &Path) -> Option<bool> {
    const TMPFS_MAGIC: i64 = 0x0102_1994;
    const RAMFS_MAGIC: i64 = 0x8584_58f6;
    let existing = dir.ancestors().find(|a| a.exists())?;
    let c = std::ffi::CString::new(existing.as_os_str().as_encoded_bytes()).ok()?;
    // SAFETY: `c` is a valid NUL-terminated path, `st` a zeroed statfs the call fills.
    let mut st: libc::statfs = unsafe { core::mem::zeroed() };
    if unsafe { libc::statfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    let kind = st.f_type as i64;
    Some(kind == TMPFS_MAGIC || kind == RAMFS_MAGIC)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ipc::{EstimatePublisher, EstimateSample, EstimateSubscriber};

    #[test]
    fn the_directory_sits_beside_the_socket_and_must_be_absolute_and_short() {
        let d = IpcDir::beside_socket(Path::new("/run/rtobd/control.sock"));
        assert_eq!(d.path(), Path::new("/run/rtobd/iceoryx2"));
        assert_eq!(d.invalid_reason(), None);
        let rel = IpcDir::at("run/iceoryx2").invalid_reason().unwrap();
        assert!(rel.contains("not an absolute path"), "{rel}");
        let longest = format!("/run/{}/iceoryx2", "d".repeat(42));
        assert_eq!(longest.len(), MAX_IPC_DIR_BYTES);
        assert_eq!(IpcDir::at(&longest).invalid_reason(), None);
        let long = IpcDir::at(format!("/run/{}/iceoryx2", "d".repeat(43)));
        assert!(long.invalid_reason().unwrap().contains("57 bytes"));
        // The event socket of the longest directory fits sun_path (107 bytes + NUL).
        let socket = format!("{longest}/iox2_{}.event", u128::MAX);
        assert_eq!(socket.len(), 107);
    }

    #[test]
    fn a_missing_directory_is_no_daemon_and_the_reader_may_retry() {
        let d = IpcDir::beside_socket(Path::new("/nonexistent-rtobd/control.sock"));
        match EstimateSubscriber::new(&d, "x/estimate") {
            Err(IpcError::NoDaemon { dir, socket_dir }) => {
                assert_eq!(dir, "/nonexistent-rtobd/iceoryx2");
                assert_eq!(socket_dir, "/nonexistent-rtobd");
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("opened a directory that does not exist"),
        }
    }

    /// Everything iceoryx2 makes lives under the directory: nothing new in /dev/shm, and
    /// the files are open to all (dev_permissions) inside the private directory.
    #[test]
    fn every_resource_is_a_file_in_the_directory_and_none_in_dev_shm() {
        let iox_in_shm = || -> std::collections::BTreeSet<String> {
            std::fs::read_dir("/dev/shm")
                .map(|r| {
                    r.filter_map(|e| e.ok())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .filter(|n| n.starts_with("iox2_"))
                        .collect()
                })
                .unwrap_or_default()
        };
        let before = iox_in_shm();
        let dir = crate::testing::TestIpcDir::new();
        let mut p = EstimatePublisher::new(&dir, "domain/estimate").unwrap();
        let mut s = EstimateSubscriber::new(&dir, "domain/estimate").unwrap();
        assert_eq!(p.publish(&EstimateSample::default()), Ok(1));
        assert!(s.receive().is_some());
        assert_eq!(iox_in_shm(), before, "iceoryx2 files appeared in /dev/shm");
        let files: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .collect();
        assert!(
            files.len() >= 4,
            "data segments, connections, configs: {files:?}"
        );
        for f in &files {
            let mode = f.metadata().unwrap().mode() & 0o777;
            assert_eq!(mode, 0o666, "{:?}", f.path());
        }
        for sub in ["services", "nodes"] {
            let m = std::fs::metadata(dir.path().join(sub)).unwrap();
            assert!(m.is_dir(), "iceoryx2's {sub} directory is inside");
        }
        // The daemon's own preparation of such a directory: 0770 with a group, 0700 without.
        let made = dir.path().parent().unwrap().join("made").join("iceoryx2");
        crate::daemon::instance::prepare_ipc_dir(&made, None).unwrap();
        let m = std::fs::metadata(&made).unwrap();
        assert_eq!(m.mode() & 0o7777, 0o700);
        let parent = std::fs::metadata(made.parent().unwrap()).unwrap();
        assert_eq!(parent.mode() & 0o7777, 0o700);
    }
}
