//! What the daemon and its readers agree on, one definition each: the operating
//! [`Mode`] and its numbers, the [`fault`] bits (the real-time loop latches them, the
//! shared-memory samples carry them, `rtobctl` and the Python reader name them), and
//! [`MAX_AXES`] and [`MAX_ARMS`], the most axes and arms one daemon drives and one sample
//! carries.

/// The most axes one daemon drives: the configuration refuses more, the real-time
/// loop's per-cycle scratch and the shared-memory samples hold this many. 64 is the
/// width of the faulted-axis mask (bit `k` = axis `k`), and covers a whole console: two
/// master arms of 8 axes (7 joints and the grip) and four slave arms of 7.
pub const MAX_AXES: usize = 64;

/// The most `[[arm]]`s one daemon drives: the configuration refuses more, and the
/// estimate sample carries one tip wrench per arm.
pub const MAX_ARMS: usize = 8;

/// The most CAN buses one daemon serves in its cycle (a console: one or two per arm).
pub const MAX_BUSES: usize = 8;

const _: () = assert!(
    MAX_AXES <= u64::BITS as usize,
    "the faulted-axis mask is a u64"
);

/// Operating mode, as carried in the `mode` field of the shared-memory samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Mode {
    /// Drives disabled or not commanded.
    Idle = 0,
    /// Gravity hold: each joint holds position against gravity.
    Hold = 1,
    /// Master/slave bilateral control.
    Bilateral = 2,
    /// Identification run (friction, gravity, inertia).
    Identify = 3,
    /// A fault stopped the joints; see `fault_flags`.
    FaultStop = 4,
}

impl Mode {
    /// All modes, in wire-value order.
    pub const ALL: [Mode; 5] = [
        Mode::Idle,
        Mode::Hold,
        Mode::Bilateral,
        Mode::Identify,
        Mode::FaultStop,
    ];

    /// The wire value.
    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    /// The mode for a wire value, `None` for an unknown value.
    pub const fn from_u32(value: u32) -> Option<Mode> {
        match value {
            0 => Some(Mode::Idle),
            1 => Some(Mode::Hold),
            2 => Some(Mode::Bilateral),
            3 => Some(Mode::Identify),
            4 => Some(Mode::FaultStop),
            _ => None,
        }
    }

    /// Lower-case name, as used in logs and recordings.
    pub const fn name(self) -> &'static str {
        match self {
            Mode::Idle => "idle",
            Mode::Hold => "hold",
            Mode::Bilateral => "bilateral",
            Mode::Identify => "identify",
            Mode::FaultStop => "fault-stop",
        }
    }
}

/// Fault flag bits: what the real-time loop latches and every sample carries in
/// `fault_flags`. Several may be set. Bit 8 is reserved (commands at the current limit
/// are clamped and counted, never a fault); bits above [`fault::ALL`] are zero.
pub mod fault {
    /// No fresh feedback from a drive for `feedback-missing-cycles` cycles.
    pub const FEEDBACK_LOST: u32 = 1 << 0;
    /// A drive's CANopen heartbeat stopped.
    pub const HEARTBEAT_LOST: u32 = 1 << 1;
    /// The drive reports a fault: statusword Fault, an EMCY, or an MIT error code.
    pub const DRIVE_FAULT: u32 = 1 << 2;
    /// The CAN controller went bus-off.
    pub const BUS_OFF: u32 = 1 << 3;
    /// A NaN or infinity appeared in feedback, estimates or commands.
    pub const NON_FINITE: u32 = 1 << 4;
    /// Position feedback jumped by more than is believable between two samples.
    pub const POSITION_JUMP: u32 = 1 << 5;
    /// A joint left its position limits.
    pub const LIMIT_POSITION: u32 = 1 << 6;
    /// A joint exceeded its velocity limit.
    pub const LIMIT_VELOCITY: u32 = 1 << 7;
    /// The loop lost its timing: `overrun-storm-cycles` overruns in a row.
    pub const OVERRUN_STORM: u32 = 1 << 9;
    /// Emergency stop requested (operator or hardware input).
    pub const ESTOP: u32 = 1 << 10;
    /// Commands to the drives could not be sent in several cycles in a row.
    pub const SEND_FAILED: u32 = 1 << 11;
    /// A drive did not reach Operation Enabled within its grace time after enabling.
    pub const ENABLE_TIMEOUT: u32 = 1 << 12;
    /// A drive that was in Operation Enabled left it without the host asking (its own
    /// quick stop or safe-torque-off input, an internal reaction, a statusword that no
    /// longer decodes): its joint has lost torque, so every axis stops.
    pub const DRIVE_DISABLED: u32 = 1 << 13;

