//! [`MitDrive`]: an MIT-mode motor behind the [`DriveProtocol`] trait, commanded in pure
//! torque mode (`kp = kd = 0`, feed-forward torque only). Every frame sent to the motor
//! is answered with one reply, so a frame is sent every cycle, also while disabled
//! (exit motor mode, which is idempotent).
//!
//! Frame format: classic by default; [`MitDrive::with_frame_kind`] makes the axis send
//! its commands as CAN FD frames (8 data bytes, DLC 8, BRS as the bus is configured), as
//! Damiao motors configured for CAN FD expect (OpenArm: 1 Mbit/s nominal, 5 Mbit/s data,
//! BRS on every frame). Replies are decoded whatever their format: the payload is the
//! same 8 bytes.

use super::{MitCommand, MitCommandValues, MitLimits, MitReply, MitSpecial};
use crate::drive::protocol::{
    AxisStatus, CanIdList, CommandEncodeError, Consumed, CycleFrames, DriveProtocol, Feedback,
    PowerRequest, ProtocolKind, TorqueRange,
};
use crate::drive::{AxisConfigBuildError, CanFrame, FrameDecodeError, FrameKind};

/// Vendor variant of the MIT protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MitFlavor {
    /// CubeMars AK: reply `data[0]` = motor id, 6 (or 8) bytes, no status.
    CubeMars,
    /// Damiao DM: reply 8 bytes, `data[0]` = `id & 0xF | status << 4`, bytes 6/7 = MOS /
    /// rotor temperature (degC). Status 0 disabled, 1 enabled, others faults.
    Damiao,
}

/// Damiao status nibble: disabled.
pub const DAMIAO_DISABLED: u8 = 0x0;
/// Damiao status nibble: enabled.
pub const DAMIAO_ENABLED: u8 = 0x1;

/// Text of a Damiao status nibble.
pub const fn damiao_status_text(status: u8) -> &'static str {
    match status {
        0x0 => "disabled",
        0x1 => "enabled",
        0x5 => "sensor error",
        0x6 => "parameter error",
        0x8 => "over-voltage",
        0x9 => "under-voltage",
        0xA => "over-current",
        0xB => "MOS over-temperature",
        0xC => "coil over-temperature",
        0xD => "communication lost",
        0xE => "overload",
        _ => "unknown status",
    }
}

/// An MIT-mode axis. Build it through [`crate::drive::AnyDrive::from_config`] or
/// [`MitDrive::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitDrive {
    flavor: MitFlavor,
    motor_id: u8,
    reply_id: u16,
    limits: MitLimits,
    range: TorqueRange,
    target: PowerRequest,
    entered: bool,
    damiao_status: Option<u8>,
    feedback: Feedback,
    frame_kind: FrameKind,
}

impl MitDrive {
    /// Motor `motor_id` (its command CAN id, 1..=127), answering on CAN id `reply_id`
    /// (the "master id", 0..=0x7FF; 0 by default on CubeMars), with ranges `limits`;
    /// commands are limited to `+-torque_limit_nm` (N*m, > 0) within `[t_min, t_max]`.
    /// Damiao replies carry only the low nibble of the id: motors whose ids share it
    /// need distinct reply ids. Starts disabled.
    pub fn new(
        flavor: MitFlavor,
        motor_id: u8,
        reply_id: u16,
        limits: MitLimits,
        torque_limit_nm: f64,
    ) -> Result<Self, AxisConfigBuildError> {
        if !(1..=127).contains(&motor_id) {
            return Err(AxisConfigBuildError::NodeIdOutOfRange(motor_id));
        }
        if reply_id > 0x7FF {
            return Err(AxisConfigBuildError::ReplyIdOutOfRange(reply_id));
        }
        limits.check().map_err(AxisConfigBuildError::MitLimits)?;
        if !(torque_limit_nm.is_finite() && torque_limit_nm > 0.0) {
            return Err(AxisConfigBuildError::BadTorqueLimit);
        }
        let range = TorqueRange {
            min_nm: limits.t_min.max(-torque_limit_nm),
            max_nm: limits.t_max.min(torque_limit_nm),
        };
        if range.min_nm >= range.max_nm {
            return Err(AxisConfigBuildError::BadTorqueLimit);
        }
        Ok(Self {
            flavor,
            motor_id,
            reply_id,
            limits,
            range,
            target: PowerRequest::Disable,
            entered: false,
            damiao_status: None,
            feedback: Feedback::UNKNOWN,
            frame_kind: FrameKind::Classic,
        })
    }

