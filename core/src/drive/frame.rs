//! The crate's own CAN frame, classic CAN 2.0A or CAN FD: 11-bit standard identifier,
//! 0..=8 data bytes (classic) or one of the FD lengths 0..=8, 12, 16, 20, 24, 32, 48, 64,
//! and for FD frames the bit-rate-switch flag.
//!
//! One type for both formats, not a second `CanFdFrame`: every drive codec, the
//! [`crate::drive::DriveProtocol`] trait, the cycle's frame lists, the simulated drives
//! and the buses pass frames through one path, and which format a frame travels in is a
//! property of the frame ([`FrameKind`]), decided by the codec that makes it. A separate
//! type would need a second `send` / `receive` / `consume` / frame queue (two
//! implementations of each) or an enum over both that every decoder would match on. The
//! price is size: the payload buffer holds 64 bytes, so a frame is 72 bytes instead of 16;
//! it is still `Copy` and lives on the stack or in fixed arrays (no allocation).
//!
//! Decoders of classic protocols read [`CanFrame::raw_data`] (the first 8 bytes) and the
//! length, so they accept a frame of either format.

use std::fmt;

/// Largest 11-bit standard identifier.
pub const MAX_STANDARD_ID: u32 = 0x7FF;

/// Largest classic CAN payload, bytes.
pub const MAX_DATA_LEN: u8 = 8;

/// Largest CAN FD payload, bytes.
pub const MAX_FD_DATA_LEN: u8 = 64;

/// The CAN FD payload lengths above 8 bytes, indexed by DLC code - 9 (ISO 11898-1:2015,
/// table 5: DLC 9..=15 mean 12, 16, 20, 24, 32, 48, 64 bytes).
pub const FD_LONG_LENGTHS: [u8; 7] = [12, 16, 20, 24, 32, 48, 64];

/// Payload length of data length code `dlc` (low 4 bits) in a CAN FD frame:
/// 0..=8 as is, 9..=15 from [`FD_LONG_LENGTHS`].
pub const fn fd_len_of_dlc(dlc: u8) -> u8 {
    let dlc = dlc & 0x0F;
    if dlc <= 8 {
        dlc
    } else {
        FD_LONG_LENGTHS[(dlc - 9) as usize]
    }
}

/// Data length code of a CAN FD payload of `len` bytes; `None` unless `len` is a valid
/// FD length (0..=8, 12, 16, 20, 24, 32, 48, 64).
pub const fn fd_dlc_of_len(len: usize) -> Option<u8> {
    if len <= 8 {
        return Some(len as u8);
    }
    let mut i = 0;
    while i < FD_LONG_LENGTHS.len() {
        if FD_LONG_LENGTHS[i] as usize == len {
            return Some(9 + i as u8);
        }
        i += 1;
    }
    None
}

/// Smallest valid CAN FD length that holds `len` bytes (what a controller pads a payload
/// to); `None` above 64.
pub const fn fd_padded_len(len: usize) -> Option<u8> {
    if len <= 8 {
        return Some(len as u8);
    }
    let mut i = 0;
    while i < FD_LONG_LENGTHS.len() {
        if FD_LONG_LENGTHS[i] as usize >= len {
            return Some(FD_LONG_LENGTHS[i]);
        }
        i += 1;
    }
    None
}

/// The format a frame is sent in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FrameKind {
    /// Classic CAN 2.0A: at most 8 bytes, one bitrate.
    #[default]
    Classic,
    /// CAN FD (FDF bit recessive). `brs`: bit-rate switch, the data phase (ESI to CRC
    /// delimiter) at the bus's data bitrate; without it the whole frame runs at the
    /// nominal bitrate.
    Fd {
        /// Bit-rate switch (SocketCAN `CANFD_BRS`).
        brs: bool,
    },
}

impl FrameKind {
    /// `true` for [`FrameKind::Fd`].
    pub const fn is_fd(self) -> bool {
        matches!(self, Self::Fd { .. })
    }

    /// `true` for an FD frame with bit-rate switch.
    pub const fn brs(self) -> bool {
        matches!(self, Self::Fd { brs: true })
    }
}

