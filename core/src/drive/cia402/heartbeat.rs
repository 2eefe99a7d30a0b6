//! Heartbeat (CiA 301): id `0x700 + node`, one byte with the producer's NMT state, and a
//! pure heartbeat consumer (time is passed in, microseconds on any monotonic clock).

use super::{expect_cob, NodeId, COB_HEARTBEAT};
use crate::drive::{CanFrame, FrameDecodeError};

/// NMT state reported in a heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum NmtState {
    /// 0x00 boot-up (sent once after initialisation).
    BootUp = 0x00,
    /// 0x04 stopped.
    Stopped = 0x04,
    /// 0x05 operational (PDOs active).
    Operational = 0x05,
    /// 0x7F pre-operational (SDO only).
    PreOperational = 0x7F,
}

impl NmtState {
    /// The state byte.
    pub const fn byte(self) -> u8 {
        self as u8
    }

    /// State from its byte (bit 7, the node-guarding toggle bit, must be 0).
    pub const fn from_byte(b: u8) -> Result<Self, FrameDecodeError> {
        match b {
            0x00 => Ok(Self::BootUp),
            0x04 => Ok(Self::Stopped),
            0x05 => Ok(Self::Operational),
            0x7F => Ok(Self::PreOperational),
            other => Err(FrameDecodeError::InvalidValue(other as u32)),
        }
    }
}

/// Heartbeat frame of `node` in `state`: id `0x700 + node`, `[state]`.
pub fn encode_heartbeat(node: NodeId, state: NmtState) -> CanFrame {
    CanFrame::from_valid(node.cob_id(COB_HEARTBEAT), &[state.byte()])
}

/// Decode the heartbeat of `node` (exactly 1 byte).
pub fn decode_heartbeat(frame: &CanFrame, node: NodeId) -> Result<NmtState, FrameDecodeError> {
    expect_cob(frame, COB_HEARTBEAT, node)?;
    NmtState::from_byte(frame.expect_len(1)?[0])
}

/// What a [`HeartbeatConsumer`] knows about its producer at a given time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeartbeatStatus {
    /// No heartbeat received yet (monitoring starts with the first one, CiA 301).
    NotSeen,
    /// Last heartbeat at most `timeout` ago, with the state it reported.
    Alive(NmtState),
    /// More than `timeout` since the last heartbeat; the last state it reported.
    Lost(NmtState),
}

/// Pure heartbeat consumer for one producer node.
///
/// Not latching: a heartbeat after `Lost` makes the producer `Alive` again; latch in
/// the caller if a loss must stay a fault. A boot-up after `Alive` means the node reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeartbeatConsumer {
    node: NodeId,
    timeout_us: u64,
    last: Option<(u64, NmtState)>,
}

impl HeartbeatConsumer {
    /// Watch `node`; it is lost once more than `timeout_us` microseconds pass without a
    /// heartbeat (typically 1.5-2x the producer heartbeat time).
    pub const fn new(node: NodeId, timeout_us: u64) -> Self {
        Self {
            node,
            timeout_us,
            last: None,
        }
    }

    /// The watched node.
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Feed a received frame at time `now_us`. Frames that are not a valid heartbeat of the
    /// watched node are rejected and change nothing.
    pub fn observe(&mut self, now_us: u64, frame: &CanFrame) -> Result<NmtState, FrameDecodeError> {
        let state = decode_heartbeat(frame, self.node)?;
        self.last = Some((now_us, state));
        Ok(state)
    }

    /// Time of the last accepted heartbeat, microseconds.
    pub fn last_seen_us(&self) -> Option<u64> {
        self.last.map(|(t, _)| t)
    }

