//! [`Cia402CstDrive`]: a CiA 402 drive in cyclic synchronous torque mode behind the
//! [`DriveProtocol`] trait. Per cycle the host sends RPDO1 (controlword + target torque);
//! the bus layer sends one SYNC per cycle for all drives; each drive answers with
//! TPDO1 (statusword, torque, position) and, with [`CstPdoMapping::Standard`], TPDO2
//! (velocity actual; [`CstPdoMapping::Compact`] leaves it out).

use super::emcy::Emcy;
use super::heartbeat::decode_heartbeat;
use super::objects::{per_mille_to_torque_nm, torque_nm_to_per_mille};
use super::pdo::sign_extend;
use super::pdo::PdoBits;
use super::sdo::SdoResponse;
use super::startup::{CstPdoMapping, TPDO1_MAPPING, TPDO2_MAPPING};
use super::state::{next_controlword, PowerState, PowerTarget};
use super::{NodeId, COB_EMCY, COB_HEARTBEAT, COB_RPDO1, COB_SDO_TX, COB_TPDO1, COB_TPDO2};
use crate::drive::protocol::{
    AxisStatus, CanIdList, CommandEncodeError, Consumed, CycleFrames, DriveProtocol, Feedback,
    PowerRequest, ProtocolKind, TorqueRange,
};
use crate::drive::{AxisConfigBuildError, CanFrame, FrameDecodeError};

/// A CiA 402 CST axis. Build it through [`crate::drive::AnyDrive::from_config`] or
/// [`Cia402CstDrive::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cia402CstDrive {
    node: NodeId,
    increments_per_rad: f64,
    rated_torque_mnm: u32,
    torque_limit_nm: f64,
    pdo_mapping: CstPdoMapping,
    target: PowerTarget,
    last_cw: u16,
    state: Option<PowerState>,
    feedback: Feedback,
}

impl Cia402CstDrive {
    /// Axis on `node`; `increments_per_rad` (finite, > 0) scales 0x6064 / 0x606C,
    /// `rated_torque_mnm` (0x6076, mN*m, > 0) scales 0x6071 / 0x6077, commands are limited
    /// to `+-torque_limit_nm` N*m (finite, > 0, at most 32767 per mille). Starts disabled,
    /// with [`CstPdoMapping::Standard`] (see [`Self::with_pdo_mapping`]).
    pub fn new(
        node: NodeId,
        increments_per_rad: f64,
        rated_torque_mnm: u32,
        torque_limit_nm: f64,
    ) -> Result<Self, AxisConfigBuildError> {
        if !(increments_per_rad.is_finite() && increments_per_rad > 0.0) {
            return Err(AxisConfigBuildError::BadIncrementsPerRad);
        }
        if rated_torque_mnm == 0 {
            return Err(AxisConfigBuildError::ZeroRatedTorque);
        }
        if !(torque_limit_nm.is_finite() && torque_limit_nm > 0.0)
            || torque_nm_to_per_mille(torque_limit_nm, rated_torque_mnm).is_err()
        {
            return Err(AxisConfigBuildError::BadTorqueLimit);
        }
        Ok(Self {
            node,
            increments_per_rad,
            rated_torque_mnm,
            torque_limit_nm,
            pdo_mapping: CstPdoMapping::Standard,
            target: PowerTarget::SwitchOnDisabled,
            last_cw: 0,
            state: None,
            feedback: Feedback::UNKNOWN,
        })
    }

    /// The same axis exchanging the PDOs of `mapping` (the start-up plan must install the
    /// same one). With [`CstPdoMapping::Compact`] TPDO2 is not received, and
    /// [`Feedback::velocity_rad_s`] stays 0: the drive sends no velocity.
    pub const fn with_pdo_mapping(mut self, mapping: CstPdoMapping) -> Self {
        self.pdo_mapping = mapping;
        self
    }

    /// The PDO mapping this axis decodes.
    pub const fn pdo_mapping(&self) -> CstPdoMapping {
        self.pdo_mapping
    }

