//! Process data objects (CiA 301): a mapping of up to 64 bits of objects, packing values
//! into a frame (little-endian, entries in mapping order) and back, and the SDO sequence
//! that installs a mapping in a drive.

use super::objects::{RPDO_COMM_BASE, RPDO_MAPPING_BASE, TPDO_COMM_BASE, TPDO_MAPPING_BASE};
use super::sdo::{ObjectAddr, SdoData, SdoRequest};
use super::{NodeId, COB_RPDO1, COB_RPDO2, COB_RPDO3, COB_RPDO4};
use super::{COB_TPDO1, COB_TPDO2, COB_TPDO3, COB_TPDO4};
use crate::drive::{CanFrame, FrameBuildError, FrameDecodeError};

/// COB-ID parameter bit 31: PDO does not exist / is disabled.
pub const COB_ID_DISABLED: u32 = 0x8000_0000;

/// Communication parameter sub-index of the event timer (TPDO: longest time between
/// event-driven transmissions; RPDO: the deadline monitoring), u16 ms.
pub const PDO_EVENT_TIMER_SUB: u8 = 5;
/// Transmission type 1: synchronous, every SYNC (TPDO sent after / RPDO applied at each SYNC).
pub const TRANSMISSION_SYNC_EVERY: u8 = 1;

/// One of the four receive (host -> drive) or transmit (drive -> host) PDOs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PdoChannel {
    /// RPDO1, default COB-ID 0x200 + node.
    Rpdo1,
    /// RPDO2, default COB-ID 0x300 + node.
    Rpdo2,
    /// RPDO3, default COB-ID 0x400 + node.
    Rpdo3,
    /// RPDO4, default COB-ID 0x500 + node.
    Rpdo4,
    /// TPDO1, default COB-ID 0x180 + node.
    Tpdo1,
    /// TPDO2, default COB-ID 0x280 + node.
    Tpdo2,
    /// TPDO3, default COB-ID 0x380 + node.
    Tpdo3,
    /// TPDO4, default COB-ID 0x480 + node.
    Tpdo4,
}

impl PdoChannel {
    /// 0 for PDO1 ... 3 for PDO4.
    const fn offset(self) -> u16 {
        match self {
            Self::Rpdo1 | Self::Tpdo1 => 0,
            Self::Rpdo2 | Self::Tpdo2 => 1,
            Self::Rpdo3 | Self::Tpdo3 => 2,
            Self::Rpdo4 | Self::Tpdo4 => 3,
        }
    }

    /// `true` for RPDOs (received by the drive).
    pub const fn is_rpdo(self) -> bool {
        matches!(self, Self::Rpdo1 | Self::Rpdo2 | Self::Rpdo3 | Self::Rpdo4)
    }

    /// Communication parameter object: 0x1400 + n (RPDO) or 0x1800 + n (TPDO).
    pub const fn comm_index(self) -> u16 {
        if self.is_rpdo() {
            RPDO_COMM_BASE + self.offset()
        } else {
            TPDO_COMM_BASE + self.offset()
        }
    }

    /// Mapping parameter object: 0x1600 + n (RPDO) or 0x1A00 + n (TPDO).
    pub const fn mapping_index(self) -> u16 {
        if self.is_rpdo() {
            RPDO_MAPPING_BASE + self.offset()
        } else {
            TPDO_MAPPING_BASE + self.offset()
        }
    }

    /// Predefined connection set COB-ID for `node`.
    pub const fn default_cob_id(self, node: NodeId) -> u16 {
        node.cob_id(match self {
            Self::Rpdo1 => COB_RPDO1,
            Self::Rpdo2 => COB_RPDO2,
            Self::Rpdo3 => COB_RPDO3,
            Self::Rpdo4 => COB_RPDO4,
            Self::Tpdo1 => COB_TPDO1,
            Self::Tpdo2 => COB_TPDO2,
            Self::Tpdo3 => COB_TPDO3,
            Self::Tpdo4 => COB_TPDO4,
        })
    }
}

/// Width of a mapped object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum PdoBits {
    /// 8 bits (u8 / i8).
    B8 = 8,
    /// 16 bits (u16 / i16).
    B16 = 16,
    /// 32 bits (u32 / i32).
    B32 = 32,
}

impl PdoBits {
    /// Bit count.
    pub const fn bits(self) -> u8 {
        self as u8
    }

    /// Byte count.
    pub const fn bytes(self) -> u8 {
        self as u8 / 8
    }

