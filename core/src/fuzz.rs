//! Fuzz target bodies for the core's wire-facing code: bytes in, invariants asserted, no
//! panic allowed. The same functions serve the coverage-guided targets in `fuzz/`
//! (cargo-fuzz, `scripts/fuzz.sh`) and the deterministic short runs of the test suite, so
//! what the fuzzer explores is what the tests run.
//!
//! Inputs are split into frame records of [`RECORD_BYTES`]: two bytes of CAN id (11 bits),
//! one of length (0..=8), eight of data, two of time step (us) for the simulated drives.

use crate::drive::cia402::emcy::Emcy;
use crate::drive::cia402::heartbeat::{decode_heartbeat, HeartbeatConsumer};
use crate::drive::cia402::nmt::{decode_nmt, decode_sync};
use crate::drive::cia402::sdo::{match_response_frame, SdoRequest, SdoResponse};
use crate::drive::cia402::startup::{TPDO1_MAPPING, TPDO2_MAPPING};
use crate::drive::cia402::state::PowerState;
use crate::drive::cia402::NodeId;
use crate::drive::mit::{MitFlavor, MitFrame, MitLimits, MitReply};
use crate::drive::{
    AnyDrive, AxisConfig, AxisScaling, CanFrame, DriveProtocol, PowerRequest, ProtocolKind,
};
use crate::model::{FrictionParams, JointParams, LinkParams};
use crate::sim::drive::SimMitDrive;
use crate::sim::drive::{FrameQueue, SimCia402Config, SimCia402Drive, SimDrive, SimMitConfig};
use crate::sim::PlantConfig;

/// Bytes per frame record.
pub const RECORD_BYTES: usize = 13;

/// One record: the frame and the time step before it, us.
fn records(data: &[u8]) -> impl Iterator<Item = (CanFrame, u64)> + '_ {
    data.chunks_exact(RECORD_BYTES).map(|r| {
        let id = u32::from(u16::from_le_bytes([r[0], r[1]])) & 0x7FF;
        let len = r[2] % 9;
        let mut d = [0u8; 8];
        d.copy_from_slice(&r[3..11]);
        let dt_us = u64::from(u16::from_le_bytes([r[11], r[12]]));
        let frame = CanFrame::from_parts(id, len, d).expect("11-bit id, length <= 8");
        (frame, dt_us)
    })
}

/// How many frames the host's drive codecs accepted and refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeCounts {
    pub accepted: u32,
    pub refused: u32,
}

/// Every host-side decoder of node 1 / motor 1 (NMT, SYNC, heartbeat and its consumer,
/// EMCY, SDO both ways, TPDO1/2, MIT frames and replies, and the three drive codecs)
/// fed with each frame: refusals leave a codec's feedback unchanged, everything decoded is
/// finite, and commands stay within the torque limit.
pub fn host_decoders(data: &[u8]) -> DecodeCounts {
    let node = NodeId::new(1).expect("constant");
    let scaling = AxisScaling {
        increments_per_rad: 1000.0,
        rated_torque_mnm: 1500,
        mit_limits: MitLimits::AK80_9,
    };
    let mut axes = [
        ProtocolKind::Cia402Cst,
        ProtocolKind::MitCubeMars,
        ProtocolKind::MitDamiao,
    ]
    .map(|protocol| {
        AnyDrive::from_config(&AxisConfig {
            protocol,
            node_id: 1,
            mit_reply_id: 0,
            pdo_mapping: Default::default(),
            scaling,
            torque_limit_nm: 2.0,
            frame_kind: Default::default(),
        })
        .expect("valid codec")
    });
    let mut heartbeat = HeartbeatConsumer::new(node, 1000);
    let mut counts = DecodeCounts::default();
    let mut t_us = 0u64;
    for (i, (f, dt_us)) in records(data).enumerate() {
        t_us += dt_us;
        let _ = decode_nmt(&f);
        let _ = decode_sync(&f);
        let _ = decode_heartbeat(&f, node);
        let _ = heartbeat.observe(t_us, &f);
        let _ = heartbeat.status(t_us);
        let _ = Emcy::from_frame(&f, node);
        if let Ok(req) = SdoRequest::from_frame(&f, node) {
            assert_eq!(SdoRequest::from_frame(&req.to_frame(node), node), Ok(req));
        }
        if let Ok(resp) = SdoResponse::from_frame(&f, node) {
            assert_eq!(
                SdoResponse::from_frame(&resp.to_frame(node), node),
                Ok(resp)
            );
        }
        let _ = match_response_frame(&SdoRequest::upload(0x6041, 0), &f, node);
        let _ = TPDO1_MAPPING.decode(f.id(), &f);
        let _ = TPDO2_MAPPING.decode(f.id(), &f);
        let _ = MitFrame::from_frame(&f);
        if let Ok(reply) = MitReply::from_frame(&f) {
            let s = reply.state(&MitLimits::AK80_9);
            assert!(s.position_rad.is_finite() && s.torque_nm.is_finite());
        }
        let torque_nm = f64::from(dt_us as u16 as i16) / 8000.0; // -4.1..4.1 N*m
        for a in &mut axes {
            let before = a.feedback();
            match a.consume(&f) {
                Ok(_) => counts.accepted += 1,
                Err(_) => {
                    counts.refused += 1;
                    assert_eq!(a.feedback(), before, "{f} changed feedback on error");
                }
            }
            let fb = a.feedback();
            assert!(fb.position_rad.is_finite() && fb.velocity_rad_s.is_finite());
            assert!(fb.torque_nm.is_finite());
            if i % 7 == 0 {
                a.set_power(if dt_us & 1 == 0 {
                    PowerRequest::Enable
                } else {
                    PowerRequest::Disable
                });
            }
            match a.command_frames(torque_nm) {
                Ok(c) => assert_eq!(c.as_slice().len(), 1),
                Err(e) => assert!(torque_nm.abs() > 2.0, "{e} for {torque_nm}"),
            }
        }
    }
    counts
}

