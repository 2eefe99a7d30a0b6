//! MIT-mode codec (CubeMars AK series, Damiao DM series): an 8-byte impedance command
//! `(p, v, kp, kd, t_ff)` and a 6- or 8-byte reply `(id, p, v, t)`, all fields unsigned
//! fixed-point over per-motor ranges ([`MitLimits`]).
//!
//! Quantisation `u = trunc((x - min) * (2^bits - 1) / (max - min))`, i.e. truncation
//! toward zero (= floor, the argument is >= 0), exactly as `float_to_uint` of the
//! reference firmware/clients (a C `(int)` cast), so frames are bit-identical with them.
//! Dequantisation `x = u * (max - min) / (2^bits - 1) + min`. kp and kd ranges start at 0.

pub mod axis;

pub use axis::{MitDrive, MitFlavor};

use crate::drive::{CanFrame, FrameBuildError, FrameDecodeError};

/// Per-motor MIT ranges. kp and kd ranges are `0..=kp_max` / `0..=kd_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitLimits {
    /// Position range minimum, rad.
    pub p_min: f64,
    /// Position range maximum, rad.
    pub p_max: f64,
    /// Velocity range minimum, rad/s.
    pub v_min: f64,
    /// Velocity range maximum, rad/s.
    pub v_max: f64,
    /// Stiffness maximum, N*m/rad.
    pub kp_max: f64,
    /// Damping maximum, N*m*s/rad.
    pub kd_max: f64,
    /// Torque range minimum, N*m.
    pub t_min: f64,
    /// Torque range maximum, N*m.
    pub t_max: f64,
}

impl MitLimits {
    /// CubeMars AK80-9: p +-12.5 rad, v +-50 rad/s, kp 0..500, kd 0..5, t +-18 N*m.
    pub const AK80_9: Self = Self {
        p_min: -12.5,
        p_max: 12.5,
        v_min: -50.0,
        v_max: 50.0,
        kp_max: 500.0,
        kd_max: 5.0,
        t_min: -18.0,
        t_max: 18.0,
    };

    /// Damiao DM-J4310 factory defaults: p +-12.5 rad, v +-30 rad/s, kp 0..500, kd 0..5,
    /// t +-10 N*m (PMAX/VMAX/TMAX are configurable in the motor: check them).
    pub const DM_J4310: Self = Self {
        p_min: -12.5,
        p_max: 12.5,
        v_min: -30.0,
        v_max: 30.0,
        kp_max: 500.0,
        kd_max: 5.0,
        t_min: -10.0,
        t_max: 10.0,
    };

    /// Every bound finite and every range non-empty (`min < max`, `kp_max, kd_max > 0`).
    pub fn check(&self) -> Result<(), MitLimitsCheckError> {
        let ranges = [
            (MitField::Position, self.p_min, self.p_max),
            (MitField::Velocity, self.v_min, self.v_max),
            (MitField::Kp, 0.0, self.kp_max),
            (MitField::Kd, 0.0, self.kd_max),
            (MitField::Torque, self.t_min, self.t_max),
        ];
        for (field, lo, hi) in ranges {
            if !lo.is_finite() || !hi.is_finite() {
                return Err(MitLimitsCheckError::NonFinite(field));
            }
            if lo >= hi {
                return Err(MitLimitsCheckError::EmptyRange(field));
            }
        }
        Ok(())
    }

    const fn range(&self, field: MitField) -> (f64, f64) {
        match field {
            MitField::Position => (self.p_min, self.p_max),
            MitField::Velocity => (self.v_min, self.v_max),
            MitField::Kp => (0.0, self.kp_max),
            MitField::Kd => (0.0, self.kd_max),
            MitField::Torque => (self.t_min, self.t_max),
        }
    }
}

/// A field of an MIT command or reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MitField {
    /// Position, 16 bits.
    Position,
    /// Velocity, 12 bits.
    Velocity,
    /// Stiffness, 12 bits.
    Kp,
    /// Damping, 12 bits.
    Kd,
    /// Torque (feed-forward in commands, measured in replies), 12 bits.
    Torque,
}

