//! `[daemon]`: the loop and its real-time thread.

use super::check::{int, name, real, real_or, Result};
use super::raw::{RawDaemon, StartMode};
use super::ConfigError;
use std::ops::Bound::Included;
use std::path::PathBuf;

/// Loop rates the cycle code and its filters are tested at, Hz. 250 and 500 Hz serve
/// slow buses and hosts (the vcan suite in a software-emulated VM runs at 250 Hz).
pub const ALLOWED_LOOP_RATES_HZ: [u32; 6] = [250, 500, 1000, 2000, 4000, 10000];
/// Largest CPU index a `cpu_set_t` holds (CPU_SETSIZE - 1).
pub const MAX_CPU_INDEX: i64 = 1023;

/// `[daemon]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct DaemonSettings {
    /// Control loop rate, Hz (one of [`ALLOWED_LOOP_RATES_HZ`]).
    pub loop_rate_hz: u32,
    /// SCHED_FIFO priority, 1..=99.
    pub realtime_priority: i32,
    /// CPUs the real-time thread may run on; empty = any.
    pub cpu_affinity: Vec<usize>,
    /// Refuse to run when SCHED_FIFO is refused (false: run anyway, with a warning).
    pub require_realtime: bool,
    pub mode_at_start: StartMode,
    /// Unix socket for commands.
    pub command_socket: PathBuf,
    /// Only members of this group may command (None: the socket's file mode decides).
    pub command_group: Option<String>,
    /// Fraction of the period the cycle waits for feedback before declaring it missing.
    pub receive_deadline_fraction: f64,
}

impl DaemonSettings {
    /// Loop period T, s.
    pub fn period_s(&self) -> f64 {
        1.0 / f64::from(self.loop_rate_hz)
    }

    /// Loop period, ns (exact: every allowed rate divides 1e9).
    pub fn period_ns(&self) -> u64 {
        1_000_000_000 / u64::from(self.loop_rate_hz)
    }

    /// Receive deadline after the start of a cycle, ns.
    pub fn receive_deadline_ns(&self) -> u64 {
        (self.period_ns() as f64 * self.receive_deadline_fraction).round() as u64
    }
}

/// Longest Unix socket path, bytes (`sun_path` is 108 with its NUL).
pub const MAX_SOCKET_PATH_BYTES: usize = 107;

/// `[daemon] command-socket` when the key is absent; also where `rtobctl`, `rtob-log` and
/// the Python reader look by default (its directory holds the shared memory).
pub const DEFAULT_COMMAND_SOCKET: &str = "/run/rtobd/control.sock";

pub fn daemon(raw: &RawDaemon) -> Result<DaemonSettings> {
    let p = |k: &str| format!("daemon.{k}");
    let loop_rate_hz = match raw.loop_rate_hz {
        None => 1000,
        Some(v) => ALLOWED_LOOP_RATES_HZ
            .iter()
            .copied()
            .find(|&r| i64::from(r) == v)
            .ok_or_else(|| {
                ConfigError::new(
                    p("loop-rate-hz"),
                    format!(
                        "{v} Hz is not an allowed loop rate; allowed: 250, 500, 1000, 2000, 4000 or 10000 Hz \
                         (the rates the filters and bus-load limits are checked at); pick the nearest"
                    ),
                )
            })?,
    };
    let realtime_priority = raw.realtime_priority.map_or(Ok(80), |v| {
        int(
            &p("realtime-priority"),
            v,
            1,
            99,
            "SCHED_FIFO priorities are 1..=99; 80 leaves room above for IRQ threads",
        )
    })? as i32;
    let mut cpu_affinity = Vec::new();
    for (i, &cpu) in raw.cpu_affinity.iter().flatten().enumerate() {
        let path = format!("daemon.cpu-affinity[{i}]");
        let cpu = int(
            &path,
            cpu,
            0,
            MAX_CPU_INDEX,
            "give CPU indices as `nproc` counts them, from 0",
        )? as usize;
        if cpu_affinity.contains(&cpu) {
            return Err(ConfigError::new(
                path,
                format!("CPU {cpu} is listed twice; list each CPU once"),
            ));
        }
        cpu_affinity.push(cpu);
    }
    let command_socket = raw
        .command_socket
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_COMMAND_SOCKET));
    let socket_bytes = command_socket.as_os_str().as_encoded_bytes();
    if socket_bytes.contains(&0) {
        return Err(ConfigError::new(
            p("command-socket"),
            "contains a NUL character, which no path can; give e.g. \"/run/rtobd/control.sock\"",
        ));
    }
    // sun_path holds 108 bytes with the terminating NUL.
    if socket_bytes.len() > MAX_SOCKET_PATH_BYTES {
        return Err(ConfigError::new(
            p("command-socket"),
            format!(
                "is {} bytes long; a Unix socket path holds at most {MAX_SOCKET_PATH_BYTES}: \
                 choose a shorter one, e.g. \"/run/rtobd/control.sock\"",
                socket_bytes.len()
            ),
        ));
    }
    if !command_socket.is_absolute() {
        return Err(ConfigError::new(
            p("command-socket"),
            format!(
                "{:?} is not an absolute path; give e.g. \"/run/rtobd/control.sock\"",
                command_socket
            ),
        ));
    }
    if let Some(why) = crate::ipc::IpcDir::beside_socket(&command_socket).invalid_reason() {
        return Err(ConfigError::new(
            p("command-socket"),
            format!("its directory holds the shared memory, in iceoryx2/: {why}"),
        ));
    }
    let command_group = raw
        .command_group
        .as_deref()
        .map(|g| {
            name(
                &p("command-group"),
                g,
                "give a group name from /etc/group, or leave the key out",
            )
        })
        .transpose()?;
    let receive_deadline_fraction = real_or(
        &p("receive-deadline-fraction"),
        raw.receive_deadline_fraction,
        0.6,
        |path, v| {
            real(
                path,
                v,
                Included(0.1),
                Included(0.9),
                "of the period",
                "leave time both for the drives to answer and for the computation",
            )
        },
    )?;
    Ok(DaemonSettings {
        loop_rate_hz,
        realtime_priority,
        cpu_affinity,
        require_realtime: raw.require_realtime.unwrap_or(false),
        mode_at_start: raw.mode_at_start.unwrap_or_default(),
        command_socket,
        command_group,
        receive_deadline_fraction,
    })
}
