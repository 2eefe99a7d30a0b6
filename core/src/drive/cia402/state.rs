//! CiA 402 power state machine: statusword (0x6041) decoding, controlword (0x6040)
//! commands, the host's "next controlword" and the drive-side transition function.

use std::fmt;

/// Statusword mask for the 0x004F patterns (bits 0-3 and 6).
pub const SW_MASK_4F: u16 = 0x004F;
/// Statusword mask for the 0x006F patterns (bits 0-3, 5 and 6).
pub const SW_MASK_6F: u16 = 0x006F;
/// Statusword bit 4: voltage enabled.
pub const SW_VOLTAGE_ENABLED: u16 = 0x0010;
/// Statusword bit 7: warning.
pub const SW_WARNING: u16 = 0x0080;
/// Statusword bit 9: remote (controlword is obeyed).
pub const SW_REMOTE: u16 = 0x0200;
/// Statusword bit 10: target reached.
pub const SW_TARGET_REACHED: u16 = 0x0400;
/// Statusword bit 11: internal limit active.
pub const SW_INTERNAL_LIMIT: u16 = 0x0800;

/// Controlword "shutdown" (bits 2,1 set, 0 clear).
pub const CW_SHUTDOWN: u16 = 0x0006;
/// Controlword "switch on" (bits 2,1,0).
pub const CW_SWITCH_ON: u16 = 0x0007;
/// Controlword "enable operation" (bits 3,2,1,0).
pub const CW_ENABLE_OPERATION: u16 = 0x000F;
/// Controlword "disable voltage" (bit 1 clear).
pub const CW_DISABLE_VOLTAGE: u16 = 0x0000;
/// Controlword "quick stop" (bit 1 set, bit 2 clear).
pub const CW_QUICK_STOP: u16 = 0x0002;
/// Controlword "disable operation" (bits 2,1,0 set, bit 3 clear), same bits as switch on.
pub const CW_DISABLE_OPERATION: u16 = 0x0007;
/// Controlword "fault reset": acts on the rising edge of bit 7.
pub const CW_FAULT_RESET: u16 = 0x0080;

/// A CiA 402 power state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PowerState {
    /// Initialising; power stage off. Statusword `x0xx 0000` (mask 0x4F = 0x00).
    NotReadyToSwitchOn,
    /// Initialised, power stage off. `x1xx 0000` (0x4F = 0x40).
    SwitchOnDisabled,
    /// `x01x 0001` (0x6F = 0x21).
    ReadyToSwitchOn,
    /// Power stage on, no torque. `x01x 0011` (0x6F = 0x23).
    SwitchedOn,
    /// Torque follows the set-point. `x01x 0111` (0x6F = 0x27).
    OperationEnabled,
    /// Quick stop in progress or held. `x00x 0111` (0x6F = 0x07).
    QuickStopActive,
    /// Reacting to a fault. `x0xx 1111` (0x4F = 0x0F).
    FaultReactionActive,
    /// Fault; power stage off. `x0xx 1000` (0x4F = 0x08).
    Fault,
}

/// Why a statusword could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StatuswordDecodeError {
    /// Bits 0-3, 5, 6 match no state pattern (the statusword).
    #[error("statusword {0:#06x} matches no CiA 402 state")]
    Undefined(u16),
}

impl PowerState {
    /// Decode statusword 0x6041.
    pub const fn from_statusword(sw: u16) -> Result<Self, StatuswordDecodeError> {
        match sw & SW_MASK_4F {
            0x00 => return Ok(Self::NotReadyToSwitchOn),
            0x40 => return Ok(Self::SwitchOnDisabled),
            0x0F => return Ok(Self::FaultReactionActive),
            0x08 => return Ok(Self::Fault),
            _ => {}
        }
        match sw & SW_MASK_6F {
            0x21 => Ok(Self::ReadyToSwitchOn),
            0x23 => Ok(Self::SwitchedOn),
            0x27 => Ok(Self::OperationEnabled),
            0x07 => Ok(Self::QuickStopActive),
            _ => Err(StatuswordDecodeError::Undefined(sw)),
        }
    }