impl MitField {
    /// Width on the wire, bits.
    pub const fn bits(self) -> u32 {
        match self {
            Self::Position => 16,
            _ => 12,
        }
    }

    /// Largest raw value, `2^bits - 1`.
    pub const fn max_raw(self) -> u16 {
        match self {
            Self::Position => 0xFFFF,
            _ => 0x0FFF,
        }
    }

    const fn name(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Kp => "kp",
            Self::Kd => "kd",
            Self::Torque => "torque",
        }
    }
}

/// Why [`MitLimits`] are unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MitLimitsCheckError {
    /// A bound is NaN or infinite.
    #[error("MIT {} limit is not finite", .0.name())]
    NonFinite(MitField),
    /// `min >= max` (or a maximum gain <= 0).
    #[error("MIT {} range is empty", .0.name())]
    EmptyRange(MitField),
}

/// Why MIT values could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MitEncodeError {
    /// The value of the field is NaN or infinite.
    #[error("MIT {} is not finite", .0.name())]
    NonFinite(MitField),
    /// The value lies outside the field's range (or a raw value exceeds its bits).
    #[error("MIT {} outside its range", .0.name())]
    OutOfRange(MitField),
    /// The limits are unusable.
    #[error("{0}")]
    Limits(MitLimitsCheckError),
    /// The command's bytes would read `FF FF FF FF FF FF FF FB..FE`, which motors take for
    /// a special command (clear error / enter / exit / set zero).
    #[error("MIT command bytes equal a special command (FF..FB-FE)")]
    CollidesWithSpecial,
}

/// Quantise `x` (must be finite and within `[min, max]`) to `bits` bits, truncating.
fn float_to_uint(x: f64, min: f64, max: f64, field: MitField) -> u16 {
    let top = f64::from(field.max_raw());
    let u = ((x - min) * top / (max - min)).trunc();
    // `as` saturates; min() guards against round-off above the top code.
    (u as u16).min(field.max_raw())
}

/// Raw value `u` of `field` back to engineering units.
fn uint_to_float(u: u16, min: f64, max: f64, field: MitField) -> f64 {
    f64::from(u) * (max - min) / f64::from(field.max_raw()) + min
}

fn quantise(
    limits: &MitLimits,
    field: MitField,
    x: f64,
    saturate: bool,
) -> Result<u16, MitEncodeError> {
    if !x.is_finite() {
        return Err(MitEncodeError::NonFinite(field));
    }
    let (lo, hi) = limits.range(field);
    let x = if saturate {
        x.max(lo).min(hi)
    } else if x < lo || x > hi {
        return Err(MitEncodeError::OutOfRange(field));
    } else {
        x
    };
    Ok(float_to_uint(x, lo, hi, field))
}

/// Special (non-impedance) MIT frames: `FF FF FF FF FF FF FF xx`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum MitSpecial {
    /// `..FB` clear error (Damiao only).
    ClearError = 0xFB,
    /// `..FC` enter motor mode (enable).
    EnterMotorMode = 0xFC,
    /// `..FD` exit motor mode (disable).
    ExitMotorMode = 0xFD,
    /// `..FE` set the current position as zero.
    SetZero = 0xFE,
}

impl MitSpecial {
    /// The 8 bytes.
    pub const fn bytes(self) -> [u8; 8] {
        [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, self as u8]
    }

    /// The frame to motor CAN id `can_id`.
    pub fn to_frame(self, can_id: u32) -> Result<CanFrame, FrameBuildError> {
        CanFrame::new(can_id, &self.bytes())
    }

    /// Special command from the 8 bytes, if they are one.
    pub fn from_bytes(d: &[u8; 8]) -> Option<Self> {
        if d[..7].iter().all(|&b| b == 0xFF) {
            match d[7] {
                0xFB => Some(Self::ClearError),
                0xFC => Some(Self::EnterMotorMode),
                0xFD => Some(Self::ExitMotorMode),
                0xFE => Some(Self::SetZero),
                _ => None,
            }
        } else {
            None
        }
    }
}