    /// Every defined bit: its wire name (logs, recordings, the Python reader) and what
    /// an operator reads, lowest bit first.
    pub const NAMES: [(u32, &str, &str); 13] = [
        (FEEDBACK_LOST, "FEEDBACK_LOST", "feedback lost"),
        (HEARTBEAT_LOST, "HEARTBEAT_LOST", "drive heartbeat lost"),
        (DRIVE_FAULT, "DRIVE_FAULT", "drive fault"),
        (BUS_OFF, "BUS_OFF", "CAN bus-off"),
        (NON_FINITE, "NON_FINITE", "non-finite value"),
        (POSITION_JUMP, "POSITION_JUMP", "position jump"),
        (LIMIT_POSITION, "LIMIT_POSITION", "position limit"),
        (LIMIT_VELOCITY, "LIMIT_VELOCITY", "velocity limit"),
        (OVERRUN_STORM, "OVERRUN_STORM", "overrun storm"),
        (ESTOP, "ESTOP", "emergency stop"),
        (SEND_FAILED, "SEND_FAILED", "CAN send failed"),
        (
            ENABLE_TIMEOUT,
            "ENABLE_TIMEOUT",
            "drive did not enable in time",
        ),
        (
            DRIVE_DISABLED,
            "DRIVE_DISABLED",
            "drive left operation enabled",
        ),
    ];

    /// The union of all defined bits; any other bit is reserved and zero.
    pub const ALL: u32 = {
        let mut all = 0;
        let mut i = 0;
        while i < NAMES.len() {
            all |= NAMES[i].0;
            i += 1;
        }
        all
    };

    /// Wire names of the bits set in `flags`, lowest bit first (reserved bits ignored).
    pub fn names(flags: u32) -> impl Iterator<Item = &'static str> {
        NAMES
            .iter()
            .filter(move |(bit, _, _)| flags & bit != 0)
            .map(|&(_, name, _)| name)
    }

    /// Operator-readable descriptions of the bits set in `flags`, lowest bit first.
    pub fn descriptions(flags: u32) -> impl Iterator<Item = &'static str> {
        NAMES
            .iter()
            .filter(move |(bit, _, _)| flags & bit != 0)
            .map(|&(_, _, text)| text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_bits_are_the_documented_wire_numbers() {
        // The wire format's bit numbers, written out: a renumbering must fail here.
        let bits: Vec<u32> = fault::NAMES.iter().map(|n| n.0.trailing_zeros()).collect();
        assert_eq!(bits, [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13]);
        assert_eq!(fault::ALL, 0x3EFF);
        assert_eq!(
            fault::names(fault::DRIVE_FAULT | fault::ESTOP | 1 << 8 | 1 << 20).collect::<Vec<_>>(),
            ["DRIVE_FAULT", "ESTOP"]
        );
        assert_eq!(
            fault::descriptions(fault::BUS_OFF | fault::SEND_FAILED).collect::<Vec<_>>(),
            ["CAN bus-off", "CAN send failed"]
        );
    }

    #[test]
    fn modes_round_trip_through_their_wire_values() {
        for m in Mode::ALL {
            assert_eq!(Mode::from_u32(m.as_u32()), Some(m));
        }
        assert_eq!(Mode::from_u32(5), None);
        assert_eq!(Mode::FaultStop.as_u32(), 4);
    }
}
