//! `[daemon]` and `[bus]`: the loop, its real-time thread, and the CAN bus.

use super::check::{int, name, real, real_or, required, Result};
use super::raw::{BusKind, RawBus, RawDaemon, RawDriveClock, SimMode, StartMode};
use super::ConfigError;
use crate::drive::{DriveClock, FrameKind, ProtocolKind};
use crate::sim::SimBusMode;
use std::ops::Bound::{Excluded, Included};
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

/// `[bus]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct BusSettings {
    pub kind: BusKind,
    /// SocketCAN interface name.
    pub interface: String,
    /// Nominal (arbitration) bitrate, bit/s: the bus-load arithmetic uses it.
    pub bitrate_bps: u32,
    /// CAN FD data-phase bitrate, bit/s (only with `fd`).
    pub data_bitrate_bps: Option<u32>,
    /// A CAN FD bus: the socket is an FD socket, Damiao axes send and receive CAN FD
    /// frames, every other axis classic frames.
    pub fd: bool,
    /// Every FD frame sent with bit-rate switch (data phase at `data_bitrate_bps`). A bus
    /// property, not an axis one: every FD node on the bus samples the data phase at the
    /// one data bitrate, and OpenArm sets `CANFD_BRS` on every frame of an FD socket.
    pub bit_rate_switch: bool,
    pub sim_mode: SimBusMode,
    /// Bus load above which the check warns, fraction of capacity.
    pub bus_load_warn_fraction: f64,
    /// How long one SDO transfer of the drive bring-up may take, ms.
    pub sdo_timeout_ms: u32,
    /// How long the bring-up waits for a drive's boot-up message after NMT reset
    /// communication, ms.
    pub boot_timeout_ms: u32,
    /// Whose clock the drives' samples follow.
    pub drive_clock: DriveClock,
}

impl BusSettings {
    /// The format of the frames of an axis speaking `protocol` on this bus: CAN FD (with
    /// BRS as [`Self::bit_rate_switch`] says) for Damiao motors on an FD bus; classic for
    /// CiA 402 drives and CubeMars motors (CAN 2.0 only) on any bus.
    pub fn frame_kind_of(&self, protocol: ProtocolKind) -> FrameKind {
        match protocol {
            ProtocolKind::MitDamiao if self.fd => FrameKind::Fd {
                brs: self.bit_rate_switch,
            },
            _ => FrameKind::Classic,
        }
    }

    /// Bitrate of an FD frame's data phase, bit/s: the data bitrate with bit-rate switch,
    /// else the nominal one.
    pub fn data_phase_bitrate_bps(&self) -> u32 {
        match (self.bit_rate_switch, self.data_bitrate_bps) {
            (true, Some(d)) => d,
            _ => self.bitrate_bps,
        }
    }

    /// [`Self::sdo_timeout_ms`] in ns.
    pub fn sdo_timeout_ns(&self) -> u64 {
        u64::from(self.sdo_timeout_ms) * 1_000_000
    }
}

/// Longest Unix socket path, bytes (`sun_path` is 108 with its NUL).
pub const MAX_SOCKET_PATH_BYTES: usize = 107;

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
        .unwrap_or_else(|| PathBuf::from("/run/rtobd/control.sock"));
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
        0.5,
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

