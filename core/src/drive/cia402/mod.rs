//! CANopen (CiA 301) services and the CiA 402 drive profile, in cyclic synchronous
//! torque mode (CST, mode 10). Pure encoders/decoders: frames in, frames out.
//!
//! | file | content |
//! |---|---|
//! | [`nmt`] | NMT node control (id 0x000) and SYNC (id 0x080) |
//! | [`sdo`] | expedited SDO client and server helpers (0x600/0x580 + node) |
//! | [`pdo`] | PDO mapping, value packing and the mapping's SDO configuration sequence |
//! | [`heartbeat`] | heartbeat frames (0x700 + node) and a pure heartbeat consumer |
//! | [`emcy`] | emergency frames (0x080 + node) |
//! | [`state`] | CiA 402 power state machine, host and drive side |
//! | [`objects`] | object dictionary indices and torque scaling |
//! | [`startup`] | the ordered SDO writes that configure a drive for CST |
//! | [`axis`] | [`Cia402CstDrive`], the [`crate::drive::DriveProtocol`] implementation |

pub mod axis;
pub mod emcy;
pub mod heartbeat;
pub mod nmt;
pub mod objects;
pub mod pdo;
pub mod sdo;
pub mod startup;
pub mod state;

pub use axis::Cia402CstDrive;

use std::fmt;

/// COB-ID function code of NMT node control (the full COB-ID is 0x000).
pub const COB_NMT: u16 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u16 = 0x080;
/// Function code of EMCY (`0x080 + node`).
pub const COB_EMCY: u16 = 0x080;
/// Function code of TPDO1 (`0x180 + node`, drive -> host).
pub const COB_TPDO1: u16 = 0x180;
/// Function code of RPDO1 (`0x200 + node`, host -> drive).
pub const COB_RPDO1: u16 = 0x200;
/// Function code of TPDO2.
pub const COB_TPDO2: u16 = 0x280;
/// Function code of RPDO2.
pub const COB_RPDO2: u16 = 0x300;
/// Function code of TPDO3.
pub const COB_TPDO3: u16 = 0x380;
/// Function code of RPDO3.
pub const COB_RPDO3: u16 = 0x400;
/// Function code of TPDO4.
pub const COB_TPDO4: u16 = 0x480;
/// Function code of RPDO4.
pub const COB_RPDO4: u16 = 0x500;
/// Function code of SDO server -> client (responses, `0x580 + node`).
pub const COB_SDO_TX: u16 = 0x580;
/// Function code of SDO client -> server (requests, `0x600 + node`).
pub const COB_SDO_RX: u16 = 0x600;
/// Function code of heartbeat / boot-up (`0x700 + node`).
pub const COB_HEARTBEAT: u16 = 0x700;

/// Why a [`NodeId`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NodeIdBuildError {
    /// CANopen node ids are 1..=127 (the value given).
    #[error("CANopen node id {0} outside 1..=127")]
    OutOfRange(u8),
}

/// A CANopen node id, 1..=127.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// Node id `n`, which must be in 1..=127.
    pub const fn new(n: u8) -> Result<Self, NodeIdBuildError> {
        if n >= 1 && n <= 127 {
            Ok(Self(n))
        } else {
            Err(NodeIdBuildError::OutOfRange(n))
        }
    }

    /// The numeric id, 1..=127.
    pub const fn get(self) -> u8 {
        self.0
    }

    /// `function_code + node`, at most `0x700 + 127 = 0x77F`, always a valid 11-bit id.
    pub const fn cob_id(self, function_code: u16) -> u16 {
        (function_code & 0x780) | self.0 as u16
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Split a COB-ID into `(function_code, node)`; `None` for ids outside 11 bits or with
/// node 0 (NMT, SYNC, TIME and other broadcast ids).
pub fn split_cob_id(id: u32) -> Option<(u16, NodeId)> {
    if id > 0x7FF {
        return None;
    }
    let node = NodeId::new((id & 0x7F) as u8).ok()?;
    Some(((id & 0x780) as u16, node))
}

/// The frame's id must be `function_code + node`.
pub(crate) fn expect_cob(
    frame: &crate::drive::CanFrame,
    function_code: u16,
    node: NodeId,
) -> Result<(), crate::drive::FrameDecodeError> {
    let expected = u32::from(node.cob_id(function_code));
    if frame.id() == expected {
        return Ok(());
    }
    match split_cob_id(frame.id()) {
        Some((fc, other)) if fc == function_code => {
            Err(crate::drive::FrameDecodeError::WrongNode {
                expected: node.get(),
                got: other.get(),
            })
        }
        _ => Err(crate::drive::FrameDecodeError::UnknownId(frame.id())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::{CanFrame, FrameDecodeError};

    #[test]
    fn node_id_range() {
        assert_eq!(NodeId::new(0), Err(NodeIdBuildError::OutOfRange(0)));
        assert_eq!(NodeId::new(128), Err(NodeIdBuildError::OutOfRange(128)));
        assert_eq!(NodeId::new(1).unwrap().get(), 1);
        assert_eq!(NodeId::new(127).unwrap().get(), 127);
    }

    #[test]
    fn cob_ids_add_function_code_and_node() {
        let n = NodeId::new(5).unwrap();
        // 0x180 + 5 = 0x185 etc.
        assert_eq!(n.cob_id(COB_TPDO1), 0x185);
        assert_eq!(n.cob_id(COB_RPDO1), 0x205);
        assert_eq!(n.cob_id(COB_TPDO4), 0x485);
        assert_eq!(n.cob_id(COB_RPDO4), 0x505);
        assert_eq!(n.cob_id(COB_SDO_RX), 0x605);
        assert_eq!(n.cob_id(COB_SDO_TX), 0x585);
        assert_eq!(n.cob_id(COB_HEARTBEAT), 0x705);
        assert_eq!(n.cob_id(COB_EMCY), 0x085);
        assert_eq!(NodeId::new(127).unwrap().cob_id(COB_HEARTBEAT), 0x77F);
    }

    #[test]
    fn split_and_expect_cob() {
        let n5 = NodeId::new(5).unwrap();
        assert_eq!(split_cob_id(0x585), Some((COB_SDO_TX, n5)));
        assert_eq!(split_cob_id(0x080), None);
        assert_eq!(split_cob_id(0x800), None);
        let f = CanFrame::new(0x586, &[]).unwrap();
        assert_eq!(
            expect_cob(&f, COB_SDO_TX, n5),
            Err(FrameDecodeError::WrongNode {
                expected: 5,
                got: 6
            })
        );
        let g = CanFrame::new(0x185, &[]).unwrap();
        assert_eq!(
            expect_cob(&g, COB_SDO_TX, n5),
            Err(FrameDecodeError::UnknownId(0x185))
        );
        assert_eq!(expect_cob(&g, COB_TPDO1, n5), Ok(()));
    }
}
