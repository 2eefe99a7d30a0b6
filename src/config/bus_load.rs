//! Bus load of one cycle's frames, and the CAN-id checks that keep axes apart.

use super::axis::AxisSettings;
use super::bus::BusSettings;
use super::check::{num, Result};
use super::raw::BusKind;
use super::ConfigError;
use crate::bus::{BusLoad, BusLoadError, FrameFormat, LoadVerdict};
use crate::drive::cia402::{Cia402CstDrive, NodeId};
use crate::drive::{FrameKind, ProtocolKind};
use crate::sim::SimBusMode;

/// Frames (format, data bytes) sent or received on the bus in one cycle.
///
/// CiA 402: one SYNC (0 B) for the bus, per axis the PDOs of its `pdo-mapping`, each as
/// long as its mapping: standard RPDO1 (4 B), TPDO1 (8 B), TPDO2 (4 B); compact RPDO1
/// (4 B), TPDO1 (8 B).
/// MIT: per axis one command (8 B) and one reply (6 B CubeMars, 8 B Damiao), in the
/// axis's frame format (CAN FD for a Damiao axis on an FD bus, with BRS as the bus says).
pub fn cycle_frames(axes: &[AxisSettings]) -> Frames {
    let mut frames = Vec::new();
    if axes.iter().any(|a| a.protocol == ProtocolKind::Cia402Cst) {
        frames.push(SYNC_FRAME);
    }
    for a in axes {
        axis_frames(a, |_, f| frames.push(f));
    }
    frames
}

/// Frames as (format, data bytes).
pub type Frames = Vec<(FrameFormat, u8)>;

/// The SYNC: classic, 0 bytes.
const SYNC_FRAME: (FrameFormat, u8) = (FrameFormat::ClassicStandard, 0);

/// When in the cycle a frame travels (see [`cycle_phases`]).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Between the SYNC and the receive deadline: the TPDOs.
    Feedback,
    /// Between the deadline and the next SYNC: the RPDOs, MIT commands and replies.
    Command,
}

/// One axis's frames per cycle, in order, each with its phase (the table of
/// [`cycle_frames`]).
fn axis_frames(a: &AxisSettings, mut push: impl FnMut(Phase, (FrameFormat, u8))) {
    let std = FrameFormat::ClassicStandard;
    let format = match a.frame_kind {
        FrameKind::Classic => std,
        FrameKind::Fd { brs } => FrameFormat::FdStandard { brs },
    };
    match a.protocol {
        ProtocolKind::Cia402Cst => {
            for (channel, mapping) in a.pdo_mapping.pdos() {
                let phase = if channel.is_rpdo() {
                    Phase::Command
                } else {
                    Phase::Feedback
                };
                push(phase, (std, mapping.byte_len()));
            }
        }
        ProtocolKind::MitCubeMars => {
            push(Phase::Command, (format, 8));
            push(Phase::Command, (format, 6));
        }
        ProtocolKind::MitDamiao => {
            push(Phase::Command, (format, 8));
            push(Phase::Command, (format, 8));
        }
    }
}

/// One cycle's frames on a bus with CiA 402 axes, split by when they must travel: the
/// feedback phase (SYNC and every TPDO) between the SYNC and the receive deadline, the
/// command phase (every RPDO, and each MIT axis's command and reply) between the
/// deadline and the next SYNC. The drives answer a SYNC at once and apply their RPDOs at
/// the next one, so neither phase may spill into the other. None on a bus without CiA 402
/// axes: there the MIT commands go out after the deadline and their replies are read in
/// the next cycle's window, so the whole period serves them (the load check above).
pub fn cycle_phases(axes: &[AxisSettings]) -> Option<(Frames, Frames)> {
    if !axes.iter().any(|a| a.protocol == ProtocolKind::Cia402Cst) {
        return None;
    }
    let (mut feedback, mut command) = (vec![SYNC_FRAME], Vec::new());
    for a in axes {
        axis_frames(a, |phase, f| match phase {
            Phase::Feedback => feedback.push(f),
            Phase::Command => command.push(f),
        });
    }
    Some((feedback, command))
}

