//! Per-axis configuration and [`AnyDrive`], the enum over every [`DriveProtocol`]
//! implementation (static dispatch, no allocation).

use super::cia402::startup::CstPdoMapping;
use super::cia402::{Cia402CstDrive, NodeId};
use super::mit::{MitDrive, MitFlavor, MitLimits, MitLimitsCheckError};
use super::protocol::{
    CanIdList, CommandEncodeError, Consumed, CycleFrames, DriveProtocol, Feedback, PowerRequest,
    ProtocolKind, TorqueRange,
};
use super::{CanFrame, FrameDecodeError, FrameKind};

/// Scaling of one axis. Fields a protocol does not use are ignored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisScaling {
    /// CiA 402: encoder increments per radian of 0x6064 / 0x606C (> 0).
    pub increments_per_rad: f64,
    /// CiA 402: motor rated torque 0x6076, mN*m (> 0): the per-mille base.
    pub rated_torque_mnm: u32,
    /// MIT: the motor's ranges.
    pub mit_limits: MitLimits,
}

/// Configuration of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisConfig {
    /// Wire protocol.
    pub protocol: ProtocolKind,
    /// CANopen node id (1..=127) or MIT motor id / command CAN id (1..=127).
    pub node_id: u8,
    /// MIT: CAN id the motor replies on ("master id", 0..=0x7FF); ignored for CiA 402.
    pub mit_reply_id: u16,
    /// CiA 402: which PDOs the cyclic exchange uses; ignored for MIT.
    pub pdo_mapping: CstPdoMapping,
    /// Scaling.
    pub scaling: AxisScaling,
    /// Largest torque command magnitude, N*m (> 0).
    pub torque_limit_nm: f64,
    /// MIT: the format of the axis's frames (classic, or CAN FD with or without BRS);
    /// CiA 402 axes send classic frames whatever it says.
    pub frame_kind: FrameKind,
}

/// Why an [`AxisConfig`] is unusable.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum AxisConfigBuildError {
    /// Node / motor id outside 1..=127 (the value).
    #[error("node / motor id {0} outside 1..=127")]
    NodeIdOutOfRange(u8),
    /// `increments_per_rad` not finite or not > 0.
    #[error("increments per rad must be finite and > 0")]
    BadIncrementsPerRad,
    /// `rated_torque_mnm` is 0.
    #[error("rated torque must be > 0 mN*m")]
    ZeroRatedTorque,
    /// `torque_limit_nm` not finite or not > 0, above the i16 per-mille range (CiA 402),
    /// or leaving an empty range within `[t_min, t_max]` (MIT).
    #[error("torque limit must be finite, > 0 and representable in per mille")]
    BadTorqueLimit,
    /// MIT limits unusable.
    #[error("{0}")]
    MitLimits(MitLimitsCheckError),
    /// MIT reply id above 0x7FF (the value).
    #[error("MIT reply id {0:#x} exceeds 0x7ff")]
    ReplyIdOutOfRange(u16),
}

/// Any supported drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyDrive {
    /// CiA 402 CST.
    Cia402(Cia402CstDrive),
    /// MIT mode.
    Mit(MitDrive),
}

impl AnyDrive {
    /// Validate `cfg` and build the drive (initially disabled).
    pub fn from_config(cfg: &AxisConfig) -> Result<Self, AxisConfigBuildError> {
        let s = &cfg.scaling;
        match cfg.protocol {
            ProtocolKind::Cia402Cst => {
                let node = NodeId::new(cfg.node_id)
                    .map_err(|_| AxisConfigBuildError::NodeIdOutOfRange(cfg.node_id))?;
                Ok(Self::Cia402(
                    Cia402CstDrive::new(
                        node,
                        s.increments_per_rad,
                        s.rated_torque_mnm,
                        cfg.torque_limit_nm,
                    )?
                    .with_pdo_mapping(cfg.pdo_mapping),
                ))
            }
            ProtocolKind::MitCubeMars | ProtocolKind::MitDamiao => {
                let flavor = if cfg.protocol == ProtocolKind::MitDamiao {
                    MitFlavor::Damiao
                } else {
                    MitFlavor::CubeMars
                };
                Ok(Self::Mit(
                    MitDrive::new(
                        flavor,
                        cfg.node_id,
                        cfg.mit_reply_id,
                        s.mit_limits,
                        cfg.torque_limit_nm,
                    )?
                    .with_frame_kind(cfg.frame_kind),
                ))
            }
        }
    }
}

