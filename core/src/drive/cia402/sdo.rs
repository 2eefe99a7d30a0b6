//! Expedited SDO (CiA 301): client requests on `0x600 + node`, server responses on
//! `0x580 + node`, always 8 data bytes: `[command, index lo, index hi, subindex, d0..d3]`.
//!
//! Client side: [`SdoRequest::to_frame`], [`SdoResponse::from_frame`], [`match_response`].
//! Server side (simulated drives): [`SdoRequest::from_frame`], [`SdoResponse::to_frame`].
//! Segmented and block transfers are not supported and decode to
//! [`FrameDecodeError::SegmentedTransfer`] (a server answers those with
//! [`SdoAbortCode::COMMAND_SPECIFIER`]).

use super::{expect_cob, NodeId, COB_SDO_RX, COB_SDO_TX};
use crate::drive::{CanFrame, FrameDecodeError};
use std::fmt;

/// An object dictionary entry: index and subindex.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectAddr {
    /// 16-bit object index, e.g. 0x6040.
    pub index: u16,
    /// 8-bit subindex.
    pub subindex: u8,
}

impl ObjectAddr {
    /// `index:subindex`.
    pub const fn new(index: u16, subindex: u8) -> Self {
        Self { index, subindex }
    }
}

impl fmt::Display for ObjectAddr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#06x}:{}", self.index, self.subindex)
    }
}

/// A CiA 301 SDO abort code (sent little-endian in bytes 4..8 of an abort frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoAbortCode(pub u32);

impl SdoAbortCode {
    /// 0x05030000 toggle bit not alternated.
    pub const TOGGLE_BIT: Self = Self(0x0503_0000);
    /// 0x05040000 SDO protocol timed out.
    pub const TIMEOUT: Self = Self(0x0504_0000);
    /// 0x05040001 client/server command specifier not valid or unknown.
    pub const COMMAND_SPECIFIER: Self = Self(0x0504_0001);
    /// 0x06010000 unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: Self = Self(0x0601_0000);
    /// 0x06010001 attempt to read a write-only object.
    pub const WRITE_ONLY: Self = Self(0x0601_0001);
    /// 0x06010002 attempt to write a read-only object.
    pub const READ_ONLY: Self = Self(0x0601_0002);
    /// 0x06020000 object does not exist in the object dictionary.
    pub const NO_OBJECT: Self = Self(0x0602_0000);
    /// 0x06040041 object cannot be mapped to the PDO.
    pub const NOT_MAPPABLE: Self = Self(0x0604_0041);
    /// 0x06040042 number and length of mapped objects would exceed the PDO length.
    pub const PDO_LENGTH: Self = Self(0x0604_0042);
    /// 0x06060000 access failed due to a hardware error.
    pub const HARDWARE: Self = Self(0x0606_0000);
    /// 0x06070010 data type does not match, length of service parameter does not match.
    pub const TYPE_MISMATCH: Self = Self(0x0607_0010);
    /// 0x06090011 subindex does not exist.
    pub const NO_SUBINDEX: Self = Self(0x0609_0011);
    /// 0x06090030 value range of parameter exceeded (write access only).
    pub const VALUE_RANGE: Self = Self(0x0609_0030);
    /// 0x06090031 value of parameter written too high.
    pub const VALUE_TOO_HIGH: Self = Self(0x0609_0031);
    /// 0x06090032 value of parameter written too low.
    pub const VALUE_TOO_LOW: Self = Self(0x0609_0032);
    /// 0x08000000 general error.
    pub const GENERAL: Self = Self(0x0800_0000);
    /// 0x08000020 data cannot be transferred or stored to the application.
    pub const CANNOT_STORE: Self = Self(0x0800_0020);
    /// 0x08000021 ... because of local control.
    pub const LOCAL_CONTROL: Self = Self(0x0800_0021);
    /// 0x08000022 ... because of the present device state.
    pub const DEVICE_STATE: Self = Self(0x0800_0022);

