//! Emergency messages (CiA 301): id `0x080 + node`, 8 bytes: error code u16 LE, error
//! register (object 0x1001) u8, 5 manufacturer-specific bytes.

use super::{expect_cob, NodeId, COB_EMCY};
use crate::drive::{CanFrame, FrameDecodeError};
use std::fmt;

/// Error register (0x1001) bit 0: generic error.
pub const ERR_REG_GENERIC: u8 = 0x01;
/// Error register bit 1: current.
pub const ERR_REG_CURRENT: u8 = 0x02;
/// Error register bit 2: voltage.
pub const ERR_REG_VOLTAGE: u8 = 0x04;
/// Error register bit 3: temperature.
pub const ERR_REG_TEMPERATURE: u8 = 0x08;
/// Error register bit 4: communication error (overrun, error state).
pub const ERR_REG_COMMUNICATION: u8 = 0x10;
/// Error register bit 5: device profile specific.
pub const ERR_REG_PROFILE: u8 = 0x20;
/// Error register bit 7: manufacturer specific.
pub const ERR_REG_MANUFACTURER: u8 = 0x80;

/// A decoded emergency message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Emcy {
    /// Emergency error code (0x0000 = error reset / no error).
    pub error_code: u16,
    /// Error register, object 0x1001 (see the `ERR_REG_*` bits).
    pub error_register: u8,
    /// Manufacturer-specific error field.
    pub manufacturer: [u8; 5],
}

impl Emcy {
    /// `true` for the "error reset / no error" message (code 0x0000).
    pub const fn is_reset(&self) -> bool {
        self.error_code == 0
    }

    /// Text for the error code's class; see [`error_code_text`].
    pub const fn text(&self) -> &'static str {
        error_code_text(self.error_code)
    }

    /// The EMCY frame of `node` (for simulated drives).
    pub fn to_frame(&self, node: NodeId) -> CanFrame {
        let c = self.error_code.to_le_bytes();
        let m = self.manufacturer;
        CanFrame::from_valid(
            node.cob_id(COB_EMCY),
            &[
                c[0],
                c[1],
                self.error_register,
                m[0],
                m[1],
                m[2],
                m[3],
                m[4],
            ],
        )
    }

    /// Decode the EMCY of `node` (id `0x080 + node`, exactly 8 bytes).
    pub fn from_frame(frame: &CanFrame, node: NodeId) -> Result<Self, FrameDecodeError> {
        expect_cob(frame, COB_EMCY, node)?;
        let d = frame.expect_len(8)?;
        Ok(Self {
            error_code: u16::from_le_bytes([d[0], d[1]]),
            error_register: d[2],
            manufacturer: [d[3], d[4], d[5], d[6], d[7]],
        })
    }
}

impl fmt::Display for Emcy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "EMCY {:#06x} ({}), error register {:#04x}",
            self.error_code,
            self.text(),
            self.error_register
        )
    }
}

/// Text for an emergency error code: a few specific CiA 301 codes, otherwise the class
/// given by the high byte / nibble.
pub const fn error_code_text(code: u16) -> &'static str {
    match code {
        0x8100 => "communication error",
        0x8110 => "CAN overrun (objects lost)",
        0x8120 => "CAN in error passive mode",
        0x8130 => "life guard or heartbeat error",
        0x8140 => "recovered from bus off",
        0x8150 => "CAN-ID collision",
        0x8210 => "PDO not processed due to length error",
        0x8220 => "PDO length exceeded",
        _ => match code >> 8 {
            0x00 => "error reset or no error",
            0x10 => "generic error",
            0x20..=0x2F => "current",
            0x30..=0x3F => "voltage",
            0x40..=0x4F => "temperature",
            0x50..=0x5F => "device hardware",
            0x60..=0x6F => "device software",
            0x70..=0x7F => "additional modules",
            0x80..=0x8F => "monitoring",
            0x90..=0x9F => "external error",
            0xF0 => "additional functions",
            0xFF => "device specific",
            _ => "unknown error code class",
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n5() -> NodeId {
        NodeId::new(5).unwrap()
    }

    #[test]
    fn emcy_exact_bytes_and_round_trip() {
        // node 5, code 0x2310 (continuous over-current), register 0x03 (generic|current):
        // id 0x080 + 5 = 0x085; 10 23 (code LE), 03, then manufacturer bytes.
        let e = Emcy {
            error_code: 0x2310,
            error_register: ERR_REG_GENERIC | ERR_REG_CURRENT,
            manufacturer: [0xA1, 0xA2, 0xA3, 0xA4, 0xA5],
        };
        let f = e.to_frame(n5());
        assert_eq!(f.id(), 0x085);
        assert_eq!(f.data(), &[0x10, 0x23, 0x03, 0xA1, 0xA2, 0xA3, 0xA4, 0xA5]);
        assert_eq!(Emcy::from_frame(&f, n5()), Ok(e));
        assert_eq!(e.text(), "current");
        assert!(!e.is_reset());
        assert_eq!(e.to_string(), "EMCY 0x2310 (current), error register 0x03");
    }

    #[test]
    fn error_code_classes() {
        let table = [
            (0x0000, "error reset or no error"),
            (0x1000, "generic error"),
            (0x2310, "current"),
            (0x3210, "voltage"),
            (0x4310, "temperature"),
            (0x5000, "device hardware"),
            (0x6100, "device software"),
            (0x7300, "additional modules"),
            (0x8100, "communication error"),
            (0x8130, "life guard or heartbeat error"),
            (0x8611, "monitoring"),
            (0x9000, "external error"),
            (0xF000, "additional functions"),
            (0xFF42, "device specific"),
            (0xA000, "unknown error code class"),
        ];
        for (code, text) in table {
            assert_eq!(error_code_text(code), text, "{code:#06x}");
        }
    }

    #[test]
    fn emcy_rejects_bad_frames() {
        let f = CanFrame::new(0x085, &[0, 0, 0]).unwrap();
        assert_eq!(
            Emcy::from_frame(&f, n5()),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 3
            })
        );
        // SYNC (0x080) is not an EMCY
        let f = CanFrame::new(0x080, &[0; 8]).unwrap();
        assert_eq!(
            Emcy::from_frame(&f, n5()),
            Err(FrameDecodeError::UnknownId(0x080))
        );
        let f = CanFrame::new(0x086, &[0; 8]).unwrap();
        assert_eq!(
            Emcy::from_frame(&f, n5()),
            Err(FrameDecodeError::WrongNode {
                expected: 5,
                got: 6
            })
        );
    }
}
