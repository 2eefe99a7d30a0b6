//! Every decoder fed with arbitrary frames: errors, never panics. Deterministic
//! generator (the simulation's SplitMix64) so failures are reproducible.

use super::cia402::sdo::{SdoRequest, SdoResponse};
use super::cia402::NodeId;
use super::*;

/// 200 000 frame records for [`crate::fuzz::host_decoders`]: ids concentrated on the ones
/// node 1's decoders care about, plus random ones; every length; random data.
#[test]
fn arbitrary_frames_never_panic_and_errors_leave_feedback_unchanged() {
    let mut rng = crate::sim::Rng::new(0x9E37_79B9_7F4A_7C15);
    let mut data = Vec::with_capacity(200_000 * crate::fuzz::RECORD_BYTES);
    for _ in 0..200_000u32 {
        let r = rng.next_u64();
        let id = match r % 4 {
            0 => (r >> 8) as u16 & 0x7FF,
            _ => [0x000, 0x080, 0x081, 0x181, 0x281, 0x581, 0x601, 0x701][(r >> 8) as usize % 8],
        };
        data.extend_from_slice(&id.to_le_bytes());
        data.push((r >> 20) as u8 % 9);
        data.extend_from_slice(&rng.next_u64().to_le_bytes());
        data.extend_from_slice(&((r >> 40) as u16).to_le_bytes());
    }
    let counts = crate::fuzz::host_decoders(&data);
    // the generator must hit both outcomes, or this test proves nothing
    assert!(
        counts.accepted > 1000 && counts.refused > 1000,
        "{counts:?}"
    );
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