    /// The CAN ids a CiA 402 axis on `node` with `mapping` receives: its TPDOs (in the
    /// mapping's order), EMCY, heartbeat and SDO responses.
    pub fn rx_ids_of(node: NodeId, mapping: CstPdoMapping) -> CanIdList {
        let mut ids = [0u32; 8];
        let mut len = 0;
        let tpdos = mapping.pdos().iter().filter(|(ch, _)| !ch.is_rpdo());
        let tpdo_ids = tpdos.map(|(ch, _)| u32::from(ch.default_cob_id(node)));
        let services = [COB_EMCY, COB_HEARTBEAT, COB_SDO_TX].map(|fc| u32::from(node.cob_id(fc)));
        for (slot, id) in ids.iter_mut().zip(tpdo_ids.chain(services)) {
            *slot = id;
            len += 1;
        }
        CanIdList::new(&ids[..len])
    }

    /// The node id.
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Last decoded power state (`None` before the first TPDO1).
    pub const fn power_state(&self) -> Option<PowerState> {
        self.state
    }

    /// Controlword sent in the last command.
    pub const fn last_controlword(&self) -> u16 {
        self.last_cw
    }

    fn status_of(&self, s: PowerState) -> AxisStatus {
        match (s, self.target) {
            (PowerState::OperationEnabled, PowerTarget::OperationEnabled) => AxisStatus::Enabled,
            (PowerState::Fault | PowerState::FaultReactionActive, _) => AxisStatus::Fault,
            (_, PowerTarget::OperationEnabled) => AxisStatus::Enabling,
            // Operation enabled while disabling counts as still enabled (torque on).
            (PowerState::OperationEnabled, PowerTarget::SwitchOnDisabled) => AxisStatus::Enabled,
            (_, PowerTarget::SwitchOnDisabled) => AxisStatus::Disabled,
        }
    }

    /// Encoder increments (or increments/s) -> rad (or rad/s).
    fn increments_to_rad(&self, increments: i32) -> f64 {
        f64::from(increments) / self.increments_per_rad
    }
}

impl DriveProtocol for Cia402CstDrive {
    fn kind(&self) -> ProtocolKind {
        ProtocolKind::Cia402Cst
    }

    fn rx_ids(&self) -> CanIdList {
        Self::rx_ids_of(self.node, self.pdo_mapping)
    }

    /// The mapping's TPDOs: 2 ([`CstPdoMapping::Standard`]) or 1 (compact) per SYNC.
    fn feedback_frames_per_cycle(&self) -> u8 {
        self.pdo_mapping.tpdos_per_sync()
    }

    fn owns(&self, frame: &CanFrame) -> bool {
        self.rx_ids().contains(frame.id())
    }

    fn set_power(&mut self, request: PowerRequest) {
        self.target = match request {
            PowerRequest::Enable => PowerTarget::OperationEnabled,
            PowerRequest::Disable => PowerTarget::SwitchOnDisabled,
        };
        if let Some(s) = self.state {
            self.feedback.status = self.status_of(s);
        }
    }

    fn torque_range(&self) -> TorqueRange {
        TorqueRange {
            min_nm: -self.torque_limit_nm,
            max_nm: self.torque_limit_nm,
        }
    }

    /// RPDO1 `[controlword LE, target torque LE]`. The controlword walks the state
    /// machine (see [`next_controlword`]); before the first statusword it is 0x0000
    /// (disable voltage). Target torque is 0 unless the drive was last seen in
    /// Operation enabled and enabling is requested.
    fn command_frames(&mut self, torque_nm: f64) -> Result<CycleFrames, CommandEncodeError> {
        let torque_nm = self.torque_range().check(torque_nm)?;
        let cw = match self.state {
            Some(s) => next_controlword(s, self.target, self.last_cw).controlword,
            None => 0x0000,
        };
        let torque_on = self.state == Some(PowerState::OperationEnabled)
            && self.target == PowerTarget::OperationEnabled;
        let pm = if torque_on {
            torque_nm_to_per_mille(torque_nm, self.rated_torque_mnm).map_err(|_| {
                CommandEncodeError::TorqueOutOfRange {
                    torque_nm,
                    min_nm: -self.torque_limit_nm,
                    max_nm: self.torque_limit_nm,
                }
            })?
        } else {
            0
        };
        self.last_cw = cw;
        let c = cw.to_le_bytes();
        let t = pm.to_le_bytes();
        Ok(CycleFrames::one(CanFrame::from_valid(
            self.node.cob_id(COB_RPDO1),
            &[c[0], c[1], t[0], t[1]],
        )))
    }

