//! Command-line pieces the tools (`rtobctl`, `rtob-log`) share.

use crate::ipc::IpcDir;
use std::path::PathBuf;

/// Which daemon a tool talks to: its control socket, whose directory also holds its
/// shared memory ([`IpcDir::beside_socket`]).
#[derive(Debug, Clone, clap::Args)]
pub struct DaemonSocket {
    /// The daemon's `[daemon] command-socket` (config/sim.toml uses
    /// /dev/shm/rtobd-sim/control.sock); its directory holds the shared memory.
    #[arg(
        long = "socket",
        value_name = "PATH",
        env = "RTOBD_SOCKET",
        default_value = crate::config::DEFAULT_COMMAND_SOCKET
    )]
    pub socket: PathBuf,
}

impl DaemonSocket {
    /// The daemon's shared-memory directory.
    pub fn ipc_dir(&self) -> IpcDir {
        IpcDir::beside_socket(&self.socket)
    }
}

impl Default for DaemonSocket {
    /// The default a command line without `--socket` (and without `RTOBD_SOCKET`) gets.
    fn default() -> Self {
        Self {
            socket: PathBuf::from(crate::config::DEFAULT_COMMAND_SOCKET),
        }
    }
}