    /// Human-readable meaning; `"unknown abort code"` for codes not listed above.
    pub const fn text(self) -> &'static str {
        match self.0 {
            0x0503_0000 => "toggle bit not alternated",
            0x0504_0000 => "SDO protocol timed out",
            0x0504_0001 => "client/server command specifier not valid or unknown",
            0x0601_0000 => "unsupported access to an object",
            0x0601_0001 => "attempt to read a write-only object",
            0x0601_0002 => "attempt to write a read-only object",
            0x0602_0000 => "object does not exist in the object dictionary",
            0x0604_0041 => "object cannot be mapped to the PDO",
            0x0604_0042 => "number and length of objects to be mapped would exceed PDO length",
            0x0606_0000 => "access failed due to a hardware error",
            0x0607_0010 => "data type does not match, length of service parameter does not match",
            0x0609_0011 => "subindex does not exist",
            0x0609_0030 => "value range of parameter exceeded",
            0x0609_0031 => "value of parameter written too high",
            0x0609_0032 => "value of parameter written too low",
            0x0800_0000 => "general error",
            0x0800_0020 => "data cannot be transferred or stored to the application",
            0x0800_0021 => "data cannot be transferred or stored because of local control",
            0x0800_0022 => {
                "data cannot be transferred or stored because of the present device state"
            }
            _ => "unknown abort code",
        }
    }
}

impl fmt::Display for SdoAbortCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#010x} ({})", self.0, self.text())
    }
}

/// Why [`SdoData`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SdoDataBuildError {
    /// Expedited transfers carry 1..=4 bytes (the count given).
    #[error("expedited SDO data of {0} bytes (allowed 1..=4)")]
    LengthOutOfRange(usize),
}

/// The 1..=4 data bytes of an expedited transfer, little-endian.
///
/// `size_indicated == false` only for received frames with `s = 0` (command 0x22 / 0x42):
/// then all 4 bytes are carried and the typed getters accept any narrower type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoData {
    bytes: [u8; 4],
    len: u8,
    size_indicated: bool,
}

impl SdoData {
    const fn sized(bytes: [u8; 4], len: u8) -> Self {
        Self {
            bytes,
            len,
            size_indicated: true,
        }
    }

    /// One byte (u8 object).
    pub const fn from_u8(v: u8) -> Self {
        Self::sized([v, 0, 0, 0], 1)
    }
    /// One byte (i8 object).
    pub const fn from_i8(v: i8) -> Self {
        Self::from_u8(v as u8)
    }
    /// Two bytes little-endian (u16 object).
    pub const fn from_u16(v: u16) -> Self {
        let b = v.to_le_bytes();
        Self::sized([b[0], b[1], 0, 0], 2)
    }
    /// Two bytes little-endian (i16 object).
    pub const fn from_i16(v: i16) -> Self {
        Self::from_u16(v as u16)
    }
    /// Four bytes little-endian (u32 object).
    pub const fn from_u32(v: u32) -> Self {
        Self::sized(v.to_le_bytes(), 4)
    }
    /// Four bytes little-endian (i32 object).
    pub const fn from_i32(v: i32) -> Self {
        Self::from_u32(v as u32)
    }
    /// 1..=4 raw bytes.
    pub fn from_slice(data: &[u8]) -> Result<Self, SdoDataBuildError> {
        if data.is_empty() || data.len() > 4 {
            return Err(SdoDataBuildError::LengthOutOfRange(data.len()));
        }
        let mut b = [0u8; 4];
        b[..data.len()].copy_from_slice(data);
        Ok(Self::sized(b, data.len() as u8))
    }

    /// Four bytes of unstated size (command 0x22 / 0x42).
    const fn size_unknown(bytes: [u8; 4]) -> Self {
        Self {
            bytes,
            len: 4,
            size_indicated: false,
        }
    }

