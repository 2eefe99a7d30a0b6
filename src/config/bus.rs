//! `[bus]` or `[[bus]]`: the CAN buses one cycle serves, and what they share.
//!
//! One bus is a `[bus]` table; several are a `[[bus]]` list, each entry naming its bus
//! (`name`, default its interface) for the axes' `bus` key. What one daemon runs all its
//! buses with is shared and must agree between entries: the kind (every bus simulated,
//! or every bus SocketCAN), the simulation mode, the drives' clock and the bring-up
//! timeouts. Interface, bitrates, CAN FD and the load warning are each bus's own.

use super::check::{int, real, real_or, required, Result};
use super::raw::{BusKind, RawBus, RawBuses, RawDriveClock, SimMode};
use super::ConfigError;
use crate::bus::MAX_BUSES;
use crate::drive::{DriveClock, FrameKind, ProtocolKind};
use crate::sim::SimBusMode;
use std::ops::Bound::{Excluded, Included};

/// `[bus]` / `[[bus]]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct BusSettings {
    pub kind: BusKind,
    pub sim_mode: SimBusMode,
    /// How long one SDO transfer of the drive bring-up may take, ms.
    pub sdo_timeout_ms: u32,
    /// How long the bring-up waits for a drive's boot-up message after NMT reset
    /// communication, ms.
    pub boot_timeout_ms: u32,
    /// Whose clock the drives' samples follow.
    pub drive_clock: DriveClock,
    /// The buses, in the order the cycle numbers them (at least one).
    pub interfaces: Vec<BusInterface>,
}

/// One CAN bus: its interface and bit timing.
#[derive(Debug, Clone, PartialEq)]
pub struct BusInterface {
    /// What axes name in their `bus` key (default: the interface's name).
    pub name: String,
    /// Where its keys are in the file (`bus` or `bus[k]`), for messages.
    pub key: String,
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
    /// Bus load above which the check warns, fraction of capacity.
    pub bus_load_warn_fraction: f64,
}

impl BusInterface {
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

    /// `key` inside this bus's section, e.g. `bus[1].bitrate`.
    pub fn path(&self, key: &str) -> String {
        format!("{}.{key}", self.key)
    }
}

impl BusSettings {
    /// [`Self::sdo_timeout_ms`] in ns.
    pub fn sdo_timeout_ns(&self) -> u64 {
        u64::from(self.sdo_timeout_ms) * 1_000_000
    }

    /// The index of the bus called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.interfaces.iter().position(|b| b.name == name)
    }

    /// Which bus a `bus = ...` key at `path` means: the named one, or the only one when
    /// the key is left out.
    pub fn resolve(&self, path: &str, given: Option<&str>) -> Result<usize> {
        let names = || {
            self.interfaces
                .iter()
                .map(|b| format!("{:?}", b.name))
                .collect::<Vec<_>>()
                .join(", ")
        };
        match given {
            None if self.interfaces.len() == 1 => Ok(0),
            None => Err(ConfigError::new(
                path,
                format!(
                    "is required with several [[bus]] entries; give one of {}",
                    names()
                ),
            )),
            Some(n) => self.index_of(n).ok_or_else(|| {
                ConfigError::new(
                    path,
                    format!("{n:?} is no [[bus]] name; give one of {}", names()),
                )
            }),
        }
    }
}

/// What every entry must agree on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Shared {
    kind: BusKind,
    sim_mode: SimBusMode,
    sdo_timeout_ms: u32,
    boot_timeout_ms: u32,
    drive_clock: DriveClock,
}