/// Why a [`CanFrame`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameBuildError {
    /// The identifier does not fit in 11 bits (`> 0x7FF`).
    #[error("CAN id {0:#x} exceeds the 11-bit maximum 0x7ff")]
    IdOutOfRange(u32),
    /// More than 8 data bytes were given for a classic frame (the count given).
    #[error("CAN payload of {0} bytes exceeds 8 bytes")]
    LengthOutOfRange(usize),
    /// The length is not a CAN FD length (0..=8, 12, 16, 20, 24, 32, 48, 64; the count given).
    #[error("CAN FD payload of {0} bytes is not one of 0..=8, 12, 16, 20, 24, 32, 48, 64")]
    InvalidFdLength(usize),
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

/// A CAN data frame with an 11-bit identifier, classic or FD.
///
/// Invariants (enforced by every constructor): `id <= 0x7FF`; `len <= 8` for a classic
/// frame, a valid FD length for an FD frame; the bytes beyond `len` are zero, so `==`
/// compares exactly the transmitted content (format and BRS flag included).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u32,
    len: u8,
    kind: FrameKind,
    data: [u8; 64],
}

impl Default for CanFrame {
    /// Classic frame, id 0, no data.
    fn default() -> Self {
        Self {
            id: 0,
            len: 0,
            kind: FrameKind::Classic,
            data: [0; 64],
        }
    }
}

impl CanFrame {
    /// Classic frame with identifier `id` and payload `data` (0..=8 bytes).
    pub fn new(id: u32, data: &[u8]) -> Result<Self, FrameBuildError> {
        if id > MAX_STANDARD_ID {
            return Err(FrameBuildError::IdOutOfRange(id));
        }
        if data.len() > usize::from(MAX_DATA_LEN) {
            return Err(FrameBuildError::LengthOutOfRange(data.len()));
        }
        let mut buf = [0u8; 64];
        buf[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            // Cannot truncate: checked <= 8 above.
            len: data.len() as u8,
            kind: FrameKind::Classic,
            data: buf,
        })
    }

    /// CAN FD frame with identifier `id`, payload `data` (a valid FD length: 0..=8, 12,
    /// 16, 20, 24, 32, 48 or 64 bytes) and bit-rate switch `brs`.
    pub fn new_fd(id: u32, data: &[u8], brs: bool) -> Result<Self, FrameBuildError> {
        if id > MAX_STANDARD_ID {
            return Err(FrameBuildError::IdOutOfRange(id));
        }
        if fd_dlc_of_len(data.len()).is_none() {
            return Err(FrameBuildError::InvalidFdLength(data.len()));
        }
        let mut buf = [0u8; 64];
        buf[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            // Cannot truncate: a valid FD length is <= 64.
            len: data.len() as u8,
            kind: FrameKind::Fd { brs },
            data: buf,
        })
    }

    /// Classic frame from raw parts as a CAN driver delivers them; bytes beyond `len` are
    /// zeroed.
    pub fn from_parts(id: u32, len: u8, data: [u8; 8]) -> Result<Self, FrameBuildError> {
        if len > MAX_DATA_LEN {
            return Err(FrameBuildError::LengthOutOfRange(usize::from(len)));
        }
        Self::new(id, &data[..usize::from(len)])
    }

    /// CAN FD frame from raw parts as a CAN driver delivers them (`len` must be a valid FD
    /// length); bytes beyond `len` are zeroed.
    pub fn from_fd_parts(
        id: u32,
        len: u8,
        brs: bool,
        data: &[u8; 64],
    ) -> Result<Self, FrameBuildError> {
        if fd_dlc_of_len(usize::from(len)).is_none() {
            return Err(FrameBuildError::InvalidFdLength(usize::from(len)));
        }
        Self::new_fd(id, &data[..usize::from(len)], brs)
    }

    /// Internal constructor for identifiers that are in range by construction (a
    /// function code plus a validated node id): a classic frame of at most 8 bytes. Masks
    /// instead of failing, never panics.
    pub(crate) fn from_valid(id: u16, data: &[u8]) -> Self {
        let n = data.len().min(8);
        let mut buf = [0u8; 64];
        buf[..n].copy_from_slice(&data[..n]);
        Self {
            id: u32::from(id) & MAX_STANDARD_ID,
            len: n as u8,
            kind: FrameKind::Classic,
            data: buf,
        }
    }

    /// The same frame sent as `kind`. Infallible towards FD (every classic length is an
    /// FD length); towards classic, a frame longer than 8 bytes is
    /// [`FrameBuildError::LengthOutOfRange`].
    pub fn with_kind(self, kind: FrameKind) -> Result<Self, FrameBuildError> {
        if kind == FrameKind::Classic && self.len > MAX_DATA_LEN {
            return Err(FrameBuildError::LengthOutOfRange(usize::from(self.len)));
        }
        Ok(Self { kind, ..self })
    }

    /// A frame of at most 8 bytes sent as `kind` (classic stays classic if `kind` is;
    /// an FD frame longer than 8 bytes keeps its format whatever `kind` says).
    pub(crate) const fn short_as(self, kind: FrameKind) -> Self {
        if self.len <= MAX_DATA_LEN {
            Self { kind, ..self }
        } else {
            self
        }
    }

    /// 11-bit identifier.
    pub const fn id(&self) -> u32 {
        self.id
    }

    /// Payload length, bytes (0..=8 classic, an FD length for FD).
    pub const fn len(&self) -> u8 {
        self.len
    }

    /// `true` for a frame without payload (e.g. SYNC).
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Classic or FD, with its BRS flag.
    pub const fn kind(&self) -> FrameKind {
        self.kind
    }

    /// `true` for a CAN FD frame.
    pub const fn is_fd(&self) -> bool {
        self.kind.is_fd()
    }

    /// Data length code on the wire: the length itself up to 8; 9..=15 for the FD
    /// lengths 12..=64.
    pub const fn dlc(&self) -> u8 {
        match fd_dlc_of_len(self.len as usize) {
            Some(d) => d,
            None => 15,
        }
    }

    /// The `len()` payload bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(MAX_FD_DATA_LEN))]
    }

    /// The first 8 data bytes (all of a classic frame's); bytes beyond `len()` are zero.
    pub const fn raw_data(&self) -> [u8; 8] {
        let d = &self.data;
        [d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]]
    }

    /// All 64 data bytes; bytes beyond `len()` are zero.
    pub const fn raw_fd_data(&self) -> &[u8; 64] {
        &self.data
    }

    /// `Ok(raw_data())` if the payload is exactly `expected` (<= 8) bytes long.
    pub(crate) fn expect_len(&self, expected: u8) -> Result<[u8; 8], FrameDecodeError> {
        if self.len == expected {
            Ok(self.raw_data())
        } else {
            Err(FrameDecodeError::WrongLength {
                expected,
                got: self.len,
            })
        }
    }
}