/// A quantised MIT command (raw fields: p 16 bits, v / kp / kd / t 12 bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MitCommand {
    p: u16,
    v: u16,
    kp: u16,
    kd: u16,
    t: u16,
}

/// An MIT command in engineering units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitCommandValues {
    /// Target position, rad.
    pub p_rad: f64,
    /// Target velocity, rad/s.
    pub v_rad_s: f64,
    /// Stiffness, N*m/rad.
    pub kp: f64,
    /// Damping, N*m*s/rad.
    pub kd: f64,
    /// Feed-forward torque, N*m.
    pub t_nm: f64,
}

impl MitCommand {
    /// Command from raw fields; each must fit its width, and the bytes must not spell a
    /// special command.
    pub fn from_raw(p: u16, v: u16, kp: u16, kd: u16, t: u16) -> Result<Self, MitEncodeError> {
        for (field, raw) in [
            (MitField::Velocity, v),
            (MitField::Kp, kp),
            (MitField::Kd, kd),
            (MitField::Torque, t),
        ] {
            if raw > field.max_raw() {
                return Err(MitEncodeError::OutOfRange(field));
            }
        }
        let c = Self { p, v, kp, kd, t };
        if MitSpecial::from_bytes(&c.bytes()).is_some() {
            return Err(MitEncodeError::CollidesWithSpecial);
        }
        Ok(c)
    }

    /// Quantise a command. Strict: any value outside `limits` is
    /// [`MitEncodeError::OutOfRange`], NaN / infinity [`MitEncodeError::NonFinite`].
    pub fn new(limits: &MitLimits, v: &MitCommandValues) -> Result<Self, MitEncodeError> {
        limits.check().map_err(MitEncodeError::Limits)?;
        Self::from_raw(
            quantise(limits, MitField::Position, v.p_rad, false)?,
            quantise(limits, MitField::Velocity, v.v_rad_s, false)?,
            quantise(limits, MitField::Kp, v.kp, false)?,
            quantise(limits, MitField::Kd, v.kd, false)?,
            quantise(limits, MitField::Torque, v.t_nm, false)?,
        )
    }

    /// Quantise a command, clamping each value into `limits` (NaN / infinity are still
    /// errors). If the result would spell a special command, kd is lowered by one code
    /// (5 / 4095 of kd_max).
    pub fn saturating(limits: &MitLimits, v: &MitCommandValues) -> Result<Self, MitEncodeError> {
        limits.check().map_err(MitEncodeError::Limits)?;
        let p = quantise(limits, MitField::Position, v.p_rad, true)?;
        let vv = quantise(limits, MitField::Velocity, v.v_rad_s, true)?;
        let kp = quantise(limits, MitField::Kp, v.kp, true)?;
        let kd = quantise(limits, MitField::Kd, v.kd, true)?;
        let t = quantise(limits, MitField::Torque, v.t_nm, true)?;
        match Self::from_raw(p, vv, kp, kd, t) {
            Err(MitEncodeError::CollidesWithSpecial) => Self::from_raw(p, vv, kp, kd - 1, t),
            other => other,
        }
    }

    /// Raw fields `(p, v, kp, kd, t)`.
    pub const fn raw(&self) -> (u16, u16, u16, u16, u16) {
        (self.p, self.v, self.kp, self.kd, self.t)
    }

    /// The 8 bytes: `p>>8, p&FF, v>>4, (v&F)<<4 | kp>>8, kp&FF, kd>>4, (kd&F)<<4 | t>>8, t&FF`.
    pub const fn bytes(&self) -> [u8; 8] {
        [
            (self.p >> 8) as u8,
            (self.p & 0xFF) as u8,
            (self.v >> 4) as u8,
            (((self.v & 0xF) << 4) | (self.kp >> 8)) as u8,
            (self.kp & 0xFF) as u8,
            (self.kd >> 4) as u8,
            (((self.kd & 0xF) << 4) | (self.t >> 8)) as u8,
            (self.t & 0xFF) as u8,
        ]
    }

