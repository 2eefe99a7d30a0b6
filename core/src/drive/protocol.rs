//! The [`DriveProtocol`] trait: what cycle code needs from any drive, whatever its wire
//! protocol, and the small fixed-capacity types it returns (no allocation per cycle).

use super::cia402::emcy::Emcy;
use super::cia402::heartbeat::NmtState;
use super::cia402::sdo::SdoResponse;
use super::{CanFrame, FrameBuildError, FrameDecodeError};

/// Whose clock the drives' samples follow, and so how the host counts the time between
/// two samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum DriveClock {
    /// Real drives: they sample when the SYNC (or command) reaches them, so the time
    /// between two samples is the host's time between the two exchanges, in whole
    /// periods (more than one after an overrun).
    #[default]
    Wall,
    /// Simulated drives whose time advances exactly one period per SYNC received
    /// (vcan-sim `clock = "sync-locked"`): the time between two samples is the number
    /// of exchanges between them, whatever the host's clock says, and the cycle waits
    /// for the drives' answers (up to 250 ms) rather than closing the loop without
    /// them: the loop is then the lockstep loop, however slow the host.
    SyncLocked,
}

/// Which wire protocol an axis speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ProtocolKind {
    /// CANopen CiA 402, cyclic synchronous torque (mode 10), SYNC + RPDO1/TPDO1 (+ TPDO2
    /// with the standard mapping, see `cia402::startup::CstPdoMapping`).
    Cia402Cst,
    /// MIT mode, CubeMars AK series (reply: `data[0]` = motor id, 6 or 8 bytes).
    MitCubeMars,
    /// MIT mode, Damiao DM series (reply: 8 bytes, `data[0]` = id low nibble | status << 4).
    MitDamiao,
}

/// What the host wants from the power stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PowerRequest {
    /// Bring the drive to torque-following (clearing a fault on the way).
    Enable,
    /// Power stage off.
    Disable,
}

/// Protocol-independent drive status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AxisStatus {
    /// Nothing received yet (or the last status was undecodable).
    Unknown,
    /// Power stage off.
    Disabled,
    /// On the way to enabled.
    Enabling,
    /// Torque follows the command.
    Enabled,
    /// The drive reports a fault.
    Fault,
}

/// Latest feedback of one axis, in SI units at the drive's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Position, rad.
    pub position_rad: f64,
    /// Velocity, rad/s.
    pub velocity_rad_s: f64,
    /// Measured / estimated torque, N*m.
    pub torque_nm: f64,
    /// Status.
    pub status: AxisStatus,
    /// `true` while the drive reports a fault.
    pub fault: bool,
    /// Protocol status word: CiA 402 statusword, Damiao status nibble, 0 for CubeMars.
    pub raw_status: u16,
    /// Feedback frames consumed so far (wrapping); lets the caller detect staleness.
    pub updates: u32,
    /// Frames that carried a new position (wrapping): a cycle whose only fresh frame was,
    /// say, the velocity PDO must not read its old position as new.
    pub position_updates: u32,
}

impl Feedback {
    /// Zero feedback with status [`AxisStatus::Unknown`].
    pub const UNKNOWN: Self = Self {
        position_rad: 0.0,
        velocity_rad_s: 0.0,
        torque_nm: 0.0,
        status: AxisStatus::Unknown,
        fault: false,
        raw_status: 0,
        updates: 0,
        position_updates: 0,
    };
}

/// The torque command range an axis accepts, N*m (`min_nm < 0 < max_nm` normally).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueRange {
    /// Most negative torque, N*m.
    pub min_nm: f64,
    /// Most positive torque, N*m.
    pub max_nm: f64,
}

impl TorqueRange {
    /// `true` if `torque_nm` is finite and within the range.
    pub fn contains(&self, torque_nm: f64) -> bool {
        torque_nm.is_finite() && torque_nm >= self.min_nm && torque_nm <= self.max_nm
    }

    /// `torque_nm` clamped into the range; NaN becomes 0 N*m clamped into the range.
    /// Never panics, even for a hand-built range with `min_nm > max_nm` (then `max_nm`).
    pub fn clamp(&self, torque_nm: f64) -> f64 {
        let t = if torque_nm.is_nan() { 0.0 } else { torque_nm };
        t.max(self.min_nm).min(self.max_nm)
    }

    /// Check a command: `Ok(torque_nm)` or the typed error.
    pub fn check(&self, torque_nm: f64) -> Result<f64, CommandEncodeError> {
        if !torque_nm.is_finite() {
            Err(CommandEncodeError::NonFiniteTorque)
        } else if torque_nm < self.min_nm || torque_nm > self.max_nm {
            Err(CommandEncodeError::TorqueOutOfRange {
                torque_nm,
                min_nm: self.min_nm,
                max_nm: self.max_nm,
            })
        } else {
            Ok(torque_nm)
        }
    }
}

/// Why a cycle command could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CommandEncodeError {
    /// The torque command is NaN or infinite.
    #[error("torque command is not finite")]
    NonFiniteTorque,
    /// The torque command is outside the axis's [`TorqueRange`].
    #[error("torque command {torque_nm} N*m outside [{min_nm}, {max_nm}] N*m")]
    TorqueOutOfRange {
        /// Commanded torque, N*m.
        torque_nm: f64,
        /// Lower limit, N*m.
        min_nm: f64,
        /// Upper limit, N*m.
        max_nm: f64,
    },
    /// The frame could not be built (configuration error).
    #[error("command frame: {0}")]
    Frame(FrameBuildError),
}