/// Load of bus `index`'s axes (of `axes`, every axis) at its nominal bitrate (FD data
/// phases with BRS at its `data-bitrate`); refuse above 100 %, warn above its
/// `bus-load-warn`.
///
/// A lockstep simulation (`kind = "sim"`, `sim-mode = "lockstep"`) has no bit timing: its
/// frames take no time, so more than a bus carries runs there (the arm experiments drive
/// 14 CiA 402 axes at 1 kHz); it is a warning, saying that a real bus would refuse it.
pub fn bus_load(
    buses: &BusSettings,
    index: usize,
    axes: &[AxisSettings],
    period_s: f64,
    rate_hz: u32,
    receive_fraction: f64,
    warnings: &mut Vec<String>,
) -> Result<BusLoad> {
    let bus = &buses.interfaces[index];
    let axes: Vec<AxisSettings> = axes.iter().filter(|a| a.bus == index).cloned().collect();
    let frames = cycle_frames(&axes);
    let bad = |e: BusLoadError| ConfigError::new(bus.path("bitrate"), e.to_string());
    let load = BusLoad::of(
        &frames,
        f64::from(bus.bitrate_bps),
        f64::from(bus.data_phase_bitrate_bps()),
        period_s,
    )
    .map_err(bad)?;
    let fd_frames = frames
        .iter()
        .filter(|(f, _)| matches!(f, FrameFormat::FdStandard { .. }))
        .count();
    let data_rate = if bus.bit_rate_switch {
        format!(", data phase {} bit/s", bus.data_phase_bitrate_bps())
    } else {
        String::new()
    };
    let what = if fd_frames == 0 {
        format!(
            "{} frames per cycle at {rate_hz} Hz on {} bit/s",
            frames.len(),
            bus.bitrate_bps
        )
    } else {
        format!(
            "{} frames per cycle, {fd_frames} of them CAN FD, at {rate_hz} Hz on {} bit/s{data_rate}",
            frames.len(),
            bus.bitrate_bps
        )
    };
    let lockstep = buses.kind == BusKind::Sim && buses.sim_mode == SimBusMode::Lockstep;
    let on = if buses.interfaces.len() > 1 {
        format!(" on bus {:?}", bus.name)
    } else {
        String::new()
    };
    if let (Some((feedback, command)), false) = (cycle_phases(&axes), lockstep) {
        let share = |frames: &[(FrameFormat, u8)]| {
            BusLoad::of(
                frames,
                f64::from(bus.bitrate_bps),
                f64::from(bus.data_phase_bitrate_bps()),
                period_s,
            )
            .map(|l| l.utilisation)
            .map_err(bad)
        };
        let (f, c) = (share(&feedback)?, share(&command)?);
        let pct = |x: f64| num((x * 1000.0).round() / 10.0);
        if f > receive_fraction || c > 1.0 - receive_fraction {
            // A warning, not a refusal: the figures are worst case (every stuff bit), and
            // vcan carries frames without bit time.
            let fix = if f + c <= 1.0 {
                format!(
                    "set daemon.receive-deadline-fraction between {} and {}, or move axes to \
                     another bus",
                    num((f * 100.0).ceil() / 100.0),
                    num(((1.0 - c) * 100.0).floor() / 100.0)
                )
            } else {
                "move axes to another bus: the two phases do not fit one period".to_owned()
            };
            warnings.push(format!(
                "the feedback phase (SYNC and {} TPDOs) takes {} % of the period, worst case, \
                 and must end by the receive deadline at {} % (daemon.receive-deadline-fraction); \
                 the command phase ({} frames) takes {} % and must fit the remaining {} %{on}: \
                 late TPDOs are taken for the next cycle's, late RPDOs apply a SYNC later; {fix}",
                feedback.len() - 1,
                pct(f),
                pct(receive_fraction),
                command.len(),
                pct(c),
                pct(1.0 - receive_fraction)
            ));
        }
    }
    match load.verdict(bus.bus_load_warn_fraction) {
        Err(e) if lockstep => {
            warnings.push(format!(
                "{e} ({what}, {} axes{on}): runs only because the lockstep simulation's frames \
                 take no time; a real bus, paced or realtime simulation refuses it",
                axes.len()
            ));
            Ok(load)
        }
        Err(e) => Err(ConfigError::new(
            bus.path("bitrate"),
            format!("{e} ({what}, {} axes{on})", axes.len()),
        )),
        Ok(LoadVerdict::High {
            utilisation,
            threshold,
        }) => {
            warnings.push(format!(
                "bus load {} %{on} is above {} = {} % ({what}): retries and \
                 arbitration delays may miss the receive deadline",
                num(utilisation * 100.0),
                bus.path("bus-load-warn"),
                num(threshold * 100.0)
            ));
            Ok(load)
        }
        Ok(LoadVerdict::Ok) => Ok(load),
    }
}