    /// The frame to motor CAN id `can_id`.
    pub fn to_frame(&self, can_id: u32) -> Result<CanFrame, FrameBuildError> {
        CanFrame::new(can_id, &self.bytes())
    }

    /// The command in engineering units under `limits`.
    pub fn values(&self, limits: &MitLimits) -> MitCommandValues {
        let f = |field, u| {
            let (lo, hi) = limits.range(field);
            uint_to_float(u, lo, hi, field)
        };
        MitCommandValues {
            p_rad: f(MitField::Position, self.p),
            v_rad_s: f(MitField::Velocity, self.v),
            kp: f(MitField::Kp, self.kp),
            kd: f(MitField::Kd, self.kd),
            t_nm: f(MitField::Torque, self.t),
        }
    }
}

/// A frame a motor receives (simulated-motor side).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MitFrame {
    /// Impedance command.
    Command(MitCommand),
    /// Special command.
    Special(MitSpecial),
}

impl MitFrame {
    /// Decode a frame sent to a motor (exactly 8 bytes; the id is not checked).
    pub fn from_frame(frame: &CanFrame) -> Result<Self, FrameDecodeError> {
        let d = frame.expect_len(8)?;
        if let Some(s) = MitSpecial::from_bytes(&d) {
            return Ok(Self::Special(s));
        }
        let (b1, b3, b6) = (u16::from(d[1]), u16::from(d[3]), u16::from(d[6]));
        Ok(Self::Command(MitCommand {
            p: (u16::from(d[0]) << 8) | b1,
            v: (u16::from(d[2]) << 4) | (b3 >> 4),
            kp: ((b3 & 0xF) << 8) | u16::from(d[4]),
            kd: (u16::from(d[5]) << 4) | (b6 >> 4),
            t: ((b6 & 0xF) << 8) | u16::from(d[7]),
        }))
    }
}

/// A quantised MIT reply: `[id, p>>8, p&FF, v>>4, (v&F)<<4 | t>>8, t&FF, (x0, x1)]`.
/// Bytes 6 and 7 (8-byte replies) are kept raw: Damiao sends MOS and rotor temperature
/// in degC there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MitReply {
    /// Byte 0: motor id (CubeMars) or `id & 0xF | status << 4` (Damiao).
    pub id_byte: u8,
    /// Raw position, 16 bits.
    pub p: u16,
    /// Raw velocity, 12 bits.
    pub v: u16,
    /// Raw torque, 12 bits.
    pub t: u16,
    /// Bytes 6 and 7 of an 8-byte reply; `None` for a 6-byte reply.
    pub extra: Option<[u8; 2]>,
}

/// A reply in engineering units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitState {
    /// Position, rad.
    pub position_rad: f64,
    /// Velocity, rad/s.
    pub velocity_rad_s: f64,
    /// Torque, N*m.
    pub torque_nm: f64,
}

impl MitReply {
    /// Simulated-motor side: quantise a state, clamped into `limits` (a real motor's
    /// values can leave the range); NaN / infinity are errors.
    pub fn saturating(
        limits: &MitLimits,
        id_byte: u8,
        s: &MitState,
        extra: Option<[u8; 2]>,
    ) -> Result<Self, MitEncodeError> {
        limits.check().map_err(MitEncodeError::Limits)?;
        Ok(Self {
            id_byte,
            p: quantise(limits, MitField::Position, s.position_rad, true)?,
            v: quantise(limits, MitField::Velocity, s.velocity_rad_s, true)?,
            t: quantise(limits, MitField::Torque, s.torque_nm, true)?,
            extra,
        })
    }