    /// Status at time `now_us`. A `now_us` earlier than the last heartbeat (clock
    /// confusion) counts as zero elapsed time.
    pub fn status(&self, now_us: u64) -> HeartbeatStatus {
        match self.last {
            None => HeartbeatStatus::NotSeen,
            Some((t, s)) if now_us.saturating_sub(t) > self.timeout_us => HeartbeatStatus::Lost(s),
            Some((_, s)) => HeartbeatStatus::Alive(s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn heartbeat_exact_bytes() {
        // node 5 operational: id 0x700 + 5 = 0x705, [0x05]
        let f = encode_heartbeat(n(5), NmtState::Operational);
        assert_eq!((f.id(), f.data()), (0x705, &[0x05u8][..]));
        // boot-up of node 127: 0x77F, [0x00]; pre-operational 0x7F; stopped 0x04
        assert_eq!(encode_heartbeat(n(127), NmtState::BootUp).id(), 0x77F);
        assert_eq!(encode_heartbeat(n(1), NmtState::BootUp).data(), &[0x00]);
        assert_eq!(
            encode_heartbeat(n(1), NmtState::PreOperational).data(),
            &[0x7F]
        );
        assert_eq!(encode_heartbeat(n(1), NmtState::Stopped).data(), &[0x04]);
    }

    #[test]
    fn heartbeat_round_trip_and_rejections() {
        for s in [
            NmtState::BootUp,
            NmtState::Stopped,
            NmtState::Operational,
            NmtState::PreOperational,
        ] {
            assert_eq!(decode_heartbeat(&encode_heartbeat(n(9), s), n(9)), Ok(s));
        }
        let f = CanFrame::new(0x709, &[0x05, 0x00]).unwrap();
        assert_eq!(
            decode_heartbeat(&f, n(9)),
            Err(FrameDecodeError::WrongLength {
                expected: 1,
                got: 2
            })
        );
        // 0x85 = operational with toggle bit: not a heartbeat value
        let f = CanFrame::new(0x709, &[0x85]).unwrap();
        assert_eq!(
            decode_heartbeat(&f, n(9)),
            Err(FrameDecodeError::InvalidValue(0x85))
        );
        let f = CanFrame::new(0x70A, &[0x05]).unwrap();
        assert_eq!(
            decode_heartbeat(&f, n(9)),
            Err(FrameDecodeError::WrongNode {
                expected: 9,
                got: 10
            })
        );
        let f = CanFrame::new(0x189, &[0x05]).unwrap();
        assert_eq!(
            decode_heartbeat(&f, n(9)),
            Err(FrameDecodeError::UnknownId(0x189))
        );
    }

    #[test]
    fn consumer_alive_then_lost_then_alive() {
        let mut c = HeartbeatConsumer::new(n(3), 150_000);
        assert_eq!(c.status(0), HeartbeatStatus::NotSeen);
        let hb = encode_heartbeat(n(3), NmtState::Operational);
        assert_eq!(c.observe(1_000_000, &hb), Ok(NmtState::Operational));
        assert_eq!(c.last_seen_us(), Some(1_000_000));
        assert_eq!(
            c.status(1_000_000),
            HeartbeatStatus::Alive(NmtState::Operational)
        );
        // exactly at the timeout: still alive; one microsecond later: lost
        assert_eq!(
            c.status(1_150_000),
            HeartbeatStatus::Alive(NmtState::Operational)
        );
        assert_eq!(
            c.status(1_150_001),
            HeartbeatStatus::Lost(NmtState::Operational)
        );
        // a time before the last heartbeat is not a loss
        assert_eq!(
            c.status(999_000),
            HeartbeatStatus::Alive(NmtState::Operational)
        );
        // boot-up after a loss: alive again, reporting the reset
        let boot = encode_heartbeat(n(3), NmtState::BootUp);
        assert_eq!(c.observe(2_000_000, &boot), Ok(NmtState::BootUp));
        assert_eq!(
            c.status(2_100_000),
            HeartbeatStatus::Alive(NmtState::BootUp)
        );
    }

    #[test]
    fn consumer_ignores_foreign_and_bad_frames() {
        let mut c = HeartbeatConsumer::new(n(3), 100);
        let other = encode_heartbeat(n(4), NmtState::Operational);
        assert!(c.observe(10, &other).is_err());
        let bad = CanFrame::new(0x703, &[]).unwrap();
        assert!(c.observe(10, &bad).is_err());
        assert_eq!(c.status(10), HeartbeatStatus::NotSeen);
        assert_eq!(c.node(), n(3));
    }
}