/// The paper's motor without link or friction: the drives' protocol, not the physics,
/// is under test.
fn bare_plant() -> PlantConfig {
    let mut joint = JointParams::paper_default();
    joint.link = LinkParams::massless();
    joint.friction = FrictionParams::NONE;
    PlantConfig::new(joint)
}

/// The simulated CiA 402 drive (node 5) fed with each frame: its SDO server, NMT, PDO
/// mapping and power state machine. The plant stays finite, no torque outside
/// Operation enabled, the statusword always decodes, and every reply fits a frame queue.
/// Returns the frames the drive sent.
pub fn sim_cia402_drive(data: &[u8]) -> u64 {
    let node = NodeId::new(5).expect("constant");
    let mut drive = SimCia402Drive::new(SimCia402Config::new(node, bare_plant()))
        .expect("valid simulated drive");
    let mut out = FrameQueue::default();
    let (mut t_us, mut sent) = (0u64, 0u64);
    for (f, dt_us) in records(data) {
        t_us += dt_us;
        out.clear();
        drive.receive(t_us, &f, &mut out);
        drive.advance(t_us, &mut out);
        assert_eq!(out.dropped(), 0, "{f}: more replies than a queue holds");
        sent += out.as_slice().len() as u64;
        let t = drive.truth();
        assert!(t.plant.theta_rad.is_finite() && t.applied_torque_nm.is_finite());
        if drive.power_state() != PowerState::OperationEnabled {
            assert_eq!(drive.applied_torque_per_mille(), 0, "{f}");
        }
        assert!(PowerState::from_statusword(drive.statusword()).is_ok());
    }
    sent
}

/// The simulated Damiao MIT motor (id 1, replies on 0x11) fed with each frame: the plant
/// stays finite and every reply decodes within the motor's ranges. Returns the frames
/// the motor sent.
pub fn sim_mit_drive(data: &[u8]) -> u64 {
    let config = SimMitConfig::new(
        MitFlavor::Damiao,
        1,
        0x11,
        MitLimits::DM_J4310,
        bare_plant(),
    );
    let mut motor = SimMitDrive::new(config).expect("valid simulated motor");
    let mut out = FrameQueue::default();
    let (mut t_us, mut sent) = (0u64, 0u64);
    for (f, dt_us) in records(data) {
        t_us += dt_us;
        out.clear();
        motor.receive(t_us, &f, &mut out);
        motor.advance(t_us, &mut out);
        assert_eq!(out.dropped(), 0, "{f}: more replies than a queue holds");
        for reply in out.as_slice() {
            sent += 1;
            if let Ok(r) = MitReply::from_frame(reply) {
                let s = r.state(&MitLimits::DM_J4310);
                assert!(s.position_rad.is_finite() && s.torque_nm.is_finite());
            }
        }
        let t = motor.truth();
        assert!(t.plant.theta_rad.is_finite() && t.applied_torque_nm.is_finite());
    }
    sent
}