pub fn bus(raw: &RawBuses) -> Result<BusSettings> {
    let entries: Vec<(String, &RawBus)> = match raw {
        RawBuses::One(b) => vec![("bus".to_owned(), b)],
        RawBuses::Many(list) => list
            .iter()
            .enumerate()
            .map(|(i, b)| (format!("bus[{i}]"), b))
            .collect(),
    };
    if entries.is_empty() || entries.len() > MAX_BUSES {
        return Err(ConfigError::new(
            "bus",
            format!(
                "{} [[bus]] entries given; allowed: 1 to {MAX_BUSES}",
                entries.len()
            ),
        ));
    }
    let mut shared: Option<(Shared, String)> = None;
    let mut interfaces: Vec<BusInterface> = Vec::with_capacity(entries.len());
    for (key, raw) in &entries {
        let (s, iface) = entry(key, raw)?;
        match &shared {
            None => shared = Some((s, key.clone())),
            Some((first, first_key)) => {
                let differs = [
                    ("kind", s.kind != first.kind),
                    ("sim-mode", s.sim_mode != first.sim_mode),
                    ("sdo-timeout-ms", s.sdo_timeout_ms != first.sdo_timeout_ms),
                    (
                        "boot-timeout-ms",
                        s.boot_timeout_ms != first.boot_timeout_ms,
                    ),
                    ("drive-clock", s.drive_clock != first.drive_clock),
                ];
                if let Some((k, _)) = differs.iter().find(|(_, d)| *d) {
                    return Err(ConfigError::new(
                        format!("{key}.{k}"),
                        format!(
                            "differs from {first_key}.{k} (a key left out takes its default): one \
                             daemon runs all its buses with one kind, simulation mode, drive clock \
                             and bring-up timeouts; give every [[bus]] the same {k}"
                        ),
                    ));
                }
            }
        }
        for (j, other) in interfaces.iter().enumerate() {
            if other.name == iface.name {
                return Err(ConfigError::new(
                    format!("{key}.name"),
                    format!(
                        "{:?} is also the name of bus[{j}]; bus names must be unique (a name \
                         defaults to the interface)",
                        iface.name
                    ),
                ));
            }
            if other.interface == iface.interface {
                return Err(ConfigError::new(
                    format!("{key}.interface"),
                    format!(
                        "{:?} is also the interface of bus[{j}]; each bus is its own interface",
                        iface.interface
                    ),
                ));
            }
        }
        interfaces.push(iface);
    }
    let (s, _) = shared.expect("at least one entry");
    Ok(BusSettings {
        kind: s.kind,
        sim_mode: s.sim_mode,
        sdo_timeout_ms: s.sdo_timeout_ms,
        boot_timeout_ms: s.boot_timeout_ms,
        drive_clock: s.drive_clock,
        interfaces,
    })
}

fn entry(key: &str, raw: &RawBus) -> Result<(Shared, BusInterface)> {
    let p = |k: &str| format!("{key}.{k}");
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
    let name = raw.name.clone().unwrap_or_else(|| interface.clone());
    if name.is_empty() || name.len() > 32 || name.contains(char::is_whitespace) {
        return Err(ConfigError::new(
            p("name"),
            format!("{name:?} is not a bus name; allowed: 1 to 32 characters without spaces"),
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
                format!(
                    "is set but {key}.fd = false; set fd = true for CAN FD, or remove data-bitrate"
                ),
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
                format!("is set but {key}.fd = false; set fd = true for CAN FD, or remove bit-rate-switch"),
            ))
        }
        (Some(true), true, None) => {
            return Err(ConfigError::new(
                p("bit-rate-switch"),
                format!("needs {key}.data-bitrate (the data phase's bitrate, e.g. 5000000, as `ip link set ... dbitrate` sets it)"),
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
    let sdo_timeout_ms = raw.sdo_timeout_ms.map_or(Ok(200), |v| {
        int(
            &p("sdo-timeout-ms"),
            v,
            10,
            10_000,
            "give the SDO answer timeout in ms, e.g. 200 (slow drives or hosts: more)",
        )
    })? as u32;
    let boot_timeout_ms = raw.boot_timeout_ms.map_or(Ok(2000), |v| {
        int(
            &p("boot-timeout-ms"),
            v,
            10,
            60_000,
            "give how long a drive may take to boot after a reset, ms, e.g. 2000 (drives \
             take tens to hundreds of ms)",
        )
    })? as u32;
    let shared = Shared {
        kind,
        sim_mode,
        sdo_timeout_ms,
        boot_timeout_ms,
        drive_clock: drive_clock(key, raw, kind, sim_mode)?,
    };
    Ok((
        shared,
        BusInterface {
            name,
            key: key.to_owned(),
            interface,
            bitrate_bps,
            data_bitrate_bps,
            fd,
            bit_rate_switch,
            bus_load_warn_fraction,
        },
    ))
}

/// `drive-clock`: given for real drives (default wall); on the simulated bus the
/// drives' clock follows `sim-mode` (paced drives advance one period per cycle, as
/// SYNC-locked ones do), and a contradicting value is refused.
fn drive_clock(key: &str, raw: &RawBus, kind: BusKind, sim_mode: SimBusMode) -> Result<DriveClock> {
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
            format!("{key}.drive-clock"),
            format!(
                "\"{}\" contradicts {key}.sim-mode: the simulated drives' clock follows sim-mode \
                 (\"paced\": one period per cycle, as \"sync-locked\"; \"realtime\" and \
                 \"lockstep\": the bus clock, as \"wall\"); remove {key}.drive-clock",
                match g {
                    DriveClock::Wall => "wall",
                    DriveClock::SyncLocked => "sync-locked",
                }
            ),
        )),
        _ => Ok(follows),
    }
}