    /// Drive side: the state bits of the statusword (bits 0-3, 5, 6; bit 5 "quick stop"
    /// is 1 = not active where it is defined). OR in [`SW_VOLTAGE_ENABLED`],
    /// [`SW_REMOTE`] etc. as appropriate.
    pub const fn statusword_bits(self) -> u16 {
        match self {
            Self::NotReadyToSwitchOn => 0x0000,
            Self::SwitchOnDisabled => 0x0040,
            Self::ReadyToSwitchOn => 0x0021,
            Self::SwitchedOn => 0x0023,
            Self::OperationEnabled => 0x0027,
            Self::QuickStopActive => 0x0007,
            Self::FaultReactionActive => 0x000F,
            Self::Fault => 0x0008,
        }
    }

    /// `true` in Fault and Fault reaction active.
    pub const fn is_fault(self) -> bool {
        matches!(self, Self::Fault | Self::FaultReactionActive)
    }

    /// Standard name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::NotReadyToSwitchOn => "Not ready to switch on",
            Self::SwitchOnDisabled => "Switch on disabled",
            Self::ReadyToSwitchOn => "Ready to switch on",
            Self::SwitchedOn => "Switched on",
            Self::OperationEnabled => "Operation enabled",
            Self::QuickStopActive => "Quick stop active",
            Self::FaultReactionActive => "Fault reaction active",
            Self::Fault => "Fault",
        }
    }
}

impl fmt::Display for PowerState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Where the host wants the drive to go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PowerTarget {
    /// Operation enabled (torque on).
    OperationEnabled,
    /// Switch on disabled (power stage off).
    SwitchOnDisabled,
}

/// How far the drive is from the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Progress {
    /// Target reached; keep sending the controlword to hold it.
    Reached,
    /// A transition was commanded.
    Transitioning,
    /// The drive moves on its own (initialising, fault reaction); nothing to command.
    WaitingForDrive,
}

/// The controlword to send this cycle and what it achieves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ControlwordStep {
    /// Controlword to put in RPDO / 0x6040.
    pub controlword: u16,
    /// Progress towards the target.
    pub progress: Progress,
}

const fn step(controlword: u16, progress: Progress) -> ControlwordStep {
    ControlwordStep {
        controlword,
        progress,
    }
}

/// Host side: the controlword that moves a drive in `current` one step towards `target`.
/// `last_sent` is the previous cycle's controlword, needed for the rising edge of fault
/// reset (if its bit 7 is still set, bit 7 is first cleared).
///
/// Enable: Fault -> fault reset (0x0080), Switch on disabled -> shutdown (0x0006),
/// Ready -> switch on (0x0007), Switched on -> enable operation (0x000F); Quick stop
/// active -> disable voltage first (works whatever 0x605A says). Disable: disable voltage
/// (0x0000) from every state; Fault counts as reached (power stage off, fault kept).
pub const fn next_controlword(
    current: PowerState,
    target: PowerTarget,
    last_sent: u16,
) -> ControlwordStep {
    use PowerState as S;
    match target {
        PowerTarget::SwitchOnDisabled => match current {
            S::SwitchOnDisabled | S::Fault => step(CW_DISABLE_VOLTAGE, Progress::Reached),
            S::NotReadyToSwitchOn | S::FaultReactionActive => {
                step(CW_DISABLE_VOLTAGE, Progress::WaitingForDrive)
            }
            _ => step(CW_DISABLE_VOLTAGE, Progress::Transitioning),
        },
        PowerTarget::OperationEnabled => match current {
            S::NotReadyToSwitchOn | S::FaultReactionActive => {
                step(CW_DISABLE_VOLTAGE, Progress::WaitingForDrive)
            }
            S::Fault if last_sent & CW_FAULT_RESET != 0 => {
                step(CW_DISABLE_VOLTAGE, Progress::Transitioning)
            }
            S::Fault => step(CW_FAULT_RESET, Progress::Transitioning),
            S::SwitchOnDisabled => step(CW_SHUTDOWN, Progress::Transitioning),
            S::ReadyToSwitchOn => step(CW_SWITCH_ON, Progress::Transitioning),
            S::SwitchedOn => step(CW_ENABLE_OPERATION, Progress::Transitioning),
            S::OperationEnabled => step(CW_ENABLE_OPERATION, Progress::Reached),
            S::QuickStopActive => step(CW_DISABLE_VOLTAGE, Progress::Transitioning),
        },
    }
}