    /// The data bytes (1..=4).
    pub fn bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len.min(4))]
    }

    /// Number of data bytes, 1..=4.
    pub const fn len(&self) -> u8 {
        self.len
    }

    /// Always `false`: expedited data has at least one byte.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `false` when the peer sent `s = 0` (size not indicated).
    pub const fn size_indicated(&self) -> bool {
        self.size_indicated
    }

    fn fit(&self, n: u8) -> Result<[u8; 4], FrameDecodeError> {
        if self.len == n || (!self.size_indicated && n <= self.len) {
            Ok(self.bytes)
        } else {
            Err(FrameDecodeError::WrongLength {
                expected: n,
                got: self.len,
            })
        }
    }

    /// The value as u8 (length must be 1).
    pub fn as_u8(&self) -> Result<u8, FrameDecodeError> {
        Ok(self.fit(1)?[0])
    }
    /// The value as i8 (length must be 1).
    pub fn as_i8(&self) -> Result<i8, FrameDecodeError> {
        Ok(self.fit(1)?[0] as i8)
    }
    /// The value as u16 (length must be 2).
    pub fn as_u16(&self) -> Result<u16, FrameDecodeError> {
        let b = self.fit(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    /// The value as i16 (length must be 2).
    pub fn as_i16(&self) -> Result<i16, FrameDecodeError> {
        Ok(self.as_u16()? as i16)
    }
    /// The value as u32 (length must be 4).
    pub fn as_u32(&self) -> Result<u32, FrameDecodeError> {
        Ok(u32::from_le_bytes(self.fit(4)?))
    }
    /// The value as i32 (length must be 4).
    pub fn as_i32(&self) -> Result<i32, FrameDecodeError> {
        Ok(self.as_u32()? as i32)
    }
    /// The bytes zero-extended to u32, whatever the length.
    pub const fn to_u32_lossless(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }
}

/// Expedited initiate command byte: `base | n << 2 | e << 1 | s` with `n = 4 - len`.
fn expedited_command(base: u8, data: &SdoData) -> u8 {
    if data.size_indicated {
        base | ((4u8.saturating_sub(data.len) & 0x3) << 2) | 0x03
    } else {
        base | 0x02
    }
}

/// Decode the data of an expedited initiate (`e = 1`) command byte `cmd`.
fn expedited_data(cmd: u8, d: &[u8; 8]) -> Result<SdoData, FrameDecodeError> {
    if cmd & 0x10 != 0 {
        return Err(FrameDecodeError::UnknownCommand(cmd));
    }
    let n = (cmd >> 2) & 0x3;
    let bytes = [d[4], d[5], d[6], d[7]];
    match (cmd & 0x02 != 0, cmd & 0x01 != 0) {
        (false, _) => Err(FrameDecodeError::SegmentedTransfer),
        (true, true) => {
            let len = 4 - n;
            let mut b = [0u8; 4];
            b[..usize::from(len)].copy_from_slice(&bytes[..usize::from(len)]);
            Ok(SdoData::sized(b, len))
        }
        (true, false) if n == 0 => Ok(SdoData::size_unknown(bytes)),
        (true, false) => Err(FrameDecodeError::UnknownCommand(cmd)),
    }
}

fn sdo_frame(id: u16, cmd: u8, addr: ObjectAddr, payload: [u8; 4]) -> CanFrame {
    let i = addr.index.to_le_bytes();
    CanFrame::from_valid(
        id,
        &[
            cmd,
            i[0],
            i[1],
            addr.subindex,
            payload[0],
            payload[1],
            payload[2],
            payload[3],
        ],
    )
}

fn frame_addr(d: &[u8; 8]) -> ObjectAddr {
    ObjectAddr::new(u16::from_le_bytes([d[1], d[2]]), d[3])
}

/// An SDO client -> server message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Expedited download (write `data` to `addr`).
    Download {
        /// Object written.
        addr: ObjectAddr,
        /// 1..=4 bytes.
        data: SdoData,
    },
    /// Expedited upload (read `addr`), command 0x40.
    Upload {
        /// Object read.
        addr: ObjectAddr,
    },
    /// Client abort of a transfer, command 0x80.
    Abort {
        /// Object of the aborted transfer.
        addr: ObjectAddr,
        /// Reason.
        code: SdoAbortCode,
    },
}

impl SdoRequest {
    /// Write `data` to `index:subindex`.
    pub const fn download(index: u16, subindex: u8, data: SdoData) -> Self {
        Self::Download {
            addr: ObjectAddr::new(index, subindex),
            data,
        }
    }

    /// Read `index:subindex`.
    pub const fn upload(index: u16, subindex: u8) -> Self {
        Self::Upload {
            addr: ObjectAddr::new(index, subindex),
        }
    }

    /// The object the request is about.
    pub const fn addr(&self) -> ObjectAddr {
        match self {
            Self::Download { addr, .. } | Self::Upload { addr } | Self::Abort { addr, .. } => *addr,
        }
    }

    /// The request frame for server `node` (id `0x600 + node`, 8 bytes).
    pub fn to_frame(&self, node: NodeId) -> CanFrame {
        let id = node.cob_id(COB_SDO_RX);
        match self {
            // ccs = 1, e = 1, s = 1: 0x2F / 0x2B / 0x27 / 0x23 for 1 / 2 / 3 / 4 bytes.
            Self::Download { addr, data } => {
                sdo_frame(id, expedited_command(0x20, data), *addr, data.bytes)
            }
            Self::Upload { addr } => sdo_frame(id, 0x40, *addr, [0; 4]),
            Self::Abort { addr, code } => sdo_frame(id, 0x80, *addr, code.0.to_le_bytes()),
        }
    }