    /// Simulated-motor side: the reply frame on id `can_id` (6 or 8 bytes). Raw fields
    /// wider than their bits are masked.
    pub fn to_frame(&self, can_id: u32) -> Result<CanFrame, FrameBuildError> {
        let (v, t) = (self.v & 0xFFF, self.t & 0xFFF);
        let d = [
            self.id_byte,
            (self.p >> 8) as u8,
            (self.p & 0xFF) as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (t >> 8)) as u8,
            (t & 0xFF) as u8,
        ];
        match self.extra {
            None => CanFrame::new(can_id, &d),
            Some([a, b]) => CanFrame::new(can_id, &[d[0], d[1], d[2], d[3], d[4], d[5], a, b]),
        }
    }

    /// Decode a reply (6 or 8 bytes; the id is not checked).
    pub fn from_frame(frame: &CanFrame) -> Result<Self, FrameDecodeError> {
        let d = frame.raw_data();
        let extra = match frame.len() {
            6 => None,
            8 => Some([d[6], d[7]]),
            got => return Err(FrameDecodeError::WrongLength { expected: 6, got }),
        };
        let (b4, b5) = (u16::from(d[4]), u16::from(d[5]));
        Ok(Self {
            id_byte: d[0],
            p: (u16::from(d[1]) << 8) | u16::from(d[2]),
            v: (u16::from(d[3]) << 4) | (b4 >> 4),
            t: ((b4 & 0xF) << 8) | b5,
            extra,
        })
    }

    /// The reply in engineering units under `limits`.
    pub fn state(&self, limits: &MitLimits) -> MitState {
        MitState {
            position_rad: uint_to_float(self.p, limits.p_min, limits.p_max, MitField::Position),
            velocity_rad_s: uint_to_float(
                self.v & 0xFFF,
                limits.v_min,
                limits.v_max,
                MitField::Velocity,
            ),
            torque_nm: uint_to_float(self.t & 0xFFF, limits.t_min, limits.t_max, MitField::Torque),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AK: MitLimits = MitLimits::AK80_9;

    fn cmd(p: f64, v: f64, kp: f64, kd: f64, t: f64) -> MitCommandValues {
        MitCommandValues {
            p_rad: p,
            v_rad_s: v,
            kp,
            kd,
            t_nm: t,
        }
    }

    #[test]
    fn command_zero_exact_bytes() {
        // p: (0 + 12.5) * 65535 / 25 = 32767.5 -> trunc 32767 = 0x7FFF
        // v: (0 + 50) * 4095 / 100 = 2047.5 -> 2047 = 0x7FF; kp = kd = 0
        // t: (0 + 18) * 4095 / 36 = 2047.5 -> 2047 = 0x7FF
        // bytes: 7F FF | v>>4 = 7F | (v&F)<<4 | kp>>8 = F0 | 00 | 00 | (0<<4)|7 = 07 | FF
        let c = MitCommand::new(&AK, &cmd(0.0, 0.0, 0.0, 0.0, 0.0)).unwrap();
        assert_eq!(c.raw(), (0x7FFF, 0x7FF, 0, 0, 0x7FF));
        assert_eq!(c.bytes(), [0x7F, 0xFF, 0x7F, 0xF0, 0x00, 0x00, 0x07, 0xFF]);
        let f = c.to_frame(0x01).unwrap();
        assert_eq!((f.id(), f.len()), (0x01, 8));
    }

    #[test]
    fn command_mixed_exact_bytes() {
        // p = 1.0: 13.5 * 65535 / 25 = 35388.9 -> 35388 = 0x8A3C
        // v = -10: 40 * 4095 / 100 = 1638 = 0x666
        // kp = 50: 50 * 4095 / 500 = 409.5 -> 409 = 0x199
        // kd = 1: 1 * 4095 / 5 = 819 = 0x333
        // t = 3: 21 * 4095 / 36 = 2388.75 -> 2388 = 0x954
        // bytes: 8A 3C | 66 | (6<<4)|1 = 61 | 99 | 33 | (3<<4)|9 = 39 | 54
        let c = MitCommand::new(&AK, &cmd(1.0, -10.0, 50.0, 1.0, 3.0)).unwrap();
        assert_eq!(c.raw(), (0x8A3C, 0x666, 0x199, 0x333, 0x954));
        assert_eq!(c.bytes(), [0x8A, 0x3C, 0x66, 0x61, 0x99, 0x33, 0x39, 0x54]);
    }

    #[test]
    fn command_extremes_exact_bytes() {
        // all minima: p = v = kp = kd = t = 0 codes
        let c = MitCommand::new(&AK, &cmd(-12.5, -50.0, 0.0, 0.0, -18.0)).unwrap();
        assert_eq!(c.bytes(), [0; 8]);
        // maxima except torque: p 0xFFFF, v 0xFFF, kp 0xFFF, kd 0xFFF, t min 0x000
        // bytes: FF FF FF FF FF FF (F<<4)|0 = F0 00
        let c = MitCommand::new(&AK, &cmd(12.5, 50.0, 500.0, 5.0, -18.0)).unwrap();
        assert_eq!(c.bytes(), [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xF0, 0x00]);
    }

    #[test]
    fn command_truncates_like_reference_firmware() {
        // t = 17.995: (35.995) * 4095 / 36 = 4094.43 -> 4094 (round would also give 4094);
        // t = 17.9999: 35.9999 * 4095 / 36 = 4094.989 -> trunc 4094, round would give 4095
        let c = MitCommand::new(&AK, &cmd(0.0, 0.0, 0.0, 0.0, 17.9999)).unwrap();
        assert_eq!(c.raw().4, 4094);
        // kd = 0.0061: 0.0061 * 4095 / 5 = 4.9959 -> 4
        let c = MitCommand::new(&AK, &cmd(0.0, 0.0, 0.0, 0.0061, 0.0)).unwrap();
        assert_eq!(c.raw().3, 4);
    }

    #[test]
    fn command_rejects_out_of_range_and_non_finite() {
        let e = |v| MitCommand::new(&AK, &v).unwrap_err();
        assert_eq!(
            e(cmd(12.6, 0.0, 0.0, 0.0, 0.0)),
            MitEncodeError::OutOfRange(MitField::Position)
        );
        assert_eq!(
            e(cmd(0.0, -50.1, 0.0, 0.0, 0.0)),
            MitEncodeError::OutOfRange(MitField::Velocity)
        );
        assert_eq!(
            e(cmd(0.0, 0.0, -0.1, 0.0, 0.0)),
            MitEncodeError::OutOfRange(MitField::Kp)
        );
        assert_eq!(
            e(cmd(0.0, 0.0, 0.0, 5.01, 0.0)),
            MitEncodeError::OutOfRange(MitField::Kd)
        );
        assert_eq!(
            e(cmd(0.0, 0.0, 0.0, 0.0, 18.5)),
            MitEncodeError::OutOfRange(MitField::Torque)
        );
        assert_eq!(
            e(cmd(f64::NAN, 0.0, 0.0, 0.0, 0.0)),
            MitEncodeError::NonFinite(MitField::Position)
        );
        assert_eq!(
            e(cmd(0.0, 0.0, 0.0, 0.0, f64::INFINITY)),
            MitEncodeError::NonFinite(MitField::Torque)
        );
        let mut bad = AK;
        bad.t_max = -20.0;
        assert_eq!(
            MitCommand::new(&bad, &cmd(0.0, 0.0, 0.0, 0.0, 0.0)),
            Err(MitEncodeError::Limits(MitLimitsCheckError::EmptyRange(
                MitField::Torque
            )))
        );
        bad = AK;
        bad.kd_max = f64::NAN;
        assert_eq!(
            bad.check(),
            Err(MitLimitsCheckError::NonFinite(MitField::Kd))
        );
        assert_eq!(
            MitCommand::from_raw(0, 0x1000, 0, 0, 0),
            Err(MitEncodeError::OutOfRange(MitField::Velocity))
        );
    }

    #[test]
    fn saturating_clamps_but_rejects_nan() {
        // 100 N*m clamps to 18 -> 0xFFF; -1000 rad clamps to -12.5 -> 0
        let c = MitCommand::saturating(&AK, &cmd(-1000.0, 0.0, 0.0, 0.0, 100.0)).unwrap();
        assert_eq!(c.raw().0, 0);
        assert_eq!(c.raw().4, 0xFFF);
        assert_eq!(
            MitCommand::saturating(&AK, &cmd(0.0, f64::NAN, 0.0, 0.0, 0.0)),
            Err(MitEncodeError::NonFinite(MitField::Velocity))
        );
    }

    #[test]
    fn commands_that_spell_special_frames_are_refused() {
        // p max, v max, kp max, kd max, t code 0xFFE -> FF FF FF FF FF FF FF FE = set zero!
        // t = 0xFFE: 4094 * 36 / 4095 - 18 = 17.99121 N*m (+1e-9 against round-down)
        let t = 4094.0 * 36.0 / 4095.0 - 18.0 + 1e-9;
        let v = cmd(12.5, 50.0, 500.0, 5.0, t);
        assert_eq!(
            MitCommand::new(&AK, &v),
            Err(MitEncodeError::CollidesWithSpecial)
        );
        // saturating lowers kd by one code: kd 0xFFE -> byte 5 = FF, byte 6 = (E<<4)|F = EF
        let c = MitCommand::saturating(&AK, &v).unwrap();
        assert_eq!(c.bytes(), [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xEF, 0xFE]);
        assert_eq!(
            MitCommand::from_raw(0xFFFF, 0xFFF, 0xFFF, 0xFFF, 0xFFB),
            Err(MitEncodeError::CollidesWithSpecial)
        );
        assert!(MitCommand::from_raw(0xFFFF, 0xFFF, 0xFFF, 0xFFF, 0xFFF).is_ok());
        assert!(MitCommand::from_raw(0xFFFF, 0xFFF, 0xFFF, 0xFFF, 0xFFA).is_ok());
    }

    #[test]
    fn special_frames_exact_bytes() {
        let f = MitSpecial::EnterMotorMode.to_frame(0x01).unwrap();
        assert_eq!(f.data(), &[0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC]);
        assert_eq!(
            MitSpecial::ExitMotorMode.bytes(),
            [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD]
        );
        assert_eq!(
            MitSpecial::SetZero.bytes(),
            [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFE]
        );
        assert_eq!(
            MitSpecial::ClearError.bytes(),
            [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFB]
        );
        for s in [
            MitSpecial::ClearError,
            MitSpecial::EnterMotorMode,
            MitSpecial::ExitMotorMode,
            MitSpecial::SetZero,
        ] {
            let f = s.to_frame(0x7F).unwrap();
            assert_eq!(MitFrame::from_frame(&f), Ok(MitFrame::Special(s)));
        }
        assert_eq!(
            MitSpecial::SetZero.to_frame(0x800),
            Err(FrameBuildError::IdOutOfRange(0x800))
        );
    }

    #[test]
    fn motor_side_decodes_commands() {
        let c = MitCommand::new(&AK, &cmd(1.0, -10.0, 50.0, 1.0, 3.0)).unwrap();
        let f = c.to_frame(2).unwrap();
        assert_eq!(MitFrame::from_frame(&f), Ok(MitFrame::Command(c)));
        let v = c.values(&AK);
        // one code of p is 25/65535 rad, of v 100/4095, of kp 500/4095, of kd 5/4095,
        // of t 36/4095: the decoded value lies within one code below the input.
        assert!((1.0 - v.p_rad) >= 0.0 && (1.0 - v.p_rad) < 25.0 / 65535.0);
        assert!((-10.0 - v.v_rad_s).abs() < 1e-9); // 1638 is exact
        assert!((50.0 - v.kp) >= 0.0 && (50.0 - v.kp) < 500.0 / 4095.0);
        assert!((v.kd - 1.0).abs() < 1e-12); // 819 is exact
        assert!((3.0 - v.t_nm) >= 0.0 && (3.0 - v.t_nm) < 36.0 / 4095.0);
        let short = CanFrame::new(2, &[0; 7]).unwrap();
        assert_eq!(
            MitFrame::from_frame(&short),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 7
            })
        );
    }

    #[test]
    fn reply_exact_decode() {
        // [01, 80 00, 80, 08, 00]: id 1, p 0x8000 = 32768, v = 0x80<<4 | 0x0 = 0x800 = 2048,
        // t = (0x8 << 8) | 0x00 = 0x800 = 2048
        let f = CanFrame::new(0x000, &[0x01, 0x80, 0x00, 0x80, 0x08, 0x00]).unwrap();
        let r = MitReply::from_frame(&f).unwrap();
        assert_eq!(
            (r.id_byte, r.p, r.v, r.t, r.extra),
            (1, 0x8000, 0x800, 0x800, None)
        );
        let s = r.state(&AK);
        // p: 32768 * 25 / 65535 - 12.5 = 0.000190737...
        assert!((s.position_rad - (32768.0 * 25.0 / 65535.0 - 12.5)).abs() < 1e-12);
        assert!((s.position_rad - 0.000_190_737).abs() < 1e-9);
        // v: 2048 * 100 / 4095 - 50 = 0.0122100...
        assert!((s.velocity_rad_s - 0.012_210_012).abs() < 1e-9);
        // t: 2048 * 36 / 4095 - 18 = 0.0043956...
        assert!((s.torque_nm - 0.004_395_604).abs() < 1e-9);
        // extremes: p 0xFFFF -> +12.5, v 0xFFF -> +50, t 0 -> -18
        let f = CanFrame::new(0x000, &[0x01, 0xFF, 0xFF, 0xFF, 0xF0, 0x00]).unwrap();
        let s = MitReply::from_frame(&f).unwrap().state(&AK);
        assert_eq!(
            (s.position_rad, s.velocity_rad_s, s.torque_nm),
            (12.5, 50.0, -18.0)
        );
    }

    #[test]
    fn reply_round_trip_and_rejections() {
        let s = MitState {
            position_rad: 2.0,
            velocity_rad_s: -3.0,
            torque_nm: 4.0,
        };
        let r = MitReply::saturating(&AK, 7, &s, Some([40, 45])).unwrap();
        let f = r.to_frame(0x000).unwrap();
        assert_eq!(f.len(), 8);
        assert_eq!(&f.data()[6..], &[40, 45]);
        assert_eq!(MitReply::from_frame(&f), Ok(r));
        let back = r.state(&AK);
        assert!((back.position_rad - 2.0).abs() <= 25.0 / 65535.0);
        assert!((back.velocity_rad_s + 3.0).abs() <= 100.0 / 4095.0);
        assert!((back.torque_nm - 4.0).abs() <= 36.0 / 4095.0);
        let six = MitReply { extra: None, ..r }.to_frame(0).unwrap();
        assert_eq!(six.len(), 6);
        for bad_len in [0usize, 5, 7] {
            let f = CanFrame::new(0, &[0u8; 8][..bad_len]).unwrap();
            assert_eq!(
                MitReply::from_frame(&f),
                Err(FrameDecodeError::WrongLength {
                    expected: 6,
                    got: bad_len as u8
                })
            );
        }
        let nan = MitState {
            torque_nm: f64::NAN,
            ..s
        };
        assert_eq!(
            MitReply::saturating(&AK, 7, &nan, None),
            Err(MitEncodeError::NonFinite(MitField::Torque))
        );
    }

    #[test]
    fn quantisation_round_trip_within_one_code_everywhere() {
        for i in 0..=1000 {
            let x = -18.0 + 36.0 * f64::from(i) / 1000.0;
            let c = MitCommand::new(&AK, &cmd(0.0, 0.0, 0.0, 0.0, x)).unwrap();
            let back = c.values(&AK).t_nm;
            let err = x - back;
            assert!((-1e-9..36.0 / 4095.0).contains(&err), "x {x} back {back}");
        }
    }
}