    /// Largest raw value, `2^bits - 1`.
    pub const fn mask(self) -> u32 {
        match self {
            Self::B8 => 0xFF,
            Self::B16 => 0xFFFF,
            Self::B32 => 0xFFFF_FFFF,
        }
    }

    /// Width from a bit count; only 8, 16 and 32 are supported.
    pub const fn from_bits(bits: u8) -> Option<Self> {
        match bits {
            8 => Some(Self::B8),
            16 => Some(Self::B16),
            32 => Some(Self::B32),
            _ => None,
        }
    }
}

/// Interpret a raw PDO value of width `bits` as two's-complement signed.
pub const fn sign_extend(raw: u32, bits: PdoBits) -> i32 {
    match bits {
        PdoBits::B8 => raw as u8 as i8 as i32,
        PdoBits::B16 => raw as u16 as i16 as i32,
        PdoBits::B32 => raw as i32,
    }
}

/// One mapped object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PdoEntry {
    /// The object.
    pub addr: ObjectAddr,
    /// Its width.
    pub bits: PdoBits,
}

impl PdoEntry {
    /// Entry for `index:subindex` of width `bits`.
    pub const fn new(index: u16, subindex: u8, bits: PdoBits) -> Self {
        Self {
            addr: ObjectAddr::new(index, subindex),
            bits,
        }
    }

    /// The value written into the mapping object: `index << 16 | subindex << 8 | bits`.
    pub const fn mapping_value(self) -> u32 {
        ((self.addr.index as u32) << 16) | ((self.addr.subindex as u32) << 8) | self.bits as u32
    }

    /// Decode a mapping object value (for a simulated drive receiving the configuration).
    pub const fn from_mapping_value(v: u32) -> Result<Self, PdoMappingBuildError> {
        let bits = (v & 0xFF) as u8;
        match PdoBits::from_bits(bits) {
            Some(b) => Ok(Self::new((v >> 16) as u16, (v >> 8) as u8, b)),
            None => Err(PdoMappingBuildError::UnsupportedBitLength(bits)),
        }
    }
}

/// Largest number of entries: 8 x 8 bits.
pub const MAX_PDO_ENTRIES: usize = 8;

/// Why a [`PdoMapping`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PdoMappingBuildError {
    /// More than 8 entries (the count given).
    #[error("{0} PDO entries (at most 8)")]
    TooManyEntries(usize),
    /// The entries add up to more than 64 bits (the total).
    #[error("PDO mapping of {0} bits (at most 64)")]
    TooManyBits(u32),
    /// A bit length other than 8, 16 or 32.
    #[error("mapped object of {0} bits (supported: 8, 16, 32)")]
    UnsupportedBitLength(u8),
}

/// Why values could not be packed into a PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PdoEncodeError {
    /// The number of values differs from the number of entries.
    #[error("{got} PDO values for {expected} mapped entries")]
    ValueCount {
        /// Entries in the mapping.
        expected: u8,
        /// Values given.
        got: usize,
    },
    /// Value `entry` does not fit in its width (raw value above `2^bits - 1`).
    #[error("PDO value {entry} does not fit its mapped width")]
    ValueOutOfRange {
        /// Position of the entry in the mapping.
        entry: u8,
    },
    /// The COB-ID is not a valid frame id.
    #[error("PDO frame: {0}")]
    Frame(FrameBuildError),
}

/// Values of a decoded PDO, raw (zero-extended) in mapping order; see [`sign_extend`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PdoValues {
    values: [u32; MAX_PDO_ENTRIES],
    len: u8,
}

impl PdoValues {
    /// The values.
    pub fn as_slice(&self) -> &[u32] {
        &self.values[..usize::from(self.len).min(MAX_PDO_ENTRIES)]
    }

    /// Value `i`, if present.
    pub fn get(&self, i: usize) -> Option<u32> {
        self.as_slice().get(i).copied()
    }
}

/// A PDO mapping: up to 8 entries of 8/16/32 bits, at most 64 bits in total.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoMapping {
    entries: [PdoEntry; MAX_PDO_ENTRIES],
    len: u8,
}