    /// Server side: decode a request addressed to `node` (id must be `0x600 + node`).
    pub fn from_frame(frame: &CanFrame, node: NodeId) -> Result<Self, FrameDecodeError> {
        expect_cob(frame, COB_SDO_RX, node)?;
        let d = frame.expect_len(8)?;
        let cmd = d[0];
        let addr = frame_addr(&d);
        match cmd >> 5 {
            1 => Ok(Self::Download {
                addr,
                data: expedited_data(cmd, &d)?,
            }),
            2 if cmd == 0x40 => Ok(Self::Upload { addr }),
            4 if cmd == 0x80 => Ok(Self::Abort {
                addr,
                code: SdoAbortCode(u32::from_le_bytes([d[4], d[5], d[6], d[7]])),
            }),
            // 0 download segment, 3 upload segment, 5 block upload, 6 block download.
            0 | 3 | 5 | 6 => Err(FrameDecodeError::SegmentedTransfer),
            _ => Err(FrameDecodeError::UnknownCommand(cmd)),
        }
    }
}

/// An SDO server -> client message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// Download confirmed, command 0x60.
    DownloadAck {
        /// Object written.
        addr: ObjectAddr,
    },
    /// Expedited upload response, command 0x4F / 0x4B / 0x47 / 0x43 (or 0x42).
    Upload {
        /// Object read.
        addr: ObjectAddr,
        /// The value.
        data: SdoData,
    },
    /// Transfer aborted by the server, command 0x80.
    Abort {
        /// Object of the aborted transfer.
        addr: ObjectAddr,
        /// Reason.
        code: SdoAbortCode,
    },
}

impl SdoResponse {
    /// Server side: abort the transfer of `addr` with `code`.
    pub const fn abort(addr: ObjectAddr, code: SdoAbortCode) -> Self {
        Self::Abort { addr, code }
    }

    /// The object the response is about.
    pub const fn addr(&self) -> ObjectAddr {
        match self {
            Self::DownloadAck { addr } | Self::Upload { addr, .. } | Self::Abort { addr, .. } => {
                *addr
            }
        }
    }

    /// Server side: the response frame of server `node` (id `0x580 + node`, 8 bytes).
    pub fn to_frame(&self, node: NodeId) -> CanFrame {
        let id = node.cob_id(COB_SDO_TX);
        match self {
            Self::DownloadAck { addr } => sdo_frame(id, 0x60, *addr, [0; 4]),
            // scs = 2, e = 1, s = 1: 0x4F / 0x4B / 0x47 / 0x43 for 1 / 2 / 3 / 4 bytes.
            Self::Upload { addr, data } => {
                sdo_frame(id, expedited_command(0x40, data), *addr, data.bytes)
            }
            Self::Abort { addr, code } => sdo_frame(id, 0x80, *addr, code.0.to_le_bytes()),
        }
    }

    /// Client side: decode a response from server `node` (id must be `0x580 + node`).
    pub fn from_frame(frame: &CanFrame, node: NodeId) -> Result<Self, FrameDecodeError> {
        expect_cob(frame, COB_SDO_TX, node)?;
        let d = frame.expect_len(8)?;
        let cmd = d[0];
        let addr = frame_addr(&d);
        match cmd >> 5 {
            3 if cmd == 0x60 => Ok(Self::DownloadAck { addr }),
            2 => Ok(Self::Upload {
                addr,
                data: expedited_data(cmd, &d)?,
            }),
            4 if cmd == 0x80 => Ok(Self::Abort {
                addr,
                code: SdoAbortCode(u32::from_le_bytes([d[4], d[5], d[6], d[7]])),
            }),
            // 0 upload segment, 1 download segment, 5 block download, 6 block upload.
            0 | 1 | 5 | 6 => Err(FrameDecodeError::SegmentedTransfer),
            _ => Err(FrameDecodeError::UnknownCommand(cmd)),
        }
    }
}