impl fmt::Display for CanFrame {
    /// The can-utils compact format (`cansend`, `candump -L`): classic `185#3702`, FD
    /// `012##1` + data, the digit after `##` being the flags nibble (1 = BRS).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            FrameKind::Classic => write!(f, "{:03X}#", self.id)?,
            FrameKind::Fd { brs } => write!(f, "{:03X}##{}", self.id, u8::from(brs))?,
        }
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
        assert_eq!(f.kind(), FrameKind::Classic);
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(FrameBuildError::IdOutOfRange(0x800))
        );
        assert_eq!(
            CanFrame::new(0x100, &[0; 9]),
            Err(FrameBuildError::LengthOutOfRange(9))
        );
        assert!(CanFrame::new(0, &[]).unwrap().is_empty());
        assert_eq!(CanFrame::default(), CanFrame::new(0, &[]).unwrap());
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
        // can-utils lib.c: "123##1112233 -> CAN FD frame, flags = CANFD_BRS, len = 3"
        let fd = CanFrame::new_fd(0x123, &[0x11, 0x22, 0x33], true).unwrap();
        assert_eq!(fd.to_string(), "123##1112233");
        assert_eq!(
            CanFrame::new_fd(0x123, &[], false).unwrap().to_string(),
            "123##0"
        );
    }

    #[test]
    fn fd_dlc_codes_match_iso_11898_1_table() {
        // ISO 11898-1:2015 DLC 0..=8 -> 0..=8 bytes; 9 12, 10 16, 11 20, 12 24, 13 32,
        // 14 48, 15 64.
        let lens: Vec<u8> = (0..16).map(fd_len_of_dlc).collect();
        assert_eq!(
            lens,
            [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]
        );
        for (dlc, &len) in lens.iter().enumerate() {
            assert_eq!(fd_dlc_of_len(usize::from(len)), Some(dlc as u8));
        }
        for bad in [9, 10, 11, 13, 17, 25, 33, 47, 63, 65, 100] {
            assert_eq!(fd_dlc_of_len(bad), None, "{bad}");
        }
        // padding: 9 -> 12, 13 -> 16, 17 -> 20, 21 -> 24, 25 -> 32, 33 -> 48, 49 -> 64
        let padded: Vec<Option<u8>> = [7, 9, 13, 17, 21, 25, 33, 49, 64, 65]
            .iter()
            .map(|&n| fd_padded_len(n))
            .collect();
        assert_eq!(
            padded,
            [
                Some(7),
                Some(12),
                Some(16),
                Some(20),
                Some(24),
                Some(32),
                Some(48),
                Some(64),
                Some(64),
                None
            ]
        );
    }

    #[test]
    fn fd_frames_hold_up_to_64_bytes_with_their_brs_flag() {
        let payload: Vec<u8> = (0..64).collect();
        let f = CanFrame::new_fd(0x012, &payload, true).unwrap();
        assert_eq!((f.id(), f.len(), f.dlc()), (0x012, 64, 15));
        assert_eq!(f.kind(), FrameKind::Fd { brs: true });
        assert!(f.is_fd() && f.kind().brs());
        assert_eq!(f.data(), &payload[..]);
        assert_eq!(f.raw_data(), [0, 1, 2, 3, 4, 5, 6, 7]);
        let twelve = CanFrame::new_fd(0x7FF, &[0xA5; 12], false).unwrap();
        assert_eq!((twelve.len(), twelve.dlc()), (12, 9));
        assert!(!twelve.kind().brs());
        assert_eq!(
            CanFrame::new_fd(0x12, &[0; 9], true),
            Err(FrameBuildError::InvalidFdLength(9))
        );
        assert_eq!(
            CanFrame::new_fd(0x12, &[0; 65], true),
            Err(FrameBuildError::InvalidFdLength(65))
        );
        assert_eq!(
            CanFrame::new_fd(0x800, &[], true),
            Err(FrameBuildError::IdOutOfRange(0x800))
        );
        // From driver parts: bytes beyond len zeroed, so equal to the built frame.
        let mut raw = [0xEEu8; 64];
        raw[..3].copy_from_slice(&[1, 2, 3]);
        let g = CanFrame::from_fd_parts(0x20, 3, true, &raw).unwrap();
        assert_eq!(g, CanFrame::new_fd(0x20, &[1, 2, 3], true).unwrap());
        assert_eq!(g.raw_fd_data()[3..], [0u8; 61]);
        assert_eq!(
            CanFrame::from_fd_parts(0x20, 13, true, &raw),
            Err(FrameBuildError::InvalidFdLength(13))
        );
    }

    #[test]
    fn format_is_part_of_the_frame() {
        let classic = CanFrame::new(0x002, &[0x7F, 0xFF, 0x7F, 0xF0, 0, 0, 0x08, 0xCC]).unwrap();
        let fd = classic.with_kind(FrameKind::Fd { brs: true }).unwrap();
        assert_ne!(classic, fd);
        assert_eq!((fd.data(), fd.dlc()), (classic.data(), 8));
        assert_eq!(fd.to_string(), "002##17FFF7FF0000008CC");
        assert_eq!(fd.with_kind(FrameKind::Classic), Ok(classic));
        let long = CanFrame::new_fd(0x002, &[0; 12], true).unwrap();
        assert_eq!(
            long.with_kind(FrameKind::Classic),
            Err(FrameBuildError::LengthOutOfRange(12))
        );
        assert_eq!(long.short_as(FrameKind::Classic), long);
        assert_eq!(
            classic.short_as(FrameKind::Fd { brs: false }).kind(),
            FrameKind::Fd { brs: false }
        );
    }
}
