//! Bus load of one cycle's frames, and the CAN-id checks that keep axes apart.

use super::axis::AxisSettings;
use super::check::{num, Result};
use super::daemon::BusSettings;
use super::raw::BusKind;
use super::ConfigError;
use crate::bus::{BusLoad, BusLoadError, FrameFormat, LoadVerdict};
use crate::drive::ProtocolKind;
use crate::sim::SimBusMode;

/// Frames (format, data bytes) sent or received on the bus in one cycle.
///
/// CiA 402: one SYNC (0 B) for the bus, per axis RPDO1 (4 B), TPDO1 (8 B), TPDO2 (4 B).
/// MIT: per axis one command (8 B) and one reply (6 B CubeMars, 8 B Damiao).
pub fn cycle_frames(axes: &[AxisSettings]) -> Vec<(FrameFormat, u8)> {
    let std = FrameFormat::ClassicStandard;
    let mut frames = Vec::new();
    if axes.iter().any(|a| a.protocol == ProtocolKind::Cia402Cst) {
        frames.push((std, 0));
    }
    for a in axes {
        match a.protocol {
            ProtocolKind::Cia402Cst => frames.extend([(std, 4), (std, 8), (std, 4)]),
            ProtocolKind::MitCubeMars => frames.extend([(std, 8), (std, 6)]),
            ProtocolKind::MitDamiao => frames.extend([(std, 8), (std, 8)]),
        }
    }
    frames
}

/// Load at the nominal bitrate; refuse above 100 %, warn above `bus.bus-load-warn`.
///
/// A lockstep simulation (`kind = "sim"`, `sim-mode = "lockstep"`) has no bit timing: its
/// frames take no time, so more than a bus carries runs there (the arm experiments drive
/// 14 CiA 402 axes at 1 kHz); it is a warning, saying that a real bus would refuse it.
pub fn bus_load(
    bus: &BusSettings,
    axes: &[AxisSettings],
    period_s: f64,
    rate_hz: u32,
    warnings: &mut Vec<String>,
) -> Result<BusLoad> {
    let frames = cycle_frames(axes);
    let bad = |e: BusLoadError| ConfigError::new("bus.bitrate", e.to_string());
    let load = BusLoad::of(&frames, f64::from(bus.bitrate_bps), period_s).map_err(bad)?;
    let what = format!(
        "{} frames per cycle at {rate_hz} Hz on {} bit/s",
        frames.len(),
        bus.bitrate_bps
    );
    let lockstep = bus.kind == BusKind::Sim && bus.sim_mode == SimBusMode::Lockstep;
    match load.verdict(bus.bus_load_warn_fraction) {
        Err(e) if lockstep => {
            warnings.push(format!(
                "{e} ({what}, {} axes): runs only because the lockstep simulation's frames \
                 take no time; a real bus, paced or realtime simulation refuses it",
                axes.len()
            ));
            Ok(load)
        }
        Err(e) => Err(ConfigError::new(
            "bus.bitrate",
            format!("{e} ({what}, {} axes)", axes.len()),
        )),
        Ok(LoadVerdict::High {
            utilisation,
            threshold,
        }) => {
            warnings.push(format!(
                "bus load {} % is above bus.bus-load-warn = {} % ({what}): retries and \
                 arbitration delays may miss the receive deadline",
                num(utilisation * 100.0),
                num(threshold * 100.0)
            ));
            Ok(load)
        }
        Ok(LoadVerdict::Ok) => Ok(load),
    }
}

/// CAN ids an axis receives (its drive's replies; the same list as the drive codec's).
pub fn rx_ids(a: &AxisSettings) -> Vec<u16> {
    let n = u16::from(a.node_id);
    match a.protocol {
        ProtocolKind::Cia402Cst => vec![0x180 + n, 0x280 + n, 0x080 + n, 0x700 + n, 0x580 + n],
        _ => vec![a.mit_reply_id],
    }
}

/// Node ids unique on the bus; an MIT reply id must not be a CiA 402 id; Damiao motors
/// sharing a reply id need distinct low nibbles (their replies carry only that).
pub fn check_ids(axes: &[AxisSettings]) -> Result<()> {
    for (i, a) in axes.iter().enumerate() {
        for (j, b) in axes[..i].iter().enumerate() {
            let path = format!("axis[{i}].node-id");
            if a.node_id == b.node_id {
                return Err(ConfigError::new(
                    path,
                    format!(
                        "{} is also the node id of axis[{j}] ({:?}); every axis on the bus needs its own id",
                        a.node_id, b.name
                    ),
                ));
            }
            let both_damiao =
                a.protocol == ProtocolKind::MitDamiao && b.protocol == ProtocolKind::MitDamiao;
            if both_damiao && a.mit_reply_id == b.mit_reply_id && a.node_id & 0xF == b.node_id & 0xF
            {
                return Err(ConfigError::new(
                    format!("axis[{i}].mit-reply-id"),
                    format!(
                        "{:#x} is shared with axis[{j}] whose motor id has the same low nibble; \
                         Damiao replies carry only that nibble: give one of them another reply id",
                        a.mit_reply_id
                    ),
                ));
            }
            let mixed =
                (a.protocol == ProtocolKind::Cia402Cst) != (b.protocol == ProtocolKind::Cia402Cst);
            if mixed {
                let (x, y) = (rx_ids(a), rx_ids(b));
                if let Some(id) = x.iter().find(|id| y.contains(id)) {
                    let mit = if a.protocol == ProtocolKind::Cia402Cst {
                        j
                    } else {
                        i
                    };
                    return Err(ConfigError::new(
                        format!("axis[{mit}].mit-reply-id"),
                        format!(
                            "{id:#x} is also a CANopen id of a CiA 402 axis; give the MIT motor a reply id the CiA 402 drives do not use"
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}