/// A controlword command (bits 0-3 and 7), as a drive decodes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlCommand {
    /// `0xxx x110`.
    Shutdown,
    /// `0xxx 0111`: switch on, or disable operation in Operation enabled.
    SwitchOn,
    /// `0xxx 1111`.
    EnableOperation,
    /// `0xxx xx0x`.
    DisableVoltage,
    /// `0xxx x01x`.
    QuickStop,
    /// Rising edge of bit 7.
    FaultReset,
    /// Bit 7 held high without an edge: no command.
    None,
}

/// Drive side: decode controlword `cw` (with the previous one for the bit-7 edge).
pub const fn decode_controlword(prev_cw: u16, cw: u16) -> ControlCommand {
    if cw & 0x0080 != 0 {
        return if prev_cw & 0x0080 == 0 {
            ControlCommand::FaultReset
        } else {
            ControlCommand::None
        };
    }
    if cw & 0x0002 == 0 {
        ControlCommand::DisableVoltage
    } else if cw & 0x0004 == 0 {
        ControlCommand::QuickStop
    } else if cw & 0x0001 == 0 {
        ControlCommand::Shutdown
    } else if cw & 0x0008 == 0 {
        ControlCommand::SwitchOn
    } else {
        ControlCommand::EnableOperation
    }
}

/// Events inside a drive that move the state machine without a controlword.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DriveEvent {
    /// Initialisation finished (transition 1).
    InitDone,
    /// A fault was detected (transition 13).
    FaultDetected,
    /// The fault reaction finished (transition 14).
    FaultReactionDone,
    /// The quick stop ramp finished (transition 12, quick stop option 1..=4).
    QuickStopDone,
}

/// `true` if quick stop option code (0x605A) `code` stays in Quick stop active after the
/// stop (5..=8) rather than going to Switch on disabled.
pub const fn quick_stop_holds(code: i16) -> bool {
    matches!(code, 5..=8)
}