    /// The same axis sending its frames as `kind` (classic, or CAN FD with or without
    /// bit-rate switch).
    pub const fn with_frame_kind(mut self, kind: FrameKind) -> Self {
        self.frame_kind = kind;
        self
    }

    /// The format of the frames the axis sends.
    pub const fn frame_kind(&self) -> FrameKind {
        self.frame_kind
    }

    /// The vendor variant.
    pub const fn flavor(&self) -> MitFlavor {
        self.flavor
    }

    fn id_matches(&self, id_byte: u8) -> bool {
        match self.flavor {
            MitFlavor::CubeMars => id_byte == self.motor_id,
            MitFlavor::Damiao => id_byte & 0x0F == self.motor_id & 0x0F,
        }
    }

    fn status(&self) -> AxisStatus {
        if self.feedback.updates == 0 {
            return AxisStatus::Unknown;
        }
        match (self.damiao_status, self.target) {
            (Some(s), _) if s != DAMIAO_DISABLED && s != DAMIAO_ENABLED => AxisStatus::Fault,
            (Some(DAMIAO_ENABLED), _) => AxisStatus::Enabled,
            (Some(_), PowerRequest::Enable) => AxisStatus::Enabling,
            (Some(_), PowerRequest::Disable) => AxisStatus::Disabled,
            // CubeMars reports nothing: what was commanded.
            (None, PowerRequest::Enable) if self.entered => AxisStatus::Enabled,
            (None, PowerRequest::Enable) => AxisStatus::Enabling,
            (None, PowerRequest::Disable) => AxisStatus::Disabled,
        }
    }

    fn frame(&self, bytes: [u8; 8]) -> CanFrame {
        CanFrame::from_valid(u16::from(self.motor_id), &bytes).short_as(self.frame_kind)
    }
}

impl DriveProtocol for MitDrive {
    fn kind(&self) -> ProtocolKind {
        match self.flavor {
            MitFlavor::CubeMars => ProtocolKind::MitCubeMars,
            MitFlavor::Damiao => ProtocolKind::MitDamiao,
        }
    }

    fn rx_ids(&self) -> CanIdList {
        CanIdList::new(&[u32::from(self.reply_id)])
    }

    fn owns(&self, frame: &CanFrame) -> bool {
        frame.id() == u32::from(self.reply_id)
            && !frame.is_empty()
            && self.id_matches(frame.raw_data()[0])
    }

    fn set_power(&mut self, request: PowerRequest) {
        self.target = request;
        self.feedback.status = self.status();
    }

    fn torque_range(&self) -> TorqueRange {
        self.range
    }

    /// Disabled: exit motor mode (FF..FD). Enabling: clear error (FF..FB, Damiao in fault),
    /// then enter motor mode (FF..FC) once, then `p = 0, v = 0, kp = 0, kd = 0, t`.
    fn command_frames(&mut self, torque_nm: f64) -> Result<CycleFrames, CommandEncodeError> {
        let t = self.range.check(torque_nm)?;
        let bytes = match self.target {
            PowerRequest::Disable => {
                self.entered = false;
                MitSpecial::ExitMotorMode.bytes()
            }
            PowerRequest::Enable if self.feedback.fault => {
                self.entered = false;
                MitSpecial::ClearError.bytes()
            }
            PowerRequest::Enable if !self.entered => {
                self.entered = true;
                MitSpecial::EnterMotorMode.bytes()
            }
            PowerRequest::Enable => {
                let l = &self.limits;
                let values = MitCommandValues {
                    // 0 unless the range excludes it (limits are checked: min < max).
                    p_rad: 0.0f64.max(l.p_min).min(l.p_max),
                    v_rad_s: 0.0f64.max(l.v_min).min(l.v_max),
                    kp: 0.0,
                    kd: 0.0,
                    t_nm: t,
                };
                // kp = kd = 0 never spells a special frame; the range check above keeps t valid.
                MitCommand::new(l, &values)
                    .map_err(|_| CommandEncodeError::TorqueOutOfRange {
                        torque_nm,
                        min_nm: self.range.min_nm,
                        max_nm: self.range.max_nm,
                    })?
                    .bytes()
            }
        };
        self.feedback.status = self.status();
        Ok(CycleFrames::one(self.frame(bytes)))
    }

