//! The crate's own classic CAN 2.0A frame: 11-bit standard identifier, 0..=8 data bytes.

use std::fmt;

/// Largest 11-bit standard identifier.
pub const MAX_STANDARD_ID: u32 = 0x7FF;

/// Largest classic CAN payload, bytes.
pub const MAX_DATA_LEN: u8 = 8;

/// Why a [`CanFrame`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameBuildError {
    /// The identifier does not fit in 11 bits (`> 0x7FF`).
    #[error("CAN id {0:#x} exceeds the 11-bit maximum 0x7ff")]
    IdOutOfRange(u32),
    /// More than 8 data bytes were given (the count given).
    #[error("CAN payload of {0} bytes exceeds 8 bytes")]
    LengthOutOfRange(usize),
}

/// Why a received frame could not be decoded. Shared by every decoder in [`crate::drive`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameDecodeError {
    /// The payload length (or an SDO value's length) is not the one required.
    #[error("wrong length: expected {expected} bytes, got {got}")]
    WrongLength {
        /// Required length, bytes.
        expected: u8,
        /// Received length, bytes.
        got: u8,
    },
    /// The identifier is not one this decoder handles.
    #[error("unexpected CAN id {0:#x}")]
    UnknownId(u32),
    /// The frame is addressed to or comes from another node / motor.
    #[error("frame is for node {got}, expected node {expected}")]
    WrongNode {
        /// Node / motor id the decoder is for.
        expected: u8,
        /// Node / motor id found in the frame.
        got: u8,
    },
    /// The command / specifier byte is not a defined or supported one.
    #[error("unknown or unsupported command byte {0:#04x}")]
    UnknownCommand(u8),
    /// A field holds a value the specification does not define.
    #[error("field value {0:#x} is not defined")]
    InvalidValue(u32),
    /// A segmented or block SDO transfer was started; only expedited transfers are supported.
    #[error("segmented/block SDO transfer not supported (expedited only)")]
    SegmentedTransfer,
}

/// A classic CAN data frame with an 11-bit identifier.
///
/// Invariants (enforced by every constructor): `id <= 0x7FF`, `len <= 8`, and the bytes
/// beyond `len` are zero, so `==` compares exactly the transmitted content.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CanFrame {
    id: u32,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// Frame with identifier `id` and payload `data` (0..=8 bytes).
    pub fn new(id: u32, data: &[u8]) -> Result<Self, FrameBuildError> {
        if id > MAX_STANDARD_ID {
            return Err(FrameBuildError::IdOutOfRange(id));
        }
        if data.len() > usize::from(MAX_DATA_LEN) {
            return Err(FrameBuildError::LengthOutOfRange(data.len()));
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            // Cannot truncate: checked <= 8 above.
            len: data.len() as u8,
            data: buf,
        })
    }

    /// Frame from raw parts as a CAN driver delivers them; bytes beyond `len` are zeroed.
    pub fn from_parts(id: u32, len: u8, data: [u8; 8]) -> Result<Self, FrameBuildError> {
        if id > MAX_STANDARD_ID {
            return Err(FrameBuildError::IdOutOfRange(id));
        }
        if len > MAX_DATA_LEN {
            return Err(FrameBuildError::LengthOutOfRange(usize::from(len)));
        }
        let mut buf = data;
        for b in buf.iter_mut().skip(usize::from(len)) {
            *b = 0;
        }
        Ok(Self { id, len, data: buf })
    }

    /// Internal constructor for identifiers that are in range by construction (a
    /// function code plus a validated node id). Masks instead of failing, never panics.
    pub(crate) fn from_valid(id: u16, data: &[u8]) -> Self {
        let n = data.len().min(8);
        let mut buf = [0u8; 8];
        buf[..n].copy_from_slice(&data[..n]);
        Self {
            id: u32::from(id) & MAX_STANDARD_ID,
            len: n as u8,
            data: buf,
        }
    }

    /// 11-bit identifier.
    pub const fn id(&self) -> u32 {
        self.id
    }

    /// Payload length, bytes (0..=8).
    pub const fn len(&self) -> u8 {
        self.len
    }

    /// `true` for a frame without payload (e.g. SYNC).
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The `len()` payload bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(MAX_DATA_LEN))]
    }

    /// All 8 data bytes; bytes beyond `len()` are zero.
    pub const fn raw_data(&self) -> [u8; 8] {
        self.data
    }

    /// `Ok(raw_data())` if the payload is exactly `expected` bytes long.
    pub(crate) fn expect_len(&self, expected: u8) -> Result<[u8; 8], FrameDecodeError> {
        if self.len == expected {
            Ok(self.data)
        } else {
            Err(FrameDecodeError::WrongLength {
                expected,
                got: self.len,
            })
        }
    }
}

impl fmt::Display for CanFrame {
    /// candump style: `185#3702...` (id in hex, then the payload bytes).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:03X}#", self.id)?;
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_validates_id_and_length() {
        let f = CanFrame::new(0x7FF, &[1, 2, 3]).unwrap();
        assert_eq!(f.id(), 0x7FF);
        assert_eq!(f.len(), 3);
        assert_eq!(f.data(), &[1, 2, 3]);
        assert_eq!(f.raw_data(), [1, 2, 3, 0, 0, 0, 0, 0]);
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(FrameBuildError::IdOutOfRange(0x800))
        );
        assert_eq!(
            CanFrame::new(0x100, &[0; 9]),
            Err(FrameBuildError::LengthOutOfRange(9))
        );
        assert!(CanFrame::new(0, &[]).unwrap().is_empty());
    }

    #[test]
    fn from_parts_zeroes_unused_bytes_so_equality_is_content_equality() {
        let a = CanFrame::from_parts(0x181, 2, [0xAA, 0xBB, 0xCC, 0xDD, 0, 0, 0, 0xEE]).unwrap();
        let b = CanFrame::new(0x181, &[0xAA, 0xBB]).unwrap();
        assert_eq!(a, b);
        assert_eq!(
            CanFrame::from_parts(0x181, 9, [0; 8]),
            Err(FrameBuildError::LengthOutOfRange(9))
        );
        assert_eq!(
            CanFrame::from_parts(0x1000, 0, [0; 8]),
            Err(FrameBuildError::IdOutOfRange(0x1000))
        );
    }

    #[test]
    fn expect_len_reports_both_lengths() {
        let f = CanFrame::new(0x10, &[1, 2]).unwrap();
        assert_eq!(
            f.expect_len(8),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 2
            })
        );
        assert_eq!(f.expect_len(2).unwrap()[..2], [1, 2]);
    }

    #[test]
    fn display_is_candump_style() {
        let f = CanFrame::new(0x185, &[0x37, 0x02]).unwrap();
        assert_eq!(f.to_string(), "185#3702");
        assert_eq!(CanFrame::new(0x80, &[]).unwrap().to_string(), "080#");
    }
}