/// CAN ids an axis receives (its drive's replies): a CiA 402 axis's are the codec's
/// list for its node and mapping (no TPDO2 with the compact one).
pub fn rx_ids(a: &AxisSettings) -> Vec<u16> {
    match (a.protocol, NodeId::new(a.node_id)) {
        (ProtocolKind::Cia402Cst, Ok(node)) => Cia402CstDrive::rx_ids_of(node, a.pdo_mapping)
            .as_slice()
            .iter()
            .map(|&id| id as u16)
            .collect(),
        _ => vec![a.mit_reply_id],
    }
}

/// Node ids unique on each bus; an MIT reply id must not be a CiA 402 id of its bus;
/// Damiao motors sharing a reply id need distinct low nibbles (their replies carry only
/// that). Axes on different buses never meet: the same ids are fine there.
pub fn check_ids(axes: &[AxisSettings]) -> Result<()> {
    for (i, a) in axes.iter().enumerate() {
        for (j, b) in axes[..i].iter().enumerate() {
            if a.bus != b.bus {
                continue;
            }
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

#[cfg(test)]
mod tests {
    use super::super::tests_support::{assert_error, BASE};
    use super::super::Config;
    use super::*;
    use crate::drive::cia402::startup::CstPdoMapping;

    /// `[bus]` of [`BASE`] and `mappings.len()` CiA 402 axes (nodes 1..) copied from its
    /// first axis, each with `pdo-mapping = mappings[i]` (`None`: the key left out).
    fn axes_toml(mappings: &[Option<&str>], bus_extra: &str) -> String {
        let start = BASE.find("[[axis]]").unwrap();
        let end = BASE[start + 1..].find("[[axis]]").unwrap() + start + 1;
        let (head, axis) = (&BASE[..start], &BASE[start..end]);
        assert_eq!(axis.matches("node-id = 1\n").count(), 1);
        let mut text = head.replace("[bus]\n", &format!("[bus]\n{bus_extra}"));
        for (i, m) in mappings.iter().enumerate() {
            let mut ids = format!("node-id = {}\n", i + 1);
            if let Some(m) = m {
                ids += &format!("pdo-mapping = \"{m}\"\n");
            }
            text += &axis
                .replace("name = \"master\"", &format!("name = \"a{i}\""))
                .replace("node-id = 1\n", &ids);
        }
        text
    }

    fn load(mappings: &[Option<&str>]) -> std::result::Result<Config, ConfigError> {
        Config::from_toml_str(&axes_toml(mappings, ""))
    }

    /// The two phases of a CiA 402 cycle, hand-computed from the frame lengths above:
    /// two standard axes' SYNC and TPDOs 55 + 2 x (135 + 95) = 515 bits, RPDOs 2 x 95;
    /// four compact axes (the console's classic bus) 55 + 4 x 135 = 595 and 4 x 95 = 380.
    /// A split that does not fit is a warning naming the fraction range that does.
    #[test]
    fn feedback_and_command_phases_must_fit_the_receive_window_split() {
        let bits = |c: &Config| {
            let (f, cmd) = cycle_phases(&c.axes).unwrap();
            let sum = |v: &[(FrameFormat, u8)]| {
                v.iter()
                    .map(|&(f, n)| crate::bus::frame_bits_worst_case(f, n))
                    .sum::<u32>()
            };
            (sum(&f), sum(&cmd))
        };
        let two = load(&[None, None]).unwrap();
        assert_eq!(bits(&two), (515, 190));
        assert!(two.warnings.is_empty(), "0.6 fits: {:?}", two.warnings);
        let four = Config::from_toml_str(&axes_toml(&[Some("compact"); 4], "")).unwrap();
        assert_eq!(bits(&four), (595, 380));
        let tight = axes_toml(&[None, None], "").replace(
            "loop-rate-hz = 1000",
            "loop-rate-hz = 1000\nreceive-deadline-fraction = 0.5",
        );
        let c = Config::from_toml_str(&tight).unwrap();
        assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
        assert!(
            c.warnings[0]
                .starts_with("the feedback phase (SYNC and 4 TPDOs) takes 51.5 % of the period")
                && c.warnings[0].contains("between 0.52 and 0.81"),
            "{}",
            c.warnings[0]
        );
        // A bus of MIT axes only has no phases: its replies are read in the next window.
        let mit = axes_toml(&[None], "").replace(
            "protocol = \"cia402\"",
            "protocol = \"mit-damiao\"\nmit-reply-id = 0x10",
        );
        assert!(cycle_phases(&Config::from_toml_str(&mit).unwrap().axes).is_none());
    }

    #[test]
    fn pdo_mapping_key_defaults_to_standard() {
        let c = load(&[None, Some("standard"), Some("compact")]).unwrap();
        let m: Vec<_> = c.axes.iter().map(|a| a.pdo_mapping).collect();
        use CstPdoMapping::*;
        assert_eq!(m, [Standard, Standard, Compact]);
        // The drive codec gets the mapping: no TPDO2 id 0x283 for the compact node 3.
        let d = crate::drive::AnyDrive::from_config(&c.axes[2].drive_config()).unwrap();
        use crate::drive::DriveProtocol;
        assert_eq!(d.rx_ids().as_slice(), &[0x183, 0x083, 0x703, 0x583]);
        assert_eq!(rx_ids(&c.axes[2]), [0x183, 0x083, 0x703, 0x583]);
        assert_eq!(rx_ids(&c.axes[0]), [0x181, 0x281, 0x081, 0x701, 0x581]);
        let e = load(&[Some("tiny")]).unwrap_err();
        assert!(e.to_string().contains("unknown variant `tiny`"), "{e}");
    }

    #[test]
    fn pdo_mapping_is_refused_on_mit_axes() {
        let text = axes_toml(&[Some("compact")], "").replace(
            "protocol = \"cia402\"",
            "protocol = \"mit-damiao\"\nmit-reply-id = 0x10",
        );
        let e = Config::from_toml_str(&text).unwrap_err();
        assert_error(
            &e,
            "axis[0].pdo-mapping",
            &["only to protocol = \"cia402\""],
        );
    }

    #[test]
    fn four_compact_axes_fit_1mbit_at_1khz_and_four_standard_do_not() {
        // Per cycle SYNC 55 bits + per compact axis RPDO1 (4 B) 95 + TPDO1 (8 B) 135 bits:
        // 55 + 4*230 = 975 of 1000 bits at 1 Mbit/s and 1 kHz (bus-load-warn 0.8: a warning).
        let c = load(&[Some("compact"); 4]).unwrap();
        let std = FrameFormat::ClassicStandard;
        let mut frames = vec![(std, 0)];
        for _ in 0..4 {
            frames.extend([(std, 4), (std, 8)]);
        }
        assert_eq!(cycle_frames(&c.axes), frames);
        assert_eq!(c.bus_load[0].bits_per_cycle, 975);
        assert!((c.bus_load[0].utilisation - 0.975).abs() < 1e-12);
        assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
        assert!(
            c.warnings[0].starts_with("bus load 97.5 % is above bus.bus-load-warn = 80 %"),
            "{}",
            c.warnings[0]
        );
        // The same four axes with the standard mapping: 55 + 4*(95 + 135 + 95) = 1355.
        let e = load(&[None; 4]).unwrap_err();
        assert_error(
            &e,
            "bus.bitrate",
            &[
                "bus load 136 %",
                "1355 worst-case bits",
                "13 frames per cycle",
            ],
        );
        // One standard axis among them: 975 + 95 = 1070 bits, refused.
        let e = load(&[Some("compact"), Some("compact"), Some("compact"), None]).unwrap_err();
        assert_error(
            &e,
            "bus.bitrate",
            &["bus load 107 %", "1070 worst-case bits"],
        );
        // A fifth compact axis: 55 + 5*230 = 1205 bits, refused.
        let e = load(&[Some("compact"); 5]).unwrap_err();
        assert_error(
            &e,
            "bus.bitrate",
            &["bus load 120 %", "1205 worst-case bits"],
        );
    }

    #[test]
    fn damiao_axes_on_an_fd_bus_load_by_phase_and_check_config_prints_it() {
        let damiao = |bus_extra: &str| {
            let text = axes_toml(&[None, None], bus_extra).replace(
                "protocol = \"cia402\"",
                "protocol = \"mit-damiao\"\nmit-reply-id = 0x10",
            );
            Config::from_toml_str(&text).unwrap()
        };
        let c = damiao("fd = true\ndata-bitrate = 5000000\n");
        let brs = FrameFormat::FdStandard { brs: true };
        // Per axis command and reply, 8 bytes each, CAN FD with BRS.
        assert_eq!(cycle_frames(&c.axes), [(brs, 8); 4]);
        assert_eq!(
            c.bus.interfaces[0].frame_kind_of(ProtocolKind::Cia402Cst),
            FrameKind::Classic
        );
        assert_eq!(
            c.bus.interfaces[0].frame_kind_of(ProtocolKind::MitCubeMars),
            FrameKind::Classic
        );
        // 4 frames of 33 + 114 = 147 bits (src/bus/load.rs), 4 * 114 = 456 of them at
        // 5 Mbit/s: 4 * 33 + 456 / 5 = 132 + 91.2 = 223.2 of 1000 bit times at 1 kHz.
        let l = &c.bus_load[0];
        assert_eq!((l.bits_per_cycle, l.data_phase_bits_per_cycle), (588, 456));
        assert!((l.utilisation - 0.2232).abs() < 1e-12, "{l:?}");
        let r = super::super::report(&c);
        assert!(
            r.contains(
                "bus: sim can0 at 1000000 bit/s (CAN FD, data phase 5000000 bit/s with \
                 bit-rate switch), load 22.32 % (588 of 1000 worst-case bits per cycle (456 of \
                 them in FD data phases at the data bitrate: 223.2 nominal bit times); warn \
                 above 80 %)"
            ),
            "{r}"
        );
        assert!(
            r.contains("bus load by format: 0 classic frames 0 %, 4 CAN FD frames 22.32 %"),
            "{r}"
        );
        // Without bit-rate switch the whole frame runs at 1 Mbit/s: 588 bits, 58.8 %.
        let c = damiao("fd = true\ndata-bitrate = 5000000\nbit-rate-switch = false\n");
        assert_eq!(
            cycle_frames(&c.axes),
            [(FrameFormat::FdStandard { brs: false }, 8); 4]
        );
        assert_eq!(c.bus_load[0].data_phase_bits_per_cycle, 0);
        assert!((c.bus_load[0].utilisation - 0.588).abs() < 1e-12);
        let r = super::super::report(&c);
        assert!(
            r.contains("(CAN FD without bit-rate switch), load 58.8 %"),
            "{r}"
        );
        // On a classic bus the same axes send classic frames: 4 * 135 = 540 bits.
        let c = damiao("");
        assert_eq!(
            cycle_frames(&c.axes),
            [(FrameFormat::ClassicStandard, 8); 4]
        );
        assert_eq!(c.bus_load[0].bits_per_cycle, 540);
        let r = super::super::report(&c);
        assert!(
            r.contains("bus load by format: 4 classic frames 54 %, 0 CAN FD frames 0 %"),
            "{r}"
        );
    }
}