/// Drive side: the state after receiving controlword `cw` (previous `prev_cw`) in
/// `state`. `quick_stop_option` is object 0x605A; it decides whether enable operation
/// leaves Quick stop active (transition 16, codes 5..=8).
///
/// Commands with bit 7 set other than the fault-reset edge are ignored. Enable operation
/// in Ready to switch on goes straight to Operation enabled (transitions 3 + 4).
pub const fn drive_transition(
    state: PowerState,
    prev_cw: u16,
    cw: u16,
    quick_stop_option: i16,
) -> PowerState {
    use ControlCommand as C;
    use PowerState as S;
    let cmd = decode_controlword(prev_cw, cw);
    match (state, cmd) {
        (S::Fault, C::FaultReset) => S::SwitchOnDisabled, // 15
        (S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn, _) => state,
        (_, C::None | C::FaultReset) => state,
        (S::SwitchOnDisabled, C::Shutdown) => S::ReadyToSwitchOn, // 2
        (S::SwitchOnDisabled, _) => state,
        (S::ReadyToSwitchOn, C::SwitchOn) => S::SwitchedOn, // 3
        (S::ReadyToSwitchOn, C::EnableOperation) => S::OperationEnabled, // 3 + 4
        (S::ReadyToSwitchOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled, // 7
        (S::ReadyToSwitchOn, C::Shutdown) => state,
        (S::SwitchedOn, C::EnableOperation) => S::OperationEnabled, // 4
        (S::SwitchedOn, C::Shutdown) => S::ReadyToSwitchOn,         // 6
        (S::SwitchedOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled, // 10
        (S::SwitchedOn, C::SwitchOn) => state,
        (S::OperationEnabled, C::SwitchOn) => S::SwitchedOn, // 5 (disable operation)
        (S::OperationEnabled, C::Shutdown) => S::ReadyToSwitchOn, // 8
        (S::OperationEnabled, C::DisableVoltage) => S::SwitchOnDisabled, // 9
        (S::OperationEnabled, C::QuickStop) => S::QuickStopActive, // 11
        (S::OperationEnabled, C::EnableOperation) => state,
        (S::QuickStopActive, C::DisableVoltage) => S::SwitchOnDisabled, // 12
        (S::QuickStopActive, C::EnableOperation) if quick_stop_holds(quick_stop_option) => {
            S::OperationEnabled // 16
        }
        (S::QuickStopActive, _) => state,
    }
}

/// Drive side: the state after internal `event` in `state`.
pub const fn drive_event(
    state: PowerState,
    event: DriveEvent,
    quick_stop_option: i16,
) -> PowerState {
    use PowerState as S;
    match (state, event) {
        (S::NotReadyToSwitchOn, DriveEvent::InitDone) => S::SwitchOnDisabled,
        (S::Fault | S::FaultReactionActive, DriveEvent::FaultDetected) => state,
        (_, DriveEvent::FaultDetected) => S::FaultReactionActive,
        (S::FaultReactionActive, DriveEvent::FaultReactionDone) => S::Fault,
        (S::QuickStopActive, DriveEvent::QuickStopDone) if !quick_stop_holds(quick_stop_option) => {
            S::SwitchOnDisabled
        }
        _ => state,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PowerState as S;

    const ALL: [PowerState; 8] = [
        S::NotReadyToSwitchOn,
        S::SwitchOnDisabled,
        S::ReadyToSwitchOn,
        S::SwitchedOn,
        S::OperationEnabled,
        S::QuickStopActive,
        S::FaultReactionActive,
        S::Fault,
    ];

    #[test]
    fn statusword_examples() {
        // 0x0250: & 0x4F = 0x40 -> switch on disabled (bit 9 remote, bit 4 voltage)
        assert_eq!(PowerState::from_statusword(0x0250), Ok(S::SwitchOnDisabled));
        // 0x0231: & 0x4F = 0x01 (no 4F match), & 0x6F = 0x21 -> ready to switch on
        assert_eq!(PowerState::from_statusword(0x0231), Ok(S::ReadyToSwitchOn));
        // 0x0233: & 0x6F = 0x23 -> switched on
        assert_eq!(PowerState::from_statusword(0x0233), Ok(S::SwitchedOn));
        // 0x0237: & 0x6F = 0x27 -> operation enabled
        assert_eq!(PowerState::from_statusword(0x0237), Ok(S::OperationEnabled));
        // 0x0217: & 0x6F = 0x07 -> quick stop active (bit 5 clear)
        assert_eq!(PowerState::from_statusword(0x0217), Ok(S::QuickStopActive));
        // 0x021F: & 0x4F = 0x0F -> fault reaction active
        assert_eq!(
            PowerState::from_statusword(0x021F),
            Ok(S::FaultReactionActive)
        );
        // 0x0218: & 0x4F = 0x08 -> fault; 0x0238 too (bit 5 is don't care in fault)
        assert_eq!(PowerState::from_statusword(0x0218), Ok(S::Fault));
        assert_eq!(PowerState::from_statusword(0x0238), Ok(S::Fault));
        // 0x0000 -> not ready to switch on
        assert_eq!(
            PowerState::from_statusword(0x0000),
            Ok(S::NotReadyToSwitchOn)
        );
        // 0x0001: & 0x4F = 0x01, & 0x6F = 0x01 -> undefined
        assert_eq!(
            PowerState::from_statusword(0x0001),
            Err(StatuswordDecodeError::Undefined(0x0001))
        );
        // 0x0060: & 0x4F = 0x40 -> switch on disabled
        assert_eq!(PowerState::from_statusword(0x0060), Ok(S::SwitchOnDisabled));
    }

    #[test]
    fn every_statusword_decodes_to_at_most_one_state_and_bits_round_trip() {
        for s in ALL {
            assert_eq!(PowerState::from_statusword(s.statusword_bits()), Ok(s));
            let with_extras = s.statusword_bits() | SW_VOLTAGE_ENABLED | SW_REMOTE | SW_WARNING;
            assert_eq!(PowerState::from_statusword(with_extras), Ok(s));
        }
        let mut defined = 0u32;
        for sw in 0..=u16::MAX {
            let m4 = [0x00u16, 0x40, 0x0F, 0x08]
                .iter()
                .filter(|&&p| sw & 0x4F == p)
                .count();
            let m6 = [0x21u16, 0x23, 0x27, 0x07]
                .iter()
                .filter(|&&p| sw & 0x6F == p)
                .count();
            assert!(m4 + m6 <= 1, "{sw:#06x} matches several patterns");
            assert_eq!(PowerState::from_statusword(sw).is_ok(), m4 + m6 == 1);
            defined += u32::from(m4 + m6 == 1);
        }
        // 0x4F patterns fix 5 bits (2^11 each), 0x6F patterns fix 6 bits (2^10 each)
        assert_eq!(defined, 4 * 2048 + 4 * 1024);
    }

    #[test]
    fn controlword_values() {
        assert_eq!(
            [
                CW_SHUTDOWN,
                CW_SWITCH_ON,
                CW_ENABLE_OPERATION,
                CW_DISABLE_VOLTAGE,
                CW_QUICK_STOP,
                CW_DISABLE_OPERATION,
                CW_FAULT_RESET
            ],
            [0x0006, 0x0007, 0x000F, 0x0000, 0x0002, 0x0007, 0x0080]
        );
        assert_eq!(decode_controlword(0, 0x0006), ControlCommand::Shutdown);
        assert_eq!(decode_controlword(0, 0x000E), ControlCommand::Shutdown);
        assert_eq!(decode_controlword(0, 0x0007), ControlCommand::SwitchOn);
        assert_eq!(
            decode_controlword(0, 0x000F),
            ControlCommand::EnableOperation
        );
        assert_eq!(
            decode_controlword(0, 0x0000),
            ControlCommand::DisableVoltage
        );
        assert_eq!(
            decode_controlword(0, 0x000D),
            ControlCommand::DisableVoltage
        );
        assert_eq!(decode_controlword(0, 0x0002), ControlCommand::QuickStop);
        assert_eq!(decode_controlword(0, 0x000B), ControlCommand::QuickStop);
        assert_eq!(
            decode_controlword(0x0000, 0x0080),
            ControlCommand::FaultReset
        );
        assert_eq!(decode_controlword(0x0080, 0x0080), ControlCommand::None);
    }

    #[test]
    fn host_enable_steps() {
        let t = PowerTarget::OperationEnabled;
        let cw = |s| next_controlword(s, t, 0).controlword;
        assert_eq!(cw(S::Fault), 0x0080);
        assert_eq!(cw(S::SwitchOnDisabled), 0x0006);
        assert_eq!(cw(S::ReadyToSwitchOn), 0x0007);
        assert_eq!(cw(S::SwitchedOn), 0x000F);
        assert_eq!(
            next_controlword(S::OperationEnabled, t, 0x000F),
            ControlwordStep {
                controlword: 0x000F,
                progress: Progress::Reached
            }
        );
        assert_eq!(
            next_controlword(S::NotReadyToSwitchOn, t, 0).progress,
            Progress::WaitingForDrive
        );
        // fault reset needs a rising edge: bit 7 still high from last cycle -> clear first
        assert_eq!(next_controlword(S::Fault, t, 0x0080).controlword, 0x0000);
        assert_eq!(cw(S::QuickStopActive), 0x0000);
    }

    #[test]
    fn host_disable_steps() {
        let t = PowerTarget::SwitchOnDisabled;
        for s in ALL {
            let st = next_controlword(s, t, 0x000F);
            assert_eq!(st.controlword, 0x0000, "{s}");
            let expect = match s {
                S::SwitchOnDisabled | S::Fault => Progress::Reached,
                S::NotReadyToSwitchOn | S::FaultReactionActive => Progress::WaitingForDrive,
                _ => Progress::Transitioning,
            };
            assert_eq!(st.progress, expect, "{s}");
        }
    }

    #[test]
    fn drive_transitions_table() {
        let q = 2; // quick stop option: ramp, then switch on disabled
        let t = |s, cw| drive_transition(s, 0, cw, q);
        assert_eq!(t(S::SwitchOnDisabled, CW_SHUTDOWN), S::ReadyToSwitchOn); // 2
        assert_eq!(t(S::ReadyToSwitchOn, CW_SWITCH_ON), S::SwitchedOn); // 3
        assert_eq!(
            t(S::ReadyToSwitchOn, CW_ENABLE_OPERATION),
            S::OperationEnabled
        ); // 3+4
        assert_eq!(t(S::SwitchedOn, CW_ENABLE_OPERATION), S::OperationEnabled); // 4
        assert_eq!(t(S::OperationEnabled, CW_DISABLE_OPERATION), S::SwitchedOn); // 5
        assert_eq!(t(S::SwitchedOn, CW_SHUTDOWN), S::ReadyToSwitchOn); // 6
        assert_eq!(t(S::ReadyToSwitchOn, CW_QUICK_STOP), S::SwitchOnDisabled); // 7
        assert_eq!(
            t(S::ReadyToSwitchOn, CW_DISABLE_VOLTAGE),
            S::SwitchOnDisabled
        ); // 7
        assert_eq!(t(S::OperationEnabled, CW_SHUTDOWN), S::ReadyToSwitchOn); // 8
        assert_eq!(
            t(S::OperationEnabled, CW_DISABLE_VOLTAGE),
            S::SwitchOnDisabled
        ); // 9
        assert_eq!(t(S::SwitchedOn, CW_QUICK_STOP), S::SwitchOnDisabled); // 10
        assert_eq!(t(S::OperationEnabled, CW_QUICK_STOP), S::QuickStopActive); // 11
        assert_eq!(
            t(S::QuickStopActive, CW_DISABLE_VOLTAGE),
            S::SwitchOnDisabled
        ); // 12
        assert_eq!(t(S::Fault, CW_FAULT_RESET), S::SwitchOnDisabled); // 15
                                                                      // no edge, no reset
        assert_eq!(drive_transition(S::Fault, 0x80, 0x80, q), S::Fault);
        // transition 16 only with quick stop option 5..=8
        assert_eq!(
            t(S::QuickStopActive, CW_ENABLE_OPERATION),
            S::QuickStopActive
        );
        assert_eq!(
            drive_transition(S::QuickStopActive, 0, CW_ENABLE_OPERATION, 6),
            S::OperationEnabled
        );
        // invalid commands keep the state
        assert_eq!(
            t(S::SwitchOnDisabled, CW_ENABLE_OPERATION),
            S::SwitchOnDisabled
        );
        assert_eq!(t(S::NotReadyToSwitchOn, CW_SHUTDOWN), S::NotReadyToSwitchOn);
        assert_eq!(
            t(S::FaultReactionActive, CW_FAULT_RESET),
            S::FaultReactionActive
        );
        assert_eq!(t(S::OperationEnabled, 0x008F), S::OperationEnabled);
    }

    #[test]
    fn drive_events() {
        assert_eq!(
            drive_event(S::NotReadyToSwitchOn, DriveEvent::InitDone, 2),
            S::SwitchOnDisabled
        );
        for s in ALL {
            let after = drive_event(s, DriveEvent::FaultDetected, 2);
            let expect = if s == S::Fault {
                S::Fault
            } else {
                S::FaultReactionActive
            };
            assert_eq!(after, expect, "{s}");
        }
        assert_eq!(
            drive_event(S::FaultReactionActive, DriveEvent::FaultReactionDone, 2),
            S::Fault
        );
        assert_eq!(
            drive_event(S::QuickStopActive, DriveEvent::QuickStopDone, 2),
            S::SwitchOnDisabled
        );
        assert_eq!(
            drive_event(S::QuickStopActive, DriveEvent::QuickStopDone, 6),
            S::QuickStopActive
        );
        assert_eq!(
            drive_event(S::SwitchedOn, DriveEvent::InitDone, 2),
            S::SwitchedOn
        );
    }

    #[test]
    fn host_and_drive_reach_enable_and_disable_from_every_state() {
        for start in ALL {
            for target in [PowerTarget::OperationEnabled, PowerTarget::SwitchOnDisabled] {
                let mut s = start;
                let mut last = 0x0080; // worst case: bit 7 left high
                let mut reached = false;
                for _ in 0..8 {
                    // the drive finishes its autonomous transitions
                    s = drive_event(s, DriveEvent::InitDone, 2);
                    s = drive_event(s, DriveEvent::FaultReactionDone, 2);
                    let st = next_controlword(s, target, last);
                    if st.progress == Progress::Reached {
                        reached = true;
                        break;
                    }
                    s = drive_transition(s, last, st.controlword, 2);
                    last = st.controlword;
                }
                assert!(reached, "{start} -> {target:?} stuck in {s}");
                let want = match target {
                    PowerTarget::OperationEnabled => vec![S::OperationEnabled],
                    PowerTarget::SwitchOnDisabled => vec![S::SwitchOnDisabled, S::Fault],
                };
                assert!(want.contains(&s), "{start} -> {target:?} ended in {s}");
            }
        }
    }
}