impl PdoMapping {
    /// Mapping of `entries`, in frame order. `const`, so fixed mappings are checked at
    /// compile time.
    pub const fn new(entries: &[PdoEntry]) -> Result<Self, PdoMappingBuildError> {
        if entries.len() > MAX_PDO_ENTRIES {
            return Err(PdoMappingBuildError::TooManyEntries(entries.len()));
        }
        let mut buf = [PdoEntry::new(0, 0, PdoBits::B8); MAX_PDO_ENTRIES];
        let mut total = 0u32;
        let mut i = 0;
        while i < entries.len() {
            total += entries[i].bits.bits() as u32;
            buf[i] = entries[i];
            i += 1;
        }
        if total > 64 {
            return Err(PdoMappingBuildError::TooManyBits(total));
        }
        Ok(Self {
            entries: buf,
            len: entries.len() as u8,
        })
    }

    /// The entries, in frame order.
    pub fn entries(&self) -> &[PdoEntry] {
        &self.entries[..usize::from(self.len).min(MAX_PDO_ENTRIES)]
    }

    /// Sum of the entry widths, bits (<= 64).
    pub fn total_bits(&self) -> u32 {
        self.entries()
            .iter()
            .map(|e| u32::from(e.bits.bits()))
            .sum()
    }

    /// Frame payload length, bytes (<= 8).
    pub fn byte_len(&self) -> u8 {
        (self.total_bits() / 8) as u8
    }

    /// Pack raw `values` (one per entry; signed values as their two's-complement bits,
    /// e.g. `(-5i16) as u16 as u32`) into a frame with id `cob_id`.
    pub fn encode(&self, cob_id: u32, values: &[u32]) -> Result<CanFrame, PdoEncodeError> {
        if values.len() != usize::from(self.len) {
            return Err(PdoEncodeError::ValueCount {
                expected: self.len,
                got: values.len(),
            });
        }
        let mut buf = [0u8; 8];
        let mut pos = 0usize;
        for (i, (e, &v)) in self.entries().iter().zip(values).enumerate() {
            if v > e.bits.mask() {
                return Err(PdoEncodeError::ValueOutOfRange { entry: i as u8 });
            }
            let n = usize::from(e.bits.bytes());
            if let Some(dst) = buf.get_mut(pos..pos + n) {
                dst.copy_from_slice(&v.to_le_bytes()[..n]);
            }
            pos += n;
        }
        CanFrame::new(cob_id, &buf[..pos.min(8)]).map_err(PdoEncodeError::Frame)
    }

    /// Unpack a frame with id `cob_id` whose length must be exactly [`Self::byte_len`].
    pub fn decode(&self, cob_id: u32, frame: &CanFrame) -> Result<PdoValues, FrameDecodeError> {
        if frame.id() != cob_id {
            return Err(FrameDecodeError::UnknownId(frame.id()));
        }
        let d = frame.expect_len(self.byte_len())?;
        let mut out = PdoValues {
            values: [0; MAX_PDO_ENTRIES],
            len: self.len,
        };
        let mut pos = 0usize;
        for (slot, e) in out.values.iter_mut().zip(self.entries()) {
            let n = usize::from(e.bits.bytes());
            let mut b = [0u8; 4];
            if let Some(src) = d.get(pos..pos + n) {
                b[..n].copy_from_slice(src);
            }
            *slot = u32::from_le_bytes(b);
            pos += n;
        }
        Ok(out)
    }
}

/// Why a PDO configuration sequence could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PdoConfigBuildError {
    /// The COB-ID is not an 11-bit id (the value given).
    #[error("PDO COB-ID {0:#x} exceeds 0x7ff")]
    CobIdOutOfRange(u16),
}

/// The write that disables `channel` (COB-ID parameter, sub 1, with bit 31 set).
pub fn pdo_disable_write(
    channel: PdoChannel,
    cob_id: u16,
) -> Result<SdoRequest, PdoConfigBuildError> {
    if cob_id > 0x7FF {
        return Err(PdoConfigBuildError::CobIdOutOfRange(cob_id));
    }
    Ok(SdoRequest::download(
        channel.comm_index(),
        1,
        SdoData::from_u32(COB_ID_DISABLED | u32::from(cob_id)),
    ))
}