/// Largest number of frames one axis sends per cycle.
pub const MAX_CYCLE_FRAMES: usize = 2;

/// The frames of one cycle's command, in sending order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CycleFrames {
    frames: [CanFrame; MAX_CYCLE_FRAMES],
    len: u8,
}

impl CycleFrames {
    /// A single frame.
    pub const fn one(frame: CanFrame) -> Self {
        Self {
            frames: [frame, frame],
            len: 1,
        }
    }

    /// The frames.
    pub fn as_slice(&self) -> &[CanFrame] {
        &self.frames[..usize::from(self.len).min(MAX_CYCLE_FRAMES)]
    }
}

/// Largest number of receive ids of one axis.
pub const MAX_RX_IDS: usize = 8;

/// The CAN ids an axis wants to receive (for kernel receive filters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CanIdList {
    ids: [u32; MAX_RX_IDS],
    len: u8,
}

impl CanIdList {
    /// List of `ids` (at most [`MAX_RX_IDS`]; further ids are dropped).
    pub fn new(ids: &[u32]) -> Self {
        let n = ids.len().min(MAX_RX_IDS);
        let mut buf = [0u32; MAX_RX_IDS];
        buf[..n].copy_from_slice(&ids[..n]);
        Self {
            ids: buf,
            len: n as u8,
        }
    }

    /// The ids.
    pub fn as_slice(&self) -> &[u32] {
        &self.ids[..usize::from(self.len).min(MAX_RX_IDS)]
    }

    /// `true` if `id` is in the list.
    pub fn contains(&self, id: u32) -> bool {
        self.as_slice().contains(&id)
    }
}

/// What a consumed frame was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Consumed {
    /// Position / velocity / torque / status were updated; see [`DriveProtocol::feedback`].
    Feedback,
    /// A CANopen emergency message.
    Emergency(Emcy),
    /// A CANopen heartbeat (feed a `HeartbeatConsumer` with it for loss detection).
    Heartbeat(NmtState),
    /// An SDO response (for a configuration sequencer).
    Sdo(SdoResponse),
}

/// One axis's drive protocol, as the cycle code sees it. Implementations are pure state
/// machines: they never block, allocate, log or read a clock, and never panic.
pub trait DriveProtocol {
    /// Which protocol this is.
    fn kind(&self) -> ProtocolKind;

    /// CAN ids this axis receives (several MIT motors may share one reply id; use
    /// [`Self::owns`] to route).
    fn rx_ids(&self) -> CanIdList;

    /// `true` if `frame` is for this axis (id and, for MIT, the motor id byte).
    fn owns(&self, frame: &CanFrame) -> bool;

    /// Set the power target; the next [`Self::command_frames`] calls walk the drive there.
    fn set_power(&mut self, request: PowerRequest);

    /// The torque commands [`Self::command_frames`] accepts, N*m.
    fn torque_range(&self) -> TorqueRange;

    /// The frames of this cycle's command for target torque `torque_nm` (N*m at the drive
    /// output). The torque is checked even when the drive is not enabled; while not
    /// enabled, zero torque is sent.
    fn command_frames(&mut self, torque_nm: f64) -> Result<CycleFrames, CommandEncodeError>;

    /// Feedback frames the drive sends per cycle (CiA 402: TPDOs per SYNC; MIT: the one
    /// reply): the exchange is complete once this many arrived. Default 1.
    fn feedback_frames_per_cycle(&self) -> u8 {
        1
    }

    /// Consume one received frame. On error nothing changes.
    fn consume(&mut self, frame: &CanFrame) -> Result<Consumed, FrameDecodeError>;

    /// The latest feedback.
    fn feedback(&self) -> Feedback;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_range_check_and_clamp() {
        let r = TorqueRange {
            min_nm: -2.0,
            max_nm: 3.0,
        };
        assert_eq!(r.check(1.5), Ok(1.5));
        assert_eq!(r.check(3.0), Ok(3.0));
        assert_eq!(
            r.check(3.5),
            Err(CommandEncodeError::TorqueOutOfRange {
                torque_nm: 3.5,
                min_nm: -2.0,
                max_nm: 3.0
            })
        );
        assert_eq!(r.check(f64::NAN), Err(CommandEncodeError::NonFiniteTorque));
        assert!(!r.contains(f64::INFINITY));
        assert!(r.contains(-2.0));
        assert_eq!(r.clamp(10.0), 3.0);
        assert_eq!(r.clamp(-10.0), -2.0);
        assert_eq!(r.clamp(f64::NAN), 0.0);
        // a hand-built inverted range does not panic (f64::clamp would)
        let inverted = TorqueRange {
            min_nm: 1.0,
            max_nm: -1.0,
        };
        assert_eq!(inverted.clamp(0.0), -1.0);
        assert!(inverted.check(0.0).is_err());
    }

    #[test]
    fn fixed_capacity_lists() {
        let ids = CanIdList::new(&[1, 2, 3, 4, 5, 6, 7, 8, 9, 10]);
        assert_eq!(ids.as_slice(), &[1, 2, 3, 4, 5, 6, 7, 8]);
        assert!(ids.contains(8) && !ids.contains(9));
        let f = CanFrame::new(0x10, &[1]).unwrap();
        assert_eq!(CycleFrames::one(f).as_slice(), &[f]);
        assert!(CycleFrames::default().as_slice().is_empty());
    }
}