/// Why a response does not complete a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SdoMatchError {
    /// The response frame itself is malformed.
    #[error("bad SDO response: {0}")]
    Decode(FrameDecodeError),
    /// The server aborted the transfer.
    #[error("SDO aborted: {0}")]
    Aborted(SdoAbortCode),
    /// The response is about another object.
    #[error("SDO response for {got}, expected {expected}")]
    ObjectMismatch {
        /// Object of the request.
        expected: ObjectAddr,
        /// Object of the response.
        got: ObjectAddr,
    },
    /// Download answered by an upload response or vice versa.
    #[error("SDO response type does not fit the request")]
    UnexpectedResponse,
    /// The request was a client abort, which has no response.
    #[error("an SDO abort request has no response")]
    NoResponseExpected,
}

impl From<FrameDecodeError> for SdoMatchError {
    fn from(e: FrameDecodeError) -> Self {
        Self::Decode(e)
    }
}

/// Does `response` complete `request`? `Ok(None)` for a confirmed download,
/// `Ok(Some(data))` for an upload. An abort naming the request's object is
/// [`SdoMatchError::Aborted`]; any other object is [`SdoMatchError::ObjectMismatch`].
pub fn match_response(
    request: &SdoRequest,
    response: &SdoResponse,
) -> Result<Option<SdoData>, SdoMatchError> {
    if let SdoRequest::Abort { .. } = request {
        return Err(SdoMatchError::NoResponseExpected);
    }
    let expected = request.addr();
    let got = response.addr();
    if expected != got {
        return Err(SdoMatchError::ObjectMismatch { expected, got });
    }
    match (request, response) {
        (_, SdoResponse::Abort { code, .. }) => Err(SdoMatchError::Aborted(*code)),
        (SdoRequest::Download { .. }, SdoResponse::DownloadAck { .. }) => Ok(None),
        (SdoRequest::Upload { .. }, SdoResponse::Upload { data, .. }) => Ok(Some(*data)),
        _ => Err(SdoMatchError::UnexpectedResponse),
    }
}