    fn consume(&mut self, frame: &CanFrame) -> Result<Consumed, FrameDecodeError> {
        if frame.id() != u32::from(self.reply_id) {
            return Err(FrameDecodeError::UnknownId(frame.id()));
        }
        if self.flavor == MitFlavor::Damiao && frame.len() != 8 {
            return Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: frame.len(),
            });
        }
        let r = MitReply::from_frame(frame)?;
        if !self.id_matches(r.id_byte) {
            let got = match self.flavor {
                MitFlavor::CubeMars => r.id_byte,
                MitFlavor::Damiao => r.id_byte & 0x0F,
            };
            return Err(FrameDecodeError::WrongNode {
                expected: self.motor_id,
                got,
            });
        }
        let s = r.state(&self.limits);
        let fb = &mut self.feedback;
        fb.position_rad = s.position_rad;
        fb.velocity_rad_s = s.velocity_rad_s;
        fb.torque_nm = s.torque_nm;
        fb.updates = fb.updates.wrapping_add(1);
        fb.position_updates = fb.position_updates.wrapping_add(1);
        if self.flavor == MitFlavor::Damiao {
            let st = r.id_byte >> 4;
            self.damiao_status = Some(st);
            fb.raw_status = u16::from(st);
            fb.fault = st != DAMIAO_DISABLED && st != DAMIAO_ENABLED;
            // The motor dropped out of motor mode (e.g. its own CAN timeout): enter again.
            if st == DAMIAO_DISABLED {
                self.entered = false;
            }
        }
        self.feedback.status = self.status();
        Ok(Consumed::Feedback)
    }

    fn feedback(&self) -> Feedback {
        self.feedback
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::mit::{MitFrame, MitState};

    fn cubemars() -> MitDrive {
        MitDrive::new(MitFlavor::CubeMars, 1, 0x000, MitLimits::AK80_9, 10.0).unwrap()
    }

    fn damiao() -> MitDrive {
        MitDrive::new(MitFlavor::Damiao, 2, 0x012, MitLimits::DM_J4310, 20.0).unwrap()
    }

    fn data(c: &CycleFrames) -> [u8; 8] {
        c.as_slice()[0].raw_data()
    }

    #[test]
    fn torque_range_is_limit_within_motor_range() {
        assert_eq!(
            cubemars().torque_range(),
            TorqueRange {
                min_nm: -10.0,
                max_nm: 10.0
            }
        );
        // DM-J4310 t range +-10 is tighter than the 20 N*m limit
        assert_eq!(
            damiao().torque_range(),
            TorqueRange {
                min_nm: -10.0,
                max_nm: 10.0
            }
        );
    }

    #[test]
    fn cubemars_enable_sequence_exact_bytes() {
        let mut d = cubemars();
        assert_eq!(d.rx_ids().as_slice(), &[0x000]);
        // disabled: exit motor mode to id 1
        let c = d.command_frames(2.0).unwrap();
        assert_eq!(c.as_slice()[0].id(), 0x001);
        assert_eq!(data(&c), [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD]);
        d.set_power(PowerRequest::Enable);
        assert_eq!(
            data(&d.command_frames(2.0).unwrap()),
            MitSpecial::EnterMotorMode.bytes()
        );
        // then torque only: p 0x7FFF, v 0x7FF, kp 0, kd 0,
        // t = 2: (2 + 18) * 4095 / 36 = 2275 -> 0x8E3
        // bytes 7F FF 7F F0 00 00 (0<<4)|8 = 08 E3
        let c = d.command_frames(2.0).unwrap();
        assert_eq!(data(&c), [0x7F, 0xFF, 0x7F, 0xF0, 0x00, 0x00, 0x08, 0xE3]);
        assert_eq!(d.feedback().status, AxisStatus::Unknown); // no reply yet
                                                              // reply from motor 1 on id 0
        let r = CanFrame::new(0x000, &[0x01, 0x80, 0x00, 0x80, 0x08, 0x00]).unwrap();
        assert!(d.owns(&r));
        assert_eq!(d.consume(&r), Ok(Consumed::Feedback));
        let fb = d.feedback();
        assert_eq!(fb.status, AxisStatus::Enabled);
        assert!((fb.torque_nm - (2048.0 * 36.0 / 4095.0 - 18.0)).abs() < 1e-12);
        assert_eq!(fb.updates, 1);
        // disabling: exit motor mode again
        d.set_power(PowerRequest::Disable);
        assert_eq!(
            data(&d.command_frames(0.0).unwrap()),
            MitSpecial::ExitMotorMode.bytes()
        );
        assert_eq!(d.feedback().status, AxisStatus::Disabled);
    }

    #[test]
    fn command_rejects_bad_torque() {
        let mut d = cubemars();
        d.set_power(PowerRequest::Enable);
        assert_eq!(
            d.command_frames(f64::NAN),
            Err(CommandEncodeError::NonFiniteTorque)
        );
        assert!(matches!(
            d.command_frames(10.5),
            Err(CommandEncodeError::TorqueOutOfRange { .. })
        ));
    }

    #[test]
    fn replies_of_other_motors_are_not_owned_and_rejected() {
        let mut d = cubemars();
        let other = CanFrame::new(0x000, &[0x02, 0x80, 0x00, 0x80, 0x08, 0x00]).unwrap();
        assert!(!d.owns(&other));
        assert_eq!(
            d.consume(&other),
            Err(FrameDecodeError::WrongNode {
                expected: 1,
                got: 2
            })
        );
        let wrong_id = CanFrame::new(0x005, &[0x01, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            d.consume(&wrong_id),
            Err(FrameDecodeError::UnknownId(0x005))
        );
        let short = CanFrame::new(0x000, &[0x01, 0, 0]).unwrap();
        assert_eq!(
            d.consume(&short),
            Err(FrameDecodeError::WrongLength {
                expected: 6,
                got: 3
            })
        );
        assert!(!d.owns(&CanFrame::new(0x000, &[]).unwrap()));
        assert_eq!(d.feedback(), Feedback::UNKNOWN);
    }

    #[test]
    fn damiao_status_fault_clear_and_reenter() {
        let mut d = damiao();
        d.set_power(PowerRequest::Enable);
        assert_eq!(
            data(&d.command_frames(0.0).unwrap()),
            MitSpecial::EnterMotorMode.bytes()
        );
        // reply: id 2 | status 1 << 4 = 0x12; p, v, t mid codes; temps 30, 35 degC
        let ok = CanFrame::new(0x012, &[0x12, 0x80, 0x00, 0x80, 0x08, 0x00, 30, 35]).unwrap();
        assert_eq!(d.consume(&ok), Ok(Consumed::Feedback));
        assert_eq!(d.feedback().status, AxisStatus::Enabled);
        assert_eq!(d.feedback().raw_status, 1);
        // torque command now (DM-J4310 t +-10: t = 1: 11 * 4095 / 20 = 2252.25 -> 2252 = 0x8CC)
        let c = d.command_frames(1.0).unwrap();
        assert_eq!(c.as_slice()[0].id(), 0x002);
        assert_eq!(data(&c), [0x7F, 0xFF, 0x7F, 0xF0, 0x00, 0x00, 0x08, 0xCC]);
        // over-current: status 0xA -> 0xA2
        let oc = CanFrame::new(0x012, &[0xA2, 0x80, 0x00, 0x80, 0x08, 0x00, 30, 35]).unwrap();
        d.consume(&oc).unwrap();
        assert!(d.feedback().fault);
        assert_eq!(d.feedback().status, AxisStatus::Fault);
        assert_eq!(damiao_status_text(0xA), "over-current");
        // enabling from fault: clear error, then (after a clean reply) enter again
        assert_eq!(
            data(&d.command_frames(1.0).unwrap()),
            MitSpecial::ClearError.bytes()
        );
        let dis = CanFrame::new(0x012, &[0x02, 0x80, 0x00, 0x80, 0x08, 0x00, 30, 35]).unwrap();
        d.consume(&dis).unwrap();
        assert_eq!(d.feedback().status, AxisStatus::Enabling);
        assert_eq!(
            data(&d.command_frames(1.0).unwrap()),
            MitSpecial::EnterMotorMode.bytes()
        );
    }

    #[test]
    fn damiao_dropout_is_reentered() {
        let mut d = damiao();
        d.set_power(PowerRequest::Enable);
        assert_eq!(
            data(&d.command_frames(0.0).unwrap()),
            MitSpecial::EnterMotorMode.bytes()
        );
        let on = CanFrame::new(0x012, &[0x12, 0x80, 0x00, 0x80, 0x08, 0x00, 30, 35]).unwrap();
        d.consume(&on).unwrap();
        assert_ne!(
            data(&d.command_frames(0.0).unwrap()),
            MitSpecial::EnterMotorMode.bytes()
        );
        // the motor reports disabled (status 0: id byte 0x02) although enabled was requested
        let off = CanFrame::new(0x012, &[0x02, 0x80, 0x00, 0x80, 0x08, 0x00, 30, 35]).unwrap();
        d.consume(&off).unwrap();
        assert_eq!(d.feedback().status, AxisStatus::Enabling);
        assert_eq!(
            data(&d.command_frames(0.0).unwrap()),
            MitSpecial::EnterMotorMode.bytes()
        );
    }

    #[test]
    fn damiao_requires_8_bytes_and_matches_low_nibble() {
        let mut d = damiao();
        let six = CanFrame::new(0x012, &[0x12, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            d.consume(&six),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 6
            })
        );
        let other = CanFrame::new(0x012, &[0x13, 0, 0, 0, 0, 0, 0, 0]).unwrap();
        assert!(!d.owns(&other));
        assert_eq!(
            d.consume(&other),
            Err(FrameDecodeError::WrongNode {
                expected: 2,
                got: 3
            })
        );
    }

    #[test]
    fn damiao_over_can_fd_sends_fd_frames_with_brs_and_reads_fd_replies() {
        let mut d = damiao().with_frame_kind(FrameKind::Fd { brs: true });
        assert_eq!(d.frame_kind(), FrameKind::Fd { brs: true });
        // disabled: exit motor mode to id 2 as an FD frame with BRS, DLC 8
        let f = d.command_frames(0.0).unwrap().as_slice()[0];
        assert_eq!((f.id(), f.len(), f.dlc()), (0x002, 8, 8));
        assert_eq!(f.kind(), FrameKind::Fd { brs: true });
        assert_eq!(f.to_string(), "002##1FFFFFFFFFFFFFFFD");
        d.set_power(PowerRequest::Enable);
        let f = d.command_frames(0.0).unwrap().as_slice()[0];
        assert_eq!(f.to_string(), "002##1FFFFFFFFFFFFFFFC");
        // FD reply from motor 2, enabled (0x12): decoded as the classic one would be
        let r =
            CanFrame::new_fd(0x012, &[0x12, 0x80, 0x00, 0x80, 0x08, 0x00, 30, 35], true).unwrap();
        assert!(d.owns(&r));
        assert_eq!(d.consume(&r), Ok(Consumed::Feedback));
        assert_eq!(d.feedback().status, AxisStatus::Enabled);
        // t = 1 N*m: 0x8CC as in the classic test; same bytes, FD format with BRS
        let f = d.command_frames(1.0).unwrap().as_slice()[0];
        assert_eq!(f.to_string(), "002##17FFF7FF0000008CC");
        // FD without BRS: flags nibble 0
        let mut nobrs = damiao().with_frame_kind(FrameKind::Fd { brs: false });
        let f = nobrs.command_frames(0.0).unwrap().as_slice()[0];
        assert_eq!(f.to_string(), "002##0FFFFFFFFFFFFFFFD");
        // A 12-byte FD reply is not a Damiao reply
        let long = CanFrame::new_fd(0x012, &[0x12; 12], true).unwrap();
        assert_eq!(
            d.consume(&long),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 12
            })
        );
    }

    /// Host axis against a simulated motor built from the motor-side codec.
    #[test]
    fn closed_loop_with_simulated_motor() {
        let lim = MitLimits::AK80_9;
        let mut d = cubemars();
        d.set_power(PowerRequest::Enable);
        let mut motor_on = false;
        let mut applied = 0.0;
        for _ in 0..3 {
            let c = d.command_frames(-4.0).unwrap();
            match MitFrame::from_frame(&c.as_slice()[0]).unwrap() {
                MitFrame::Special(MitSpecial::EnterMotorMode) => motor_on = true,
                MitFrame::Special(_) => motor_on = false,
                MitFrame::Command(cmd) if motor_on => applied = cmd.values(&lim).t_nm,
                MitFrame::Command(_) => {}
            }
            let s = MitState {
                position_rad: 0.5,
                velocity_rad_s: 1.0,
                torque_nm: applied,
            };
            let reply = MitReply::saturating(&lim, 1, &s, None)
                .unwrap()
                .to_frame(0)
                .unwrap();
            d.consume(&reply).unwrap();
        }
        assert!(motor_on);
        // -4 N*m: 14 * 4095 / 36 = 1592.5 -> 1592 -> 1592 * 36 / 4095 - 18 = -4.00440 N*m
        assert!((applied - (1592.0 * 36.0 / 4095.0 - 18.0)).abs() < 1e-12);
        let fb = d.feedback();
        assert!((fb.torque_nm - applied).abs() <= 36.0 / 4095.0);
        assert!((fb.position_rad - 0.5).abs() <= 25.0 / 65535.0);
        assert!((fb.velocity_rad_s - 1.0).abs() <= 100.0 / 4095.0);
    }
}
