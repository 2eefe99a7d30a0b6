//! Every decoder fed with arbitrary frames: errors, never panics. Deterministic
//! xorshift generator so failures are reproducible.

use super::cia402::emcy::Emcy;
use super::cia402::heartbeat::{decode_heartbeat, HeartbeatConsumer};
use super::cia402::nmt::{decode_nmt, decode_sync};
use super::cia402::sdo::{match_response_frame, SdoRequest, SdoResponse};
use super::cia402::startup::{TPDO1_MAPPING, TPDO2_MAPPING};
use super::cia402::NodeId;
use super::mit::{MitFrame, MitLimits, MitReply};
use super::*;

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
}

fn axes() -> Vec<AnyDrive> {
    let scaling = AxisScaling {
        increments_per_rad: 1000.0,
        rated_torque_mnm: 1500,
        mit_limits: MitLimits::AK80_9,
    };
    [
        ProtocolKind::Cia402Cst,
        ProtocolKind::MitCubeMars,
        ProtocolKind::MitDamiao,
    ]
    .iter()
    .map(|&protocol| {
        AnyDrive::from_config(&AxisConfig {
            protocol,
            node_id: 1,
            mit_reply_id: 0,
            scaling,
            torque_limit_nm: 2.0,
        })
        .unwrap()
    })
    .collect()
}

#[test]
fn arbitrary_frames_never_panic_and_errors_leave_feedback_unchanged() {
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let node = NodeId::new(1).unwrap();
    let mut axes = axes();
    let mut hb = HeartbeatConsumer::new(node, 1000);
    let (mut ok, mut err) = (0u32, 0u32);
    for i in 0..200_000u32 {
        let r = rng.next();
        // ids concentrated on the ids the decoders care about, plus random ones
        let id = match r % 4 {
            0 => (r >> 8) as u32 & 0x7FF,
            _ => [0x000, 0x080, 0x081, 0x181, 0x281, 0x581, 0x601, 0x701][(r >> 8) as usize % 8],
        };
        let len = (r >> 20) as u8 % 9;
        let data = rng.next().to_le_bytes();
        let f = CanFrame::from_parts(id, len, data).unwrap();
        let _ = decode_nmt(&f);
        let _ = decode_sync(&f);
        let _ = decode_heartbeat(&f, node);
        let _ = hb.observe(u64::from(i), &f);
        let _ = hb.status(u64::from(i));
        let _ = Emcy::from_frame(&f, node);
        let _ = SdoRequest::from_frame(&f, node);
        let _ = SdoResponse::from_frame(&f, node);
        let _ = match_response_frame(&SdoRequest::upload(0x6041, 0), &f, node);
        let _ = TPDO1_MAPPING.decode(f.id(), &f);
        let _ = TPDO2_MAPPING.decode(f.id(), &f);
        let _ = MitFrame::from_frame(&f);
        if let Ok(reply) = MitReply::from_frame(&f) {
            let s = reply.state(&MitLimits::AK80_9);
            assert!(s.position_rad.is_finite() && s.torque_nm.is_finite());
        }
        for a in &mut axes {
            let before = a.feedback();
            match a.consume(&f) {
                Ok(_) => ok += 1,
                Err(_) => {
                    err += 1;
                    assert_eq!(a.feedback(), before, "{f} changed feedback on error");
                }
            }
            let fb = a.feedback();
            assert!(fb.position_rad.is_finite() && fb.velocity_rad_s.is_finite());
            assert!(fb.torque_nm.is_finite());
            if i % 7 == 0 {
                a.set_power(if r & 1 == 0 {
                    PowerRequest::Enable
                } else {
                    PowerRequest::Disable
                });
            }
            let t = f64::from((r >> 40) as u16 as i16) / 8000.0; // -4.1..4.1 N*m
            match a.command_frames(t) {
                Ok(c) => assert_eq!(c.as_slice().len(), 1),
                Err(e) => assert!(t.abs() > 2.0, "{e} for {t}"),
            }
        }
    }
    // the generator must hit both outcomes, or this test proves nothing
    assert!(ok > 1000 && err > 1000, "ok {ok} err {err}");
}

#[test]
fn sdo_server_answers_every_request_frame_or_rejects_it() {
    let node = NodeId::new(1).unwrap();
    // all command bytes with a fixed body: decode, re-encode, decode again is stable
    for cmd in 0..=255u8 {
        let f = CanFrame::new(0x601, &[cmd, 0x40, 0x60, 0x00, 1, 2, 3, 4]).unwrap();
        if let Ok(req) = SdoRequest::from_frame(&f, node) {
            assert_eq!(SdoRequest::from_frame(&req.to_frame(node), node), Ok(req));
        }
        let g = CanFrame::new(0x581, &[cmd, 0x40, 0x60, 0x00, 1, 2, 3, 4]).unwrap();
        if let Ok(resp) = SdoResponse::from_frame(&g, node) {
            assert_eq!(
                SdoResponse::from_frame(&resp.to_frame(node), node),
                Ok(resp)
            );
        }
    }
}