/// [`SdoResponse::from_frame`] then [`match_response`].
pub fn match_response_frame(
    request: &SdoRequest,
    frame: &CanFrame,
    node: NodeId,
) -> Result<Option<SdoData>, SdoMatchError> {
    let response = SdoResponse::from_frame(frame, node)?;
    match_response(request, &response)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n5() -> NodeId {
        NodeId::new(5).unwrap()
    }

    fn frame(id: u32, d: [u8; 8]) -> CanFrame {
        CanFrame::new(id, &d).unwrap()
    }

    #[test]
    fn download_exact_bytes() {
        // 0x6060:0 = 10 (i8): id 0x600+5; ccs=1,n=3,e=1,s=1 -> 0x20|0x0C|0x02|0x01 = 0x2F;
        // index 0x6060 LE = 60 60; sub 00; data 0A, 3 unused bytes 0.
        let f = SdoRequest::download(0x6060, 0, SdoData::from_i8(10)).to_frame(n5());
        assert_eq!(f.id(), 0x605);
        assert_eq!(f.data(), &[0x2F, 0x60, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00]);
        // 0x1017:0 = 100 ms (u16): n=2 -> 0x20|0x08|0x03 = 0x2B; 100 = 0x0064 LE = 64 00.
        let f = SdoRequest::download(0x1017, 0, SdoData::from_u16(100)).to_frame(n5());
        assert_eq!(f.data(), &[0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00]);
        // 0x1006:0 = 1000 us (u32): n=0 -> 0x23; 1000 = 0x000003E8 LE = E8 03 00 00.
        let f = SdoRequest::download(0x1006, 0, SdoData::from_u32(1000)).to_frame(n5());
        assert_eq!(f.data(), &[0x23, 0x06, 0x10, 0x00, 0xE8, 0x03, 0x00, 0x00]);
        // 3 bytes: n=1 -> 0x20|0x04|0x03 = 0x27.
        let f = SdoRequest::download(0x2000, 7, SdoData::from_slice(&[1, 2, 3]).unwrap())
            .to_frame(n5());
        assert_eq!(f.data(), &[0x27, 0x00, 0x20, 0x07, 0x01, 0x02, 0x03, 0x00]);
        // 0x6007:0 = -1 (i16) = 0xFFFF LE = FF FF.
        let f = SdoRequest::download(0x6007, 0, SdoData::from_i16(-1)).to_frame(n5());
        assert_eq!(f.data(), &[0x2B, 0x07, 0x60, 0x00, 0xFF, 0xFF, 0x00, 0x00]);
    }

    #[test]
    fn upload_and_response_exact_bytes() {
        // read 0x6041:0: ccs=2 -> 0x40, 41 60 00, 4 reserved zero bytes.
        let f = SdoRequest::upload(0x6041, 0).to_frame(n5());
        assert_eq!(f.id(), 0x605);
        assert_eq!(f.data(), &[0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]);
        // server answers 2 bytes 0x0237: scs=2,n=2,e=1,s=1 -> 0x4B on 0x580+5.
        let addr = ObjectAddr::new(0x6041, 0);
        let r = SdoResponse::Upload {
            addr,
            data: SdoData::from_u16(0x0237),
        }
        .to_frame(n5());
        assert_eq!(r.id(), 0x585);
        assert_eq!(r.data(), &[0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0x00, 0x00]);
        // 1 byte -> 0x4F, 4 bytes -> 0x43.
        let r = SdoResponse::Upload {
            addr: ObjectAddr::new(0x6061, 0),
            data: SdoData::from_i8(10),
        }
        .to_frame(n5());
        assert_eq!(r.data(), &[0x4F, 0x61, 0x60, 0x00, 0x0A, 0, 0, 0]);
        let r = SdoResponse::Upload {
            addr: ObjectAddr::new(0x6064, 0),
            data: SdoData::from_i32(-2),
        }
        .to_frame(n5());
        // -2 = 0xFFFFFFFE LE = FE FF FF FF.
        assert_eq!(r.data(), &[0x43, 0x64, 0x60, 0x00, 0xFE, 0xFF, 0xFF, 0xFF]);
        // download ack: scs=3 -> 0x60, index, sub, zeros.
        let r = SdoResponse::DownloadAck {
            addr: ObjectAddr::new(0x1017, 0),
        }
        .to_frame(n5());
        assert_eq!(r.data(), &[0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]);
    }

    #[test]
    fn abort_exact_bytes_and_text() {
        // abort 0x6041:0 with 0x06020000: 80 41 60 00, code LE 00 00 02 06.
        let r =
            SdoResponse::abort(ObjectAddr::new(0x6041, 0), SdoAbortCode::NO_OBJECT).to_frame(n5());
        assert_eq!(r.data(), &[0x80, 0x41, 0x60, 0x00, 0x00, 0x00, 0x02, 0x06]);
        assert_eq!(
            SdoAbortCode(0x0602_0000).text(),
            "object does not exist in the object dictionary"
        );
        assert_eq!(SdoAbortCode(0x0504_0000).text(), "SDO protocol timed out");
        assert_eq!(
            SdoAbortCode(0x0609_0031).text(),
            "value of parameter written too high"
        );
        assert_eq!(SdoAbortCode(0x1234_5678).text(), "unknown abort code");
        assert_eq!(
            SdoAbortCode::DEVICE_STATE.to_string(),
            "0x08000022 (data cannot be transferred or stored because of the present device state)"
        );
        // every named code has its own text
        let all = [
            SdoAbortCode::TOGGLE_BIT,
            SdoAbortCode::TIMEOUT,
            SdoAbortCode::COMMAND_SPECIFIER,
            SdoAbortCode::UNSUPPORTED_ACCESS,
            SdoAbortCode::WRITE_ONLY,
            SdoAbortCode::READ_ONLY,
            SdoAbortCode::NO_OBJECT,
            SdoAbortCode::NOT_MAPPABLE,
            SdoAbortCode::PDO_LENGTH,
            SdoAbortCode::HARDWARE,
            SdoAbortCode::TYPE_MISMATCH,
            SdoAbortCode::NO_SUBINDEX,
            SdoAbortCode::VALUE_RANGE,
            SdoAbortCode::VALUE_TOO_HIGH,
            SdoAbortCode::VALUE_TOO_LOW,
            SdoAbortCode::GENERAL,
            SdoAbortCode::CANNOT_STORE,
            SdoAbortCode::LOCAL_CONTROL,
            SdoAbortCode::DEVICE_STATE,
        ];
        for (i, a) in all.iter().enumerate() {
            assert_ne!(a.text(), "unknown abort code", "{a:?}");
            for b in &all[i + 1..] {
                assert_ne!(a.text(), b.text());
            }
        }
    }

    #[test]
    fn server_decodes_requests_round_trip() {
        let reqs = [
            SdoRequest::download(0x6060, 0, SdoData::from_i8(10)),
            SdoRequest::download(0x1017, 0, SdoData::from_u16(100)),
            SdoRequest::download(0x2001, 3, SdoData::from_slice(&[9, 8, 7]).unwrap()),
            SdoRequest::download(0x1016, 1, SdoData::from_u32(0x0010_0096)),
            SdoRequest::upload(0x6041, 0),
            SdoRequest::Abort {
                addr: ObjectAddr::new(0x1A00, 1),
                code: SdoAbortCode::TIMEOUT,
            },
        ];
        for r in reqs {
            assert_eq!(SdoRequest::from_frame(&r.to_frame(n5()), n5()), Ok(r));
        }
    }

    #[test]
    fn client_decodes_responses_round_trip() {
        let a = ObjectAddr::new(0x6077, 0);
        let resps = [
            SdoResponse::DownloadAck { addr: a },
            SdoResponse::Upload {
                addr: a,
                data: SdoData::from_i16(-5),
            },
            SdoResponse::Upload {
                addr: a,
                data: SdoData::from_u8(1),
            },
            SdoResponse::abort(a, SdoAbortCode::VALUE_TOO_LOW),
        ];
        for r in resps {
            assert_eq!(SdoResponse::from_frame(&r.to_frame(n5()), n5()), Ok(r));
        }
    }

    #[test]
    fn size_not_indicated_is_accepted() {
        // 0x42: scs=2, e=1, s=0 -> 4 bytes of unstated size; statusword 0x0237 in low bytes.
        let f = frame(0x585, [0x42, 0x41, 0x60, 0x00, 0x37, 0x02, 0x00, 0x00]);
        let r = SdoResponse::from_frame(&f, n5()).unwrap();
        let SdoResponse::Upload { data, .. } = r else {
            panic!("expected upload, got {r:?}")
        };
        assert!(!data.size_indicated());
        assert_eq!(data.as_u16(), Ok(0x0237));
        assert_eq!(data.as_u32(), Ok(0x0000_0237));
        // the same response re-encodes as 0x42
        assert_eq!(r.to_frame(n5()), f);
        // 0x22 download with size not indicated
        let f = frame(0x605, [0x22, 0x40, 0x60, 0x00, 0x0F, 0x00, 0x00, 0x00]);
        let SdoRequest::Download { data, .. } = SdoRequest::from_frame(&f, n5()).unwrap() else {
            panic!("expected download")
        };
        assert_eq!(data.as_u16(), Ok(0x000F));
    }

    #[test]
    fn typed_getters_check_length() {
        let d = SdoData::from_u16(0xBEEF);
        assert_eq!(d.as_u16(), Ok(0xBEEF));
        assert_eq!(d.as_i16(), Ok(0xBEEFu16 as i16));
        assert_eq!(
            d.as_u32(),
            Err(FrameDecodeError::WrongLength {
                expected: 4,
                got: 2
            })
        );
        assert_eq!(
            d.as_u8(),
            Err(FrameDecodeError::WrongLength {
                expected: 1,
                got: 2
            })
        );
        assert_eq!(SdoData::from_i8(-3).as_i8(), Ok(-3));
        assert_eq!(SdoData::from_i32(-70000).as_i32(), Ok(-70000));
        assert_eq!(d.to_u32_lossless(), 0xBEEF);
        assert_eq!(
            SdoData::from_slice(&[]),
            Err(SdoDataBuildError::LengthOutOfRange(0))
        );
        assert_eq!(
            SdoData::from_slice(&[0; 5]),
            Err(SdoDataBuildError::LengthOutOfRange(5))
        );
    }

    #[test]
    fn match_response_pairs_and_errors() {
        let n = n5();
        let w = SdoRequest::download(0x1017, 0, SdoData::from_u16(100));
        let r = SdoRequest::upload(0x6041, 0);
        let ack = frame(0x585, [0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]);
        assert_eq!(match_response_frame(&w, &ack, n), Ok(None));
        let up = frame(0x585, [0x4B, 0x41, 0x60, 0x00, 0x50, 0x02, 0, 0]);
        assert_eq!(
            match_response_frame(&r, &up, n).unwrap().unwrap().as_u16(),
            Ok(0x0250)
        );
        // ack for another object: index 0x1017 vs 0x1016
        let other = frame(0x585, [0x60, 0x16, 0x10, 0x00, 0, 0, 0, 0]);
        assert_eq!(
            match_response_frame(&w, &other, n),
            Err(SdoMatchError::ObjectMismatch {
                expected: ObjectAddr::new(0x1017, 0),
                got: ObjectAddr::new(0x1016, 0)
            })
        );
        // subindex mismatch
        let sub = frame(0x585, [0x60, 0x17, 0x10, 0x01, 0, 0, 0, 0]);
        assert!(matches!(
            match_response_frame(&w, &sub, n),
            Err(SdoMatchError::ObjectMismatch { .. })
        ));
        // abort for the request's object: code 0x06010002 LE = 02 00 01 06
        let ab = frame(0x585, [0x80, 0x17, 0x10, 0x00, 0x02, 0x00, 0x01, 0x06]);
        assert_eq!(
            match_response_frame(&w, &ab, n),
            Err(SdoMatchError::Aborted(SdoAbortCode::READ_ONLY))
        );
        // type mix-up: upload response to a download request
        let up17 = frame(0x585, [0x4B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0]);
        assert_eq!(
            match_response_frame(&w, &up17, n),
            Err(SdoMatchError::UnexpectedResponse)
        );
        let ack41 = frame(0x585, [0x60, 0x41, 0x60, 0x00, 0, 0, 0, 0]);
        assert_eq!(
            match_response_frame(&r, &ack41, n),
            Err(SdoMatchError::UnexpectedResponse)
        );
        // response from another node
        let wrong_node = frame(0x586, [0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]);
        assert_eq!(
            match_response_frame(&w, &wrong_node, n),
            Err(SdoMatchError::Decode(FrameDecodeError::WrongNode {
                expected: 5,
                got: 6
            }))
        );
        let abort_req = SdoRequest::Abort {
            addr: ObjectAddr::new(0x1017, 0),
            code: SdoAbortCode::GENERAL,
        };
        assert_eq!(
            match_response_frame(&abort_req, &ack, n),
            Err(SdoMatchError::NoResponseExpected)
        );
    }

    #[test]
    fn rejects_bad_frames() {
        let n = n5();
        // wrong length (SDO frames are always 8 bytes)
        let short = CanFrame::new(0x585, &[0x60, 0x17, 0x10, 0x00]).unwrap();
        assert_eq!(
            SdoResponse::from_frame(&short, n),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 4
            })
        );
        // wrong id family
        let tpdo = frame(0x185, [0; 8]);
        assert_eq!(
            SdoResponse::from_frame(&tpdo, n),
            Err(FrameDecodeError::UnknownId(0x185))
        );
        assert_eq!(
            SdoRequest::from_frame(&frame(0x585, [0x40, 0, 0, 0, 0, 0, 0, 0]), n),
            Err(FrameDecodeError::UnknownId(0x585))
        );
        // segmented upload response (0x41: e=0, s=1) and segmented download initiate (0x21)
        assert_eq!(
            SdoResponse::from_frame(&frame(0x585, [0x41, 0x08, 0x10, 0, 20, 0, 0, 0]), n),
            Err(FrameDecodeError::SegmentedTransfer)
        );
        assert_eq!(
            SdoRequest::from_frame(&frame(0x605, [0x21, 0x08, 0x10, 0, 20, 0, 0, 0]), n),
            Err(FrameDecodeError::SegmentedTransfer)
        );
        // block download initiate (ccs = 6)
        assert_eq!(
            SdoRequest::from_frame(&frame(0x605, [0xC6, 0, 0x20, 0, 0, 0, 0, 0]), n),
            Err(FrameDecodeError::SegmentedTransfer)
        );
        // undefined command specifier 7 and reserved bits
        assert_eq!(
            SdoResponse::from_frame(&frame(0x585, [0xE0, 0, 0, 0, 0, 0, 0, 0]), n),
            Err(FrameDecodeError::UnknownCommand(0xE0))
        );
        assert_eq!(
            SdoRequest::from_frame(&frame(0x605, [0x41, 0x41, 0x60, 0, 0, 0, 0, 0]), n),
            Err(FrameDecodeError::UnknownCommand(0x41))
        );
        assert_eq!(
            SdoResponse::from_frame(&frame(0x585, [0x70, 0, 0, 0, 0, 0, 0, 0]), n),
            Err(FrameDecodeError::UnknownCommand(0x70))
        );
        // s = 0 with n != 0 is undefined
        assert_eq!(
            SdoResponse::from_frame(&frame(0x585, [0x46, 0, 0, 0, 0, 0, 0, 0]), n),
            Err(FrameDecodeError::UnknownCommand(0x46))
        );
    }
}