pub fn bus(raw: &RawBus) -> Result<BusSettings> {
    let p = |k: &str| format!("bus.{k}");
    let kind = required(
        &p("kind"),
        raw.kind,
        "kind = \"sim\" (simulated drives) or kind = \"socketcan\" (hardware)",
    )?;
    let interface = raw.interface.clone().unwrap_or_else(|| "can0".to_owned());
    if interface.is_empty() || interface.len() > 15 || interface.contains(['/', ' ', '\t']) {
        return Err(ConfigError::new(
            p("interface"),
            format!("{interface:?} is not an interface name; allowed: 1 to 15 characters without '/' or spaces, e.g. \"can0\""),
        ));
    }
    let sim_mode = match raw.sim_mode.unwrap_or(SimMode::Realtime) {
        SimMode::Realtime => SimBusMode::RealTime,
        SimMode::Lockstep => SimBusMode::Lockstep,
        SimMode::Paced => SimBusMode::Paced,
    };
    let bitrate_bps = raw.bitrate.map_or(Ok(1_000_000), |v| {
        int(
            &p("bitrate"),
            v,
            125_000,
            1_000_000,
            "give the classic CAN bitrate in bit/s, e.g. 1000000",
        )
    })? as u32;
    let fd = raw.fd.unwrap_or(false);
    let data_bitrate_bps = match raw.data_bitrate {
        None => None,
        Some(_) if !fd => {
            return Err(ConfigError::new(
                p("data-bitrate"),
                "is set but bus.fd = false; set fd = true for CAN FD, or remove data-bitrate",
            ))
        }
        Some(v) => Some(int(
            &p("data-bitrate"),
            v,
            i64::from(bitrate_bps),
            8_000_000,
            "the FD data phase runs at least at the nominal bitrate and at most 8 Mbit/s",
        )? as u32),
    };
    let bit_rate_switch = match (raw.bit_rate_switch, fd, data_bitrate_bps) {
        (None, _, d) => d.is_some(),
        (Some(_), false, _) => {
            return Err(ConfigError::new(
                p("bit-rate-switch"),
                "is set but bus.fd = false; set fd = true for CAN FD, or remove bit-rate-switch",
            ))
        }
        (Some(true), true, None) => {
            return Err(ConfigError::new(
                p("bit-rate-switch"),
                "needs bus.data-bitrate (the data phase's bitrate, e.g. 5000000, as `ip link                  set ... dbitrate` sets it)",
            ))
        }
        (Some(v), true, _) => v,
    };
    let bus_load_warn_fraction =
        real_or(&p("bus-load-warn"), raw.bus_load_warn, 0.7, |path, v| {
            real(
                path,
                v,
                Excluded(0.0),
                Included(1.0),
                "",
                "give a fraction of the bus capacity, e.g. 0.7",
            )
        })?;
    Ok(BusSettings {
        kind,
        interface,
        bitrate_bps,
        data_bitrate_bps,
        fd,
        bit_rate_switch,
        sim_mode,
        bus_load_warn_fraction,
        sdo_timeout_ms: raw.sdo_timeout_ms.map_or(Ok(200), |v| {
            int(
                &p("sdo-timeout-ms"),
                v,
                10,
                10_000,
                "give the SDO answer timeout in ms, e.g. 200 (slow drives or hosts: more)",
            )
        })? as u32,
        boot_timeout_ms: raw.boot_timeout_ms.map_or(Ok(2000), |v| {
            int(
                &p("boot-timeout-ms"),
                v,
                10,
                60_000,
                "give how long a drive may take to boot after a reset, ms, e.g. 2000 (drives \
                 take tens to hundreds of ms)",
            )
        })? as u32,
        drive_clock: drive_clock(raw, kind, sim_mode)?,
    })
}

/// `bus.drive-clock`: given for real drives (default wall); on the simulated bus the
/// drives' clock follows `sim-mode` (paced drives advance one period per cycle, as
/// SYNC-locked ones do), and a contradicting value is refused.
fn drive_clock(raw: &RawBus, kind: BusKind, sim_mode: SimBusMode) -> Result<DriveClock> {
    let given = raw.drive_clock.map(|c| match c {
        RawDriveClock::Wall => DriveClock::Wall,
        RawDriveClock::SyncLocked => DriveClock::SyncLocked,
    });
    if kind == BusKind::Socketcan {
        return Ok(given.unwrap_or(DriveClock::Wall));
    }
    let follows = match sim_mode {
        SimBusMode::Paced => DriveClock::SyncLocked,
        SimBusMode::RealTime | SimBusMode::Lockstep => DriveClock::Wall,
    };
    match given {
        Some(g) if g != follows => Err(ConfigError::new(
            "bus.drive-clock",
            format!(
                "\"{}\" contradicts bus.sim-mode: the simulated drives' clock follows sim-mode \
                 (\"paced\": one period per cycle, as \"sync-locked\"; \"realtime\" and \
                 \"lockstep\": the bus clock, as \"wall\"); remove bus.drive-clock",
                match g {
                    DriveClock::Wall => "wall",
                    DriveClock::SyncLocked => "sync-locked",
                }
            ),
        )),
        _ => Ok(follows),
    }
}
