//! NMT node control (COB-ID 0x000, `[command specifier, node]`, node 0 = all nodes) and
//! SYNC (COB-ID 0x080, no payload or a 1-byte counter 1..=240).

use super::{NodeId, COB_NMT, COB_SYNC};
use crate::drive::{CanFrame, FrameDecodeError};

/// NMT command specifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum NmtCommand {
    /// 0x01 start remote node (-> operational).
    Start = 0x01,
    /// 0x02 stop remote node (-> stopped).
    Stop = 0x02,
    /// 0x80 enter pre-operational.
    EnterPreOperational = 0x80,
    /// 0x81 reset node (application reset).
    ResetNode = 0x81,
    /// 0x82 reset communication.
    ResetCommunication = 0x82,
}

impl NmtCommand {
    /// The command specifier byte.
    pub const fn cs(self) -> u8 {
        self as u8
    }

    /// Command from its specifier byte.
    pub const fn from_cs(cs: u8) -> Result<Self, FrameDecodeError> {
        match cs {
            0x01 => Ok(Self::Start),
            0x02 => Ok(Self::Stop),
            0x80 => Ok(Self::EnterPreOperational),
            0x81 => Ok(Self::ResetNode),
            0x82 => Ok(Self::ResetCommunication),
            other => Err(FrameDecodeError::UnknownCommand(other)),
        }
    }
}

/// Addressee of an NMT command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtTarget {
    /// Node id 0: every node on the bus.
    All,
    /// One node.
    Node(NodeId),
}

impl NmtTarget {
    /// The node byte of the frame (0 for all).
    pub const fn byte(self) -> u8 {
        match self {
            Self::All => 0,
            Self::Node(n) => n.get(),
        }
    }

    /// `true` if a node with id `node` must obey a command sent to this target.
    pub fn addresses(self, node: NodeId) -> bool {
        match self {
            Self::All => true,
            Self::Node(n) => n == node,
        }
    }
}

/// NMT command frame: id 0x000, `[cs, node]`.
pub fn encode_nmt(command: NmtCommand, target: NmtTarget) -> CanFrame {
    CanFrame::from_valid(COB_NMT, &[command.cs(), target.byte()])
}

/// Decode an NMT command frame (id 0x000, exactly 2 bytes).
pub fn decode_nmt(frame: &CanFrame) -> Result<(NmtCommand, NmtTarget), FrameDecodeError> {
    if frame.id() != u32::from(COB_NMT) {
        return Err(FrameDecodeError::UnknownId(frame.id()));
    }
    let d = frame.expect_len(2)?;
    let command = NmtCommand::from_cs(d[0])?;
    let target = match d[1] {
        0 => NmtTarget::All,
        n => NmtTarget::Node(
            NodeId::new(n).map_err(|_| FrameDecodeError::InvalidValue(u32::from(n)))?,
        ),
    };
    Ok((command, target))
}

/// Largest SYNC counter value (CiA 301 synchronous counter overflow value, 2..=240).
pub const SYNC_COUNTER_MAX: u8 = 240;

/// Why a SYNC frame could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SyncBuildError {
    /// The counter must be 1..=240 (the value given).
    #[error("SYNC counter {0} outside 1..=240")]
    CounterOutOfRange(u8),
}

/// SYNC without counter: id 0x080, length 0.
pub fn encode_sync() -> CanFrame {
    CanFrame::from_valid(COB_SYNC, &[])
}

/// SYNC with counter `counter` (1..=240): id 0x080, `[counter]`.
pub fn encode_sync_with_counter(counter: u8) -> Result<CanFrame, SyncBuildError> {
    if counter == 0 || counter > SYNC_COUNTER_MAX {
        return Err(SyncBuildError::CounterOutOfRange(counter));
    }
    Ok(CanFrame::from_valid(COB_SYNC, &[counter]))
}