    fn consume(&mut self, frame: &CanFrame) -> Result<Consumed, FrameDecodeError> {
        let n = self.node;
        let id = frame.id();
        if id == u32::from(n.cob_id(COB_TPDO1)) {
            let v = TPDO1_MAPPING.decode(id, frame)?;
            let raw = v.as_slice();
            let (sw, tq, pos) = match raw {
                [sw, tq, pos] => (*sw as u16, *tq, *pos),
                _ => {
                    return Err(FrameDecodeError::WrongLength {
                        expected: 8,
                        got: frame.len(),
                    })
                }
            };
            let state = PowerState::from_statusword(sw)
                .map_err(|_| FrameDecodeError::InvalidValue(u32::from(sw)))?;
            self.state = Some(state);
            let position_rad = self.increments_to_rad(sign_extend(pos, PdoBits::B32));
            let fb = &mut self.feedback;
            fb.raw_status = sw;
            fb.torque_nm =
                per_mille_to_torque_nm(sign_extend(tq, PdoBits::B16) as i16, self.rated_torque_mnm);
            fb.position_rad = position_rad;
            fb.fault = state.is_fault();
            fb.updates = fb.updates.wrapping_add(1);
            fb.position_updates = fb.position_updates.wrapping_add(1);
            self.feedback.status = self.status_of(state);
            Ok(Consumed::Feedback)
        } else if id == u32::from(n.cob_id(COB_TPDO2)) && self.pdo_mapping.carries_velocity() {
            let v = TPDO2_MAPPING.decode(id, frame)?;
            let vel = v.get(0).unwrap_or(0);
            self.feedback.velocity_rad_s = self.increments_to_rad(sign_extend(vel, PdoBits::B32));
            self.feedback.updates = self.feedback.updates.wrapping_add(1);
            Ok(Consumed::Feedback)
        } else if id == u32::from(n.cob_id(COB_EMCY)) {
            Ok(Consumed::Emergency(Emcy::from_frame(frame, n)?))
        } else if id == u32::from(n.cob_id(COB_HEARTBEAT)) {
            Ok(Consumed::Heartbeat(decode_heartbeat(frame, n)?))
        } else if id == u32::from(n.cob_id(COB_SDO_TX)) {
            Ok(Consumed::Sdo(SdoResponse::from_frame(frame, n)?))
        } else {
            Err(FrameDecodeError::UnknownId(id))
        }
    }