/// The CiA 301 procedure to install `mapping` on `channel`, as ordered SDO writes:
/// 1. disable the PDO (COB-ID sub 1 with bit 31), 2. mapping count (sub 0) = 0,
/// 3. each entry (sub 1..) = `index << 16 | subindex << 8 | bits`, 4. mapping count,
/// 5. transmission type (comm sub 2), 6. re-enable (COB-ID without bit 31).
pub fn pdo_config_writes(
    channel: PdoChannel,
    cob_id: u16,
    mapping: &PdoMapping,
    transmission_type: u8,
) -> Result<Vec<SdoRequest>, PdoConfigBuildError> {
    let comm = channel.comm_index();
    let map = channel.mapping_index();
    let mut w = Vec::with_capacity(mapping.entries().len() + 5);
    w.push(pdo_disable_write(channel, cob_id)?);
    w.push(SdoRequest::download(map, 0, SdoData::from_u8(0)));
    for (sub, e) in (1u8..).zip(mapping.entries()) {
        w.push(SdoRequest::download(
            map,
            sub,
            SdoData::from_u32(e.mapping_value()),
        ));
    }
    w.push(SdoRequest::download(map, 0, SdoData::from_u8(mapping.len)));
    w.push(SdoRequest::download(
        comm,
        2,
        SdoData::from_u8(transmission_type),
    ));
    w.push(SdoRequest::download(
        comm,
        1,
        SdoData::from_u32(u32::from(cob_id)),
    ));
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tpdo1_mapping() -> PdoMapping {
        PdoMapping::new(&[
            PdoEntry::new(0x6041, 0, PdoBits::B16),
            PdoEntry::new(0x6077, 0, PdoBits::B16),
            PdoEntry::new(0x6064, 0, PdoBits::B32),
        ])
        .unwrap()
    }

    #[test]
    fn channel_indices_and_default_cob_ids() {
        let n = NodeId::new(5).unwrap();
        let table = [
            (PdoChannel::Rpdo1, 0x1400, 0x1600, 0x205),
            (PdoChannel::Rpdo2, 0x1401, 0x1601, 0x305),
            (PdoChannel::Rpdo3, 0x1402, 0x1602, 0x405),
            (PdoChannel::Rpdo4, 0x1403, 0x1603, 0x505),
            (PdoChannel::Tpdo1, 0x1800, 0x1A00, 0x185),
            (PdoChannel::Tpdo2, 0x1801, 0x1A01, 0x285),
            (PdoChannel::Tpdo3, 0x1802, 0x1A02, 0x385),
            (PdoChannel::Tpdo4, 0x1803, 0x1A03, 0x485),
        ];
        for (ch, comm, map, cob) in table {
            assert_eq!(
                (ch.comm_index(), ch.mapping_index(), ch.default_cob_id(n)),
                (comm, map, cob),
                "{ch:?}"
            );
        }
    }

    #[test]
    fn mapping_values() {
        // 0x6041 << 16 | 0 << 8 | 16 = 0x60410010
        assert_eq!(
            PdoEntry::new(0x6041, 0, PdoBits::B16).mapping_value(),
            0x6041_0010
        );
        // 0x6064 << 16 | 0 << 8 | 32 = 0x60640020
        assert_eq!(
            PdoEntry::new(0x6064, 0, PdoBits::B32).mapping_value(),
            0x6064_0020
        );
        // 0x2001 << 16 | 3 << 8 | 8 = 0x20010308
        let e = PdoEntry::new(0x2001, 3, PdoBits::B8);
        assert_eq!(e.mapping_value(), 0x2001_0308);
        assert_eq!(PdoEntry::from_mapping_value(0x2001_0308), Ok(e));
        assert_eq!(
            PdoEntry::from_mapping_value(0x6041_0018),
            Err(PdoMappingBuildError::UnsupportedBitLength(24))
        );
    }

    #[test]
    fn mapping_limits() {
        let e32 = PdoEntry::new(0x6064, 0, PdoBits::B32);
        let e8 = PdoEntry::new(0x6061, 0, PdoBits::B8);
        assert!(PdoMapping::new(&[e32, e32]).is_ok());
        // 32 + 32 + 8 = 72 bits
        assert_eq!(
            PdoMapping::new(&[e32, e32, e8]),
            Err(PdoMappingBuildError::TooManyBits(72))
        );
        assert_eq!(
            PdoMapping::new(&[e8; 9]),
            Err(PdoMappingBuildError::TooManyEntries(9))
        );
        let m = PdoMapping::new(&[e8; 8]).unwrap();
        assert_eq!((m.total_bits(), m.byte_len()), (64, 8));
        let m = PdoMapping::new(&[]).unwrap();
        assert_eq!(m.byte_len(), 0);
    }

    #[test]
    fn tpdo1_exact_bytes_and_round_trip() {
        let m = tpdo1_mapping();
        assert_eq!(m.byte_len(), 8);
        // statusword 0x0237 -> 37 02; torque -100 = 0xFF9C -> 9C FF;
        // position 0x00012345 -> 45 23 01 00.
        let vals = [0x0237, (-100i16) as u16 as u32, 0x0001_2345];
        let f = m.encode(0x185, &vals).unwrap();
        assert_eq!(f.id(), 0x185);
        assert_eq!(f.data(), &[0x37, 0x02, 0x9C, 0xFF, 0x45, 0x23, 0x01, 0x00]);
        let back = m.decode(0x185, &f).unwrap();
        assert_eq!(back.as_slice(), &vals);
        assert_eq!(sign_extend(back.get(1).unwrap(), PdoBits::B16), -100);
        assert_eq!(back.get(3), None);
    }

    #[test]
    fn sign_extension() {
        assert_eq!(sign_extend(0xFF, PdoBits::B8), -1);
        assert_eq!(sign_extend(0x7F, PdoBits::B8), 127);
        assert_eq!(sign_extend(0x8000, PdoBits::B16), -32768);
        assert_eq!(sign_extend(0xFFFF_FFFE, PdoBits::B32), -2);
    }

    #[test]
    fn encode_rejects_bad_values() {
        let m = tpdo1_mapping();
        assert_eq!(
            m.encode(0x185, &[1, 2]),
            Err(PdoEncodeError::ValueCount {
                expected: 3,
                got: 2
            })
        );
        // 0x10000 does not fit in the 16-bit entry 1
        assert_eq!(
            m.encode(0x185, &[0, 0x1_0000, 0]),
            Err(PdoEncodeError::ValueOutOfRange { entry: 1 })
        );
        assert_eq!(
            m.encode(0x800, &[0, 0, 0]),
            Err(PdoEncodeError::Frame(FrameBuildError::IdOutOfRange(0x800)))
        );
    }

    #[test]
    fn decode_rejects_bad_frames() {
        let m = tpdo1_mapping();
        let short = CanFrame::new(0x185, &[0; 6]).unwrap();
        assert_eq!(
            m.decode(0x185, &short),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 6
            })
        );
        let other = CanFrame::new(0x186, &[0; 8]).unwrap();
        assert_eq!(
            m.decode(0x185, &other),
            Err(FrameDecodeError::UnknownId(0x186))
        );
    }

    #[test]
    fn config_sequence_exact_frames() {
        let n = NodeId::new(5).unwrap();
        let m = tpdo1_mapping();
        let w = pdo_config_writes(PdoChannel::Tpdo1, 0x185, &m, TRANSMISSION_SYNC_EVERY).unwrap();
        let frames: Vec<[u8; 8]> = w.iter().map(|r| r.to_frame(n).raw_data()).collect();
        let expected: [[u8; 8]; 8] = [
            // 0x1800:1 = 0x80000185 (disable): 0x23, 00 18, 01, 85 01 00 80
            [0x23, 0x00, 0x18, 0x01, 0x85, 0x01, 0x00, 0x80],
            // 0x1A00:0 = 0 (u8): 0x2F, 00 1A, 00, 00
            [0x2F, 0x00, 0x1A, 0x00, 0x00, 0x00, 0x00, 0x00],
            // 0x1A00:1 = 0x60410010: 10 00 41 60
            [0x23, 0x00, 0x1A, 0x01, 0x10, 0x00, 0x41, 0x60],
            // 0x1A00:2 = 0x60770010
            [0x23, 0x00, 0x1A, 0x02, 0x10, 0x00, 0x77, 0x60],
            // 0x1A00:3 = 0x60640020
            [0x23, 0x00, 0x1A, 0x03, 0x20, 0x00, 0x64, 0x60],
            // 0x1A00:0 = 3 entries
            [0x2F, 0x00, 0x1A, 0x00, 0x03, 0x00, 0x00, 0x00],
            // 0x1800:2 = 1 (synchronous every SYNC)
            [0x2F, 0x00, 0x18, 0x02, 0x01, 0x00, 0x00, 0x00],
            // 0x1800:1 = 0x00000185 (enable)
            [0x23, 0x00, 0x18, 0x01, 0x85, 0x01, 0x00, 0x00],
        ];
        assert_eq!(frames, expected);
        assert!(w.iter().all(|r| r.to_frame(n).id() == 0x605));
        assert_eq!(
            pdo_config_writes(PdoChannel::Tpdo1, 0x800, &m, 1),
            Err(PdoConfigBuildError::CobIdOutOfRange(0x800))
        );
    }
}