/// Decode a SYNC frame; `Ok(None)` without counter, `Ok(Some(c))` with one.
pub fn decode_sync(frame: &CanFrame) -> Result<Option<u8>, FrameDecodeError> {
    if frame.id() != u32::from(COB_SYNC) {
        return Err(FrameDecodeError::UnknownId(frame.id()));
    }
    match frame.len() {
        0 => Ok(None),
        1 => {
            let c = frame.raw_data()[0];
            if c == 0 || c > SYNC_COUNTER_MAX {
                Err(FrameDecodeError::InvalidValue(u32::from(c)))
            } else {
                Ok(Some(c))
            }
        }
        got => Err(FrameDecodeError::WrongLength { expected: 0, got }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn nmt_exact_bytes() {
        // start node 5: id 0x000, [cs = 0x01, node = 0x05]
        let f = encode_nmt(NmtCommand::Start, NmtTarget::Node(n(5)));
        assert_eq!((f.id(), f.data()), (0x000, &[0x01u8, 0x05][..]));
        // stop node 127: [0x02, 0x7F]
        let f = encode_nmt(NmtCommand::Stop, NmtTarget::Node(n(127)));
        assert_eq!(f.data(), &[0x02, 0x7F]);
        // pre-operational all: [0x80, 0x00]
        let f = encode_nmt(NmtCommand::EnterPreOperational, NmtTarget::All);
        assert_eq!(f.data(), &[0x80, 0x00]);
        // reset node all: [0x81, 0x00]; reset communication node 1: [0x82, 0x01]
        assert_eq!(
            encode_nmt(NmtCommand::ResetNode, NmtTarget::All).data(),
            &[0x81, 0x00]
        );
        assert_eq!(
            encode_nmt(NmtCommand::ResetCommunication, NmtTarget::Node(n(1))).data(),
            &[0x82, 0x01]
        );
    }

    #[test]
    fn nmt_round_trip_and_addressing() {
        for cmd in [
            NmtCommand::Start,
            NmtCommand::Stop,
            NmtCommand::EnterPreOperational,
            NmtCommand::ResetNode,
            NmtCommand::ResetCommunication,
        ] {
            for t in [NmtTarget::All, NmtTarget::Node(n(9))] {
                assert_eq!(decode_nmt(&encode_nmt(cmd, t)), Ok((cmd, t)));
            }
        }
        assert!(NmtTarget::All.addresses(n(3)));
        assert!(NmtTarget::Node(n(3)).addresses(n(3)));
        assert!(!NmtTarget::Node(n(4)).addresses(n(3)));
    }

    #[test]
    fn nmt_rejects_bad_frames() {
        let f = CanFrame::new(0x000, &[0x01]).unwrap();
        assert_eq!(
            decode_nmt(&f),
            Err(FrameDecodeError::WrongLength {
                expected: 2,
                got: 1
            })
        );
        let f = CanFrame::new(0x000, &[0x03, 0x01]).unwrap();
        assert_eq!(decode_nmt(&f), Err(FrameDecodeError::UnknownCommand(0x03)));
        let f = CanFrame::new(0x000, &[0x01, 0x80]).unwrap();
        assert_eq!(decode_nmt(&f), Err(FrameDecodeError::InvalidValue(0x80)));
        let f = CanFrame::new(0x001, &[0x01, 0x01]).unwrap();
        assert_eq!(decode_nmt(&f), Err(FrameDecodeError::UnknownId(0x001)));
    }

    #[test]
    fn sync_exact_bytes_and_round_trip() {
        // SYNC: id 0x080, no data.
        let s = encode_sync();
        assert_eq!((s.id(), s.len()), (0x080, 0));
        assert_eq!(decode_sync(&s), Ok(None));
        // SYNC with counter 3: id 0x080, [0x03].
        let s = encode_sync_with_counter(3).unwrap();
        assert_eq!((s.id(), s.data()), (0x080, &[0x03u8][..]));
        assert_eq!(decode_sync(&s), Ok(Some(3)));
        assert_eq!(
            encode_sync_with_counter(0),
            Err(SyncBuildError::CounterOutOfRange(0))
        );
        assert_eq!(
            encode_sync_with_counter(241),
            Err(SyncBuildError::CounterOutOfRange(241))
        );
        assert!(encode_sync_with_counter(240).is_ok());
    }

    #[test]
    fn sync_rejects_bad_frames() {
        let f = CanFrame::new(0x080, &[1, 2]).unwrap();
        assert_eq!(
            decode_sync(&f),
            Err(FrameDecodeError::WrongLength {
                expected: 0,
                got: 2
            })
        );
        let f = CanFrame::new(0x080, &[0]).unwrap();
        assert_eq!(decode_sync(&f), Err(FrameDecodeError::InvalidValue(0)));
        let f = CanFrame::new(0x081, &[]).unwrap();
        assert_eq!(decode_sync(&f), Err(FrameDecodeError::UnknownId(0x081)));
    }
}