    fn feedback(&self) -> Feedback {
        self.feedback
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::cia402::emcy::Emcy;
    use crate::drive::cia402::heartbeat::{encode_heartbeat, NmtState};
    use crate::drive::cia402::startup::RPDO1_MAPPING;
    use crate::drive::cia402::state::{
        drive_event, drive_transition, DriveEvent, SW_REMOTE, SW_VOLTAGE_ENABLED,
    };

    const INC_PER_RAD: f64 = 4096.0 / std::f64::consts::TAU;

    fn drive() -> Cia402CstDrive {
        // node 3, 4096 increments/rev, rated 2000 mN*m, limit 3 N*m
        Cia402CstDrive::new(NodeId::new(3).unwrap(), INC_PER_RAD, 2000, 3.0).unwrap()
    }

    fn tpdo1(sw: u16, torque_pm: i16, pos: i32) -> CanFrame {
        TPDO1_MAPPING
            .encode(0x183, &[u32::from(sw), torque_pm as u16 as u32, pos as u32])
            .unwrap()
    }

    #[test]
    fn rx_ids_and_ownership() {
        let d = drive();
        // TPDO1 0x180+3, TPDO2 0x280+3, EMCY 0x080+3, heartbeat 0x700+3, SDO 0x580+3
        assert_eq!(d.rx_ids().as_slice(), &[0x183, 0x283, 0x083, 0x703, 0x583]);
        assert!(d.owns(&CanFrame::new(0x283, &[0; 4]).unwrap()));
        assert!(!d.owns(&CanFrame::new(0x184, &[0; 8]).unwrap()));
        assert_eq!(d.kind(), ProtocolKind::Cia402Cst);
    }

    #[test]
    fn compact_mapping_expects_no_tpdo2() {
        let mut d = drive().with_pdo_mapping(CstPdoMapping::Compact);
        assert_eq!(d.pdo_mapping(), CstPdoMapping::Compact);
        // TPDO1 0x183, EMCY 0x083, heartbeat 0x703, SDO 0x583
        assert_eq!(d.rx_ids().as_slice(), &[0x183, 0x083, 0x703, 0x583]);
        assert_eq!(d.feedback_frames_per_cycle(), 1);
        assert_eq!(drive().feedback_frames_per_cycle(), 2);
        // TPDO1 is decoded as in the standard mapping: one frame is the whole sample.
        let f = tpdo1(0x0237, -150, 1024);
        assert_eq!(d.consume(&f), Ok(Consumed::Feedback));
        let fb = d.feedback();
        assert!((fb.position_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((fb.torque_nm + 0.3).abs() < 1e-12);
        assert_eq!((fb.updates, fb.position_updates), (1, 1));
        assert_eq!(fb.velocity_rad_s, 0.0);
        // A velocity frame on 0x283 is not this axis's: not owned, refused, nothing changes.
        let v = CanFrame::new(0x283, &[0x00, 0xF8, 0xFF, 0xFF]).unwrap();
        assert!(!d.owns(&v));
        assert_eq!(d.consume(&v), Err(FrameDecodeError::UnknownId(0x283)));
        assert_eq!(d.feedback(), fb);
        // The command is the standard RPDO1: controlword 0x000F, 1 N*m = 500 per mille.
        d.set_power(PowerRequest::Enable);
        let c = d.command_frames(1.0).unwrap();
        assert_eq!(c.as_slice()[0].id(), 0x203);
        assert_eq!(c.as_slice()[0].data(), &[0x0F, 0x00, 0xF4, 0x01]);
    }

    #[test]
    fn first_command_is_disable_voltage_with_zero_torque() {
        let mut d = drive();
        d.set_power(PowerRequest::Enable);
        let f = d.command_frames(1.0).unwrap();
        // RPDO1 0x200+3 = 0x203: controlword 0x0000 -> 00 00, torque 0 -> 00 00
        assert_eq!(f.as_slice().len(), 1);
        assert_eq!(f.as_slice()[0].id(), 0x203);
        assert_eq!(f.as_slice()[0].data(), &[0x00, 0x00, 0x00, 0x00]);
        assert_eq!(d.feedback().status, AxisStatus::Unknown);
    }

    #[test]
    fn feedback_scaling_exact() {
        let mut d = drive();
        // statusword 0x0237 (operation enabled), torque -150 per mille, position 1024 inc
        // bytes: 37 02 | 6A FF (-150 = 0xFF6A) | 00 04 00 00
        let f = tpdo1(0x0237, -150, 1024);
        assert_eq!(f.data(), &[0x37, 0x02, 0x6A, 0xFF, 0x00, 0x04, 0x00, 0x00]);
        assert_eq!(d.consume(&f), Ok(Consumed::Feedback));
        let fb = d.feedback();
        // 1024 inc of 4096/rev = pi/2 rad; -150 per mille of 2 N*m = -0.3 N*m
        assert!((fb.position_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((fb.torque_nm + 0.3).abs() < 1e-12);
        assert_eq!(fb.raw_status, 0x0237);
        assert!(!fb.fault);
        assert_eq!((fb.updates, fb.position_updates), (1, 1));
        // velocity -2048 inc/s = -pi rad/s: -2048 = 0xFFFFF800 -> 00 F8 FF FF
        let v = CanFrame::new(0x283, &[0x00, 0xF8, 0xFF, 0xFF]).unwrap();
        assert_eq!(d.consume(&v), Ok(Consumed::Feedback));
        assert!((d.feedback().velocity_rad_s + std::f64::consts::PI).abs() < 1e-12);
        // The velocity PDO is feedback, but no new position.
        assert_eq!(
            (d.feedback().updates, d.feedback().position_updates),
            (2, 1)
        );
    }

    #[test]
    fn enabled_command_exact_bytes() {
        let mut d = drive();
        d.set_power(PowerRequest::Enable);
        d.consume(&tpdo1(0x0237, 0, 0)).unwrap();
        assert_eq!(d.feedback().status, AxisStatus::Enabled);
        let f = d.command_frames(1.0).unwrap();
        // controlword 0x000F -> 0F 00; 1 N*m of 2 N*m = 500 per mille = 0x01F4 -> F4 01
        assert_eq!(f.as_slice()[0].data(), &[0x0F, 0x00, 0xF4, 0x01]);
        let vals = RPDO1_MAPPING.decode(0x203, &f.as_slice()[0]).unwrap();
        assert_eq!(vals.as_slice(), &[0x000F, 500]);
        // -3 N*m = -1500 per mille = 0xFA24 -> 24 FA
        let f = d.command_frames(-3.0).unwrap();
        assert_eq!(f.as_slice()[0].data(), &[0x0F, 0x00, 0x24, 0xFA]);
        // disabling: controlword 0x0000, torque 0 at once
        d.set_power(PowerRequest::Disable);
        let f = d.command_frames(1.0).unwrap();
        assert_eq!(f.as_slice()[0].data(), &[0x00, 0x00, 0x00, 0x00]);
    }

    #[test]
    fn command_rejects_bad_torque() {
        let mut d = drive();
        assert_eq!(
            d.command_frames(f64::NAN),
            Err(CommandEncodeError::NonFiniteTorque)
        );
        assert_eq!(
            d.command_frames(3.5),
            Err(CommandEncodeError::TorqueOutOfRange {
                torque_nm: 3.5,
                min_nm: -3.0,
                max_nm: 3.0
            })
        );
        // a rejected command does not change the controlword history
        assert_eq!(d.last_controlword(), 0);
    }

    #[test]
    fn consume_other_services_and_rejections() {
        let mut d = drive();
        let n = d.node();
        let e = Emcy {
            error_code: 0x8130,
            error_register: 0x11,
            manufacturer: [0; 5],
        };
        assert_eq!(d.consume(&e.to_frame(n)), Ok(Consumed::Emergency(e)));
        assert_eq!(
            d.consume(&encode_heartbeat(n, NmtState::Operational)),
            Ok(Consumed::Heartbeat(NmtState::Operational))
        );
        let ack = CanFrame::new(0x583, &[0x60, 0x17, 0x10, 0, 0, 0, 0, 0]).unwrap();
        assert!(matches!(
            d.consume(&ack),
            Ok(Consumed::Sdo(SdoResponse::DownloadAck { .. }))
        ));
        // wrong length TPDO1, undefined statusword, foreign id: errors, nothing changes
        let before = d.feedback();
        let short = CanFrame::new(0x183, &[0x37, 0x02]).unwrap();
        assert_eq!(
            d.consume(&short),
            Err(FrameDecodeError::WrongLength {
                expected: 8,
                got: 2
            })
        );
        assert_eq!(
            d.consume(&tpdo1(0x0001, 0, 0)),
            Err(FrameDecodeError::InvalidValue(0x0001))
        );
        assert_eq!(
            d.consume(&CanFrame::new(0x184, &[0; 8]).unwrap()),
            Err(FrameDecodeError::UnknownId(0x184))
        );
        assert_eq!(
            d.consume(&CanFrame::new(0x283, &[0; 8]).unwrap()),
            Err(FrameDecodeError::WrongLength {
                expected: 4,
                got: 8
            })
        );
        assert_eq!(d.feedback(), before);
        assert_eq!(d.power_state(), None);
    }

    #[test]
    fn persistent_fault_gets_a_fresh_reset_edge() {
        let mut d = drive();
        d.set_power(PowerRequest::Enable);
        let fault = PowerState::Fault.statusword_bits();
        let mut cws = Vec::new();
        for _ in 0..4 {
            d.consume(&tpdo1(fault, 0, 0)).unwrap();
            let f = d.command_frames(0.0).unwrap();
            cws.push(u16::from_le_bytes([
                f.as_slice()[0].data()[0],
                f.as_slice()[0].data()[1],
            ]));
        }
        // fault reset needs a rising edge of bit 7: 0x0080, 0x0000, 0x0080, 0x0000
        assert_eq!(cws, [0x0080, 0x0000, 0x0080, 0x0000]);
        assert_eq!(d.feedback().status, AxisStatus::Fault);
        assert!(d.feedback().fault);
    }

    /// Host axis against a drive simulated with the drive-side state machine: enabling
    /// from Fault reaches Operation enabled, and torque is only sent once enabled.
    #[test]
    fn closed_loop_enable_from_fault_and_disable() {
        let mut d = drive();
        let mut sim = PowerState::NotReadyToSwitchOn;
        let mut sim_prev_cw = 0u16;
        sim = drive_event(sim, DriveEvent::InitDone, 2);
        sim = drive_event(sim, DriveEvent::FaultDetected, 2);
        sim = drive_event(sim, DriveEvent::FaultReactionDone, 2);
        assert_eq!(sim, PowerState::Fault);
        d.set_power(PowerRequest::Enable);
        let mut cws = Vec::new();
        for _ in 0..8 {
            let sw = sim.statusword_bits() | SW_VOLTAGE_ENABLED | SW_REMOTE;
            d.consume(&tpdo1(sw, 0, 0)).unwrap();
            let f = d.command_frames(0.5).unwrap();
            let v = RPDO1_MAPPING.decode(0x203, &f.as_slice()[0]).unwrap();
            let (cw, t) = (v.as_slice()[0] as u16, v.as_slice()[1] as u16 as i16);
            if sim != PowerState::OperationEnabled {
                assert_eq!(t, 0, "torque sent in {sim}");
            }
            cws.push(cw);
            sim = drive_transition(sim, sim_prev_cw, cw, 2);
            sim_prev_cw = cw;
        }
        // first statusword: Fault -> 0x0080; then 0x0006, 0x0007, 0x000F, then hold 0x000F
        assert_eq!(&cws[..5], &[0x0080, 0x0006, 0x0007, 0x000F, 0x000F]);
        assert_eq!(sim, PowerState::OperationEnabled);
        assert_eq!(d.feedback().status, AxisStatus::Enabled);
        // 0.5 N*m = 250 per mille once enabled
        let f = d.command_frames(0.5).unwrap();
        assert_eq!(f.as_slice()[0].data(), &[0x0F, 0x00, 0xFA, 0x00]);
        d.set_power(PowerRequest::Disable);
        let f = d.command_frames(0.0).unwrap();
        let cw = u16::from_le_bytes([f.as_slice()[0].data()[0], f.as_slice()[0].data()[1]]);
        sim = drive_transition(sim, sim_prev_cw, cw, 2);
        assert_eq!(sim, PowerState::SwitchOnDisabled);
        d.consume(&tpdo1(sim.statusword_bits(), 0, 0)).unwrap();
        assert_eq!(d.feedback().status, AxisStatus::Disabled);
    }
}