impl DriveProtocol for AnyDrive {
    fn kind(&self) -> ProtocolKind {
        match self {
            Self::Cia402(d) => d.kind(),
            Self::Mit(d) => d.kind(),
        }
    }
    fn rx_ids(&self) -> CanIdList {
        match self {
            Self::Cia402(d) => d.rx_ids(),
            Self::Mit(d) => d.rx_ids(),
        }
    }
    fn owns(&self, frame: &CanFrame) -> bool {
        match self {
            Self::Cia402(d) => d.owns(frame),
            Self::Mit(d) => d.owns(frame),
        }
    }
    fn set_power(&mut self, request: PowerRequest) {
        match self {
            Self::Cia402(d) => d.set_power(request),
            Self::Mit(d) => d.set_power(request),
        }
    }
    fn torque_range(&self) -> TorqueRange {
        match self {
            Self::Cia402(d) => d.torque_range(),
            Self::Mit(d) => d.torque_range(),
        }
    }
    fn command_frames(&mut self, torque_nm: f64) -> Result<CycleFrames, CommandEncodeError> {
        match self {
            Self::Cia402(d) => d.command_frames(torque_nm),
            Self::Mit(d) => d.command_frames(torque_nm),
        }
    }
    fn feedback_frames_per_cycle(&self) -> u8 {
        match self {
            Self::Cia402(d) => d.feedback_frames_per_cycle(),
            Self::Mit(d) => d.feedback_frames_per_cycle(),
        }
    }
    fn consume(&mut self, frame: &CanFrame) -> Result<Consumed, FrameDecodeError> {
        match self {
            Self::Cia402(d) => d.consume(frame),
            Self::Mit(d) => d.consume(frame),
        }
    }
    fn feedback(&self) -> Feedback {
        match self {
            Self::Cia402(d) => d.feedback(),
            Self::Mit(d) => d.feedback(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(protocol: ProtocolKind) -> AxisConfig {
        AxisConfig {
            protocol,
            node_id: 3,
            mit_reply_id: 0,
            pdo_mapping: CstPdoMapping::Standard,
            scaling: AxisScaling {
                increments_per_rad: 4096.0 / std::f64::consts::TAU,
                rated_torque_mnm: 2000,
                mit_limits: MitLimits::AK80_9,
            },
            torque_limit_nm: 3.0,
            frame_kind: FrameKind::Classic,
        }
    }

    #[test]
    fn builds_each_protocol() {
        for k in [
            ProtocolKind::Cia402Cst,
            ProtocolKind::MitCubeMars,
            ProtocolKind::MitDamiao,
        ] {
            let d = AnyDrive::from_config(&cfg(k)).unwrap();
            assert_eq!(d.kind(), k);
            assert_eq!(
                d.torque_range(),
                TorqueRange {
                    min_nm: -3.0,
                    max_nm: 3.0
                }
            );
        }
        let d = AnyDrive::from_config(&cfg(ProtocolKind::Cia402Cst)).unwrap();
        assert_eq!(d.rx_ids().as_slice()[0], 0x183);
        assert_eq!(d.feedback_frames_per_cycle(), 2);
        let mut c = cfg(ProtocolKind::Cia402Cst);
        c.pdo_mapping = CstPdoMapping::Compact;
        let d = AnyDrive::from_config(&c).unwrap();
        // TPDO1 0x183, EMCY 0x083, heartbeat 0x703, SDO 0x583: no TPDO2 0x283
        assert_eq!(d.rx_ids().as_slice(), &[0x183, 0x083, 0x703, 0x583]);
        assert_eq!(d.feedback_frames_per_cycle(), 1);
        // MIT ignores the CiA 402 mapping: one reply per command
        c.protocol = ProtocolKind::MitDamiao;
        assert_eq!(
            AnyDrive::from_config(&c)
                .unwrap()
                .feedback_frames_per_cycle(),
            1
        );
        // The frame kind reaches the MIT codec; a CiA 402 axis stays classic.
        let mut c = cfg(ProtocolKind::MitDamiao);
        c.frame_kind = FrameKind::Fd { brs: true };
        let mut d = AnyDrive::from_config(&c).unwrap();
        let f = d.command_frames(0.0).unwrap().as_slice()[0];
        assert_eq!(f.to_string(), "003##1FFFFFFFFFFFFFFFD");
        c.protocol = ProtocolKind::Cia402Cst;
        let mut d = AnyDrive::from_config(&c).unwrap();
        assert!(d
            .command_frames(0.0)
            .unwrap()
            .as_slice()
            .iter()
            .all(|f| !f.is_fd()));
    }

    #[test]
    fn rejects_bad_configs() {
        let mut c = cfg(ProtocolKind::Cia402Cst);
        c.node_id = 0;
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::NodeIdOutOfRange(0))
        );
        let mut c = cfg(ProtocolKind::Cia402Cst);
        c.scaling.increments_per_rad = -1.0;
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::BadIncrementsPerRad)
        );
        let mut c = cfg(ProtocolKind::Cia402Cst);
        c.scaling.rated_torque_mnm = 0;
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::ZeroRatedTorque)
        );
        let mut c = cfg(ProtocolKind::Cia402Cst);
        c.torque_limit_nm = 100.0; // 50000 per mille of 2 N*m: not an i16
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::BadTorqueLimit)
        );
        let mut c = cfg(ProtocolKind::MitCubeMars);
        c.torque_limit_nm = f64::NAN;
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::BadTorqueLimit)
        );
        let mut c = cfg(ProtocolKind::MitDamiao);
        c.scaling.mit_limits.p_max = -20.0;
        assert!(matches!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::MitLimits(_))
        ));
        let mut c = cfg(ProtocolKind::MitDamiao);
        c.mit_reply_id = 0x800;
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::ReplyIdOutOfRange(0x800))
        );
    }

    #[test]
    fn mit_specific_rejections() {
        let mut c = cfg(ProtocolKind::MitCubeMars);
        c.node_id = 128;
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::NodeIdOutOfRange(128))
        );
        // torque range [5, 10] N*m with a 3 N*m limit leaves [5, 3]: empty
        let mut c = cfg(ProtocolKind::MitCubeMars);
        c.scaling.mit_limits.t_min = 5.0;
        c.scaling.mit_limits.t_max = 10.0;
        assert_eq!(
            AnyDrive::from_config(&c),
            Err(AxisConfigBuildError::BadTorqueLimit)
        );
        // CiA 402 ignores the MIT limits, MIT ignores the CiA 402 scaling
        let mut c = cfg(ProtocolKind::Cia402Cst);
        c.scaling.mit_limits.t_max = f64::NAN;
        assert!(AnyDrive::from_config(&c).is_ok());
        let mut c = cfg(ProtocolKind::MitDamiao);
        c.scaling.rated_torque_mnm = 0;
        assert!(AnyDrive::from_config(&c).is_ok());
    }

    #[test]
    fn trait_objects_work_too() {
        let mut axes: Vec<Box<dyn DriveProtocol>> = vec![
            Box::new(AnyDrive::from_config(&cfg(ProtocolKind::Cia402Cst)).unwrap()),
            Box::new(AnyDrive::from_config(&cfg(ProtocolKind::MitCubeMars)).unwrap()),
        ];
        for a in &mut axes {
            a.set_power(PowerRequest::Enable);
            assert_eq!(a.command_frames(0.0).unwrap().as_slice().len(), 1);
        }
    }
}
