//! SDO server tests: each abort code from a request designed for it (exact frames), the
//! PDO mapping rules, and a pseudo-random frame storm that must not break the drive.

use super::tests::{config, node, Rig, NODE};
use super::*;
use crate::drive::cia402::nmt::{encode_nmt, NmtCommand, NmtTarget};
use crate::drive::cia402::sdo::{SdoAbortCode, SdoData, SdoRequest};
use crate::drive::cia402::startup::HostLossReaction;
use crate::sim::Rng;

fn frame(id: u32, d: [u8; 8]) -> CanFrame {
    CanFrame::new(id, &d).unwrap()
}

/// Send an 8-byte request to 0x605, return the 8 bytes answered on 0x585.
fn ask(r: &mut Rig, d: [u8; 8]) -> [u8; 8] {
    r.sdo_raw(frame(0x600 + u32::from(NODE), d))
        .expect("no SDO answer")
        .raw_data()
}

fn write(r: &mut Rig, req: SdoRequest) -> [u8; 8] {
    r.sdo_raw(req.to_frame(node())).unwrap().raw_data()
}

#[test]
fn each_abort_code_from_its_request() {
    let mut r = Rig::new(config());
    // upload 0x1234:0, no such object: 80 34 12 00 | 00 00 02 06 (0x06020000 LE)
    assert_eq!(
        ask(&mut r, [0x40, 0x34, 0x12, 0x00, 0, 0, 0, 0]),
        [0x80, 0x34, 0x12, 0x00, 0x00, 0x00, 0x02, 0x06]
    );
    // upload 0x6041:1, no such subindex: 0x06090011 -> 11 00 09 06
    assert_eq!(
        ask(&mut r, [0x40, 0x41, 0x60, 0x01, 0, 0, 0, 0]),
        [0x80, 0x41, 0x60, 0x01, 0x11, 0x00, 0x09, 0x06]
    );
    // write statusword (RO): 2B 41 60 00 | 37 02: 0x06010002 -> 02 00 01 06
    assert_eq!(
        ask(&mut r, [0x2B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0]),
        [0x80, 0x41, 0x60, 0x00, 0x02, 0x00, 0x01, 0x06]
    );
    // read the write-only fault injection object 0x2000: 0x06010001 -> 01 00 01 06
    assert_eq!(
        ask(&mut r, [0x40, 0x00, 0x20, 0x00, 0, 0, 0, 0]),
        [0x80, 0x00, 0x20, 0x00, 0x01, 0x00, 0x01, 0x06]
    );
    // 0x6060 (i8) written with 2 bytes (2B): 0x06070010 -> 10 00 07 06
    assert_eq!(
        ask(&mut r, [0x2B, 0x60, 0x60, 0x00, 0x0A, 0x00, 0, 0]),
        [0x80, 0x60, 0x60, 0x00, 0x10, 0x00, 0x07, 0x06]
    );
    // 0x6060 = 3 (profile position, unsupported): 0x06090030 -> 30 00 09 06
    assert_eq!(
        ask(&mut r, [0x2F, 0x60, 0x60, 0x00, 0x03, 0, 0, 0]),
        [0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06]
    );
    // segmented download initiate of 0x1008:0 (21 = ccs 1, e 0, s 1): 0x05040001
    assert_eq!(
        ask(&mut r, [0x21, 0x08, 0x10, 0x00, 20, 0, 0, 0]),
        [0x80, 0x08, 0x10, 0x00, 0x01, 0x00, 0x04, 0x05]
    );
    // block upload initiate (A0) of 0x1018:1
    assert_eq!(
        ask(&mut r, [0xA0, 0x18, 0x10, 0x01, 0x7F, 0, 0, 0]),
        [0x80, 0x18, 0x10, 0x01, 0x01, 0x00, 0x04, 0x05]
    );
    // upload segment (60) without a transfer: no object named, 0:0
    assert_eq!(
        ask(&mut r, [0x60, 0xAA, 0xBB, 0xCC, 0, 0, 0, 0]),
        [0x80, 0x00, 0x00, 0x00, 0x01, 0x00, 0x04, 0x05]
    );
    // undefined command specifier 7 (E0): its layout is unknown, no object named
    assert_eq!(
        ask(&mut r, [0xE0, 0x00, 0x10, 0x00, 0, 0, 0, 0]),
        [0x80, 0x00, 0x00, 0x00, 0x01, 0x00, 0x04, 0x05]
    );
    // value range of other objects: 0x6076 = 0, 0x6007 = 4, 0x605A = -1
    for req in [
        SdoRequest::download(0x6076, 0, SdoData::from_u32(0)),
        SdoRequest::download(0x6007, 0, SdoData::from_i16(4)),
        SdoRequest::download(0x605A, 0, SdoData::from_i16(-1)),
        SdoRequest::download(0x2000, 0, SdoData::from_u16(0)),
    ] {
        assert_eq!(r.sdo(req), Err(abort(SdoAbortCode::VALUE_RANGE)), "{req:?}");
    }
}

fn abort(code: SdoAbortCode) -> crate::drive::cia402::sdo::SdoMatchError {
    crate::drive::cia402::sdo::SdoMatchError::Aborted(code)
}

#[test]
fn silent_cases_no_answer() {
    let mut r = Rig::new(config());
    // not 8 bytes, other node, client abort: no answer
    assert_eq!(
        r.sdo_raw(CanFrame::new(0x605, &[0x40, 0x00, 0x10]).unwrap()),
        None
    );
    assert_eq!(
        r.sdo_raw(frame(0x606, [0x40, 0x00, 0x10, 0, 0, 0, 0, 0])),
        None
    );
    assert_eq!(
        r.sdo_raw(frame(0x605, [0x80, 0x00, 0x10, 0, 0, 0, 0, 0x05])),
        None
    );
}

#[test]
fn uploads_and_downloads_exact_bytes() {
    let mut r = Rig::new(config());
    // 0x1000 device type 0x00020192, 4 bytes: 43 00 10 00 | 92 01 02 00
    assert_eq!(
        ask(&mut r, [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]),
        [0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00]
    );
    // 0x6041 statusword 0x0250, 2 bytes: 4B
    assert_eq!(
        ask(&mut r, [0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]),
        [0x4B, 0x41, 0x60, 0x00, 0x50, 0x02, 0, 0]
    );
    // 0x6076 rated torque 316 = 0x13C mN*m
    assert_eq!(
        ask(&mut r, [0x40, 0x76, 0x60, 0x00, 0, 0, 0, 0]),
        [0x43, 0x76, 0x60, 0x00, 0x3C, 0x01, 0, 0]
    );
    // 0x1018:1 vendor id "RTOB" 0x52544F42 -> 42 4F 54 52
    assert_eq!(
        ask(&mut r, [0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0]),
        [0x43, 0x18, 0x10, 0x01, 0x42, 0x4F, 0x54, 0x52]
    );
    // 0x6060 = 10 (2F), ack 60 60 60 00; read back via display 0x6061 (4F .. 0A)
    assert_eq!(
        ask(&mut r, [0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0]),
        [0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0]
    );
    assert_eq!(
        ask(&mut r, [0x40, 0x61, 0x60, 0x00, 0, 0, 0, 0]),
        [0x4F, 0x61, 0x60, 0x00, 0x0A, 0, 0, 0]
    );
    // size not indicated (22): 0x1017 = 100 ms taken from the low bytes
    assert_eq!(
        ask(&mut r, [0x22, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0]),
        [0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]
    );
    assert_eq!(r.drive.object_value(0x1017, 0), Some(100));
    // controlword over SDO walks the state machine in pre-operational too
    for cw in [0x0006u16, 0x0007] {
        assert_eq!(
            write(
                &mut r,
                SdoRequest::download(0x6040, 0, SdoData::from_u16(cw))
            )[0],
            0x60
        );
    }
    assert_eq!(r.drive.power_state(), PowerState::SwitchedOn);
    // fault injection over SDO: EMCY then Fault, 0x603F / 0x1001 readable
    assert_eq!(
        write(
            &mut r,
            SdoRequest::download(0x2000, 0, SdoData::from_u16(0x3210))
        )[0],
        0x60
    );
    assert!(r
        .to_host
        .contains(&frame(0x085, [0x10, 0x32, 0x05, 0, 0, 0, 0, 0])));
    assert_eq!(
        ask(&mut r, [0x40, 0x3F, 0x60, 0x00, 0, 0, 0, 0]),
        [0x4B, 0x3F, 0x60, 0x00, 0x10, 0x32, 0, 0]
    );
    assert_eq!(
        ask(&mut r, [0x40, 0x01, 0x10, 0x00, 0, 0, 0, 0]),
        [0x4F, 0x01, 0x10, 0x00, 0x05, 0, 0, 0]
    );
}

#[test]
fn pdo_mapping_rules() {
    let mut r = Rig::new(config());
    let dl32 = |i, s, v| SdoRequest::download(i, s, SdoData::from_u32(v));
    let dl8 = |i, s, v| SdoRequest::download(i, s, SdoData::from_u8(v));
    // TPDO1 is valid at power-on (default mapping): editing the mapping is refused,
    // 0x06010000, as is writing its inhibit time.
    assert_eq!(r.sdo(dl32(0x1800, 1, 0x185)), Ok(None));
    assert_eq!(
        r.sdo(SdoRequest::download(0x1800, 3, SdoData::from_u16(10))),
        Err(abort(SdoAbortCode::UNSUPPORTED_ACCESS))
    );
    assert_eq!(
        write(&mut r, dl8(0x1A00, 0, 0)),
        [0x80, 0x00, 0x1A, 0x00, 0x00, 0x00, 0x01, 0x06]
    );
    // While valid, the COB-ID may not change: 0x06090030.
    assert_eq!(
        r.sdo(dl32(0x1800, 1, 0x186)),
        Err(abort(SdoAbortCode::VALUE_RANGE))
    );
    // 29-bit ids are not supported.
    assert_eq!(
        r.sdo(dl32(0x1800, 1, 0xA000_0185)),
        Err(abort(SdoAbortCode::VALUE_RANGE))
    );
    assert_eq!(r.sdo(dl32(0x1800, 1, 0x8000_0185)), Ok(None));
    // Disabled: entries only once the count is 0.
    assert_eq!(
        write(&mut r, dl32(0x1A00, 1, 0x6041_0010)),
        [0x80, 0x00, 0x1A, 0x01, 0x00, 0x00, 0x01, 0x06]
    );
    assert_eq!(r.sdo(dl8(0x1A00, 0, 0)), Ok(None));
    assert_eq!(r.sdo(dl32(0x1400, 1, 0x8000_0205)), Ok(None));
    assert_eq!(r.sdo(dl8(0x1600, 0, 0)), Ok(None));
    // Not mappable: rated torque into a TPDO, statusword (RO) into an RPDO, a wrong
    // width, a missing object: 0x06040041 -> 41 00 04 06.
    assert_eq!(
        write(&mut r, dl32(0x1A00, 1, 0x6076_0020)),
        [0x80, 0x00, 0x1A, 0x01, 0x41, 0x00, 0x04, 0x06]
    );
    for (i, v) in [
        (0x1600, 0x6041_0010),
        (0x1A00, 0x6041_0020),
        (0x1A00, 0x1234_0010),
        (0x1A00, 0x6041_0011),
    ] {
        assert_eq!(
            r.sdo(dl32(i, 1, v)),
            Err(abort(SdoAbortCode::NOT_MAPPABLE)),
            "{i:#x} {v:#x}"
        );
    }
    // 3 x 32 bits = 96 > 64: 0x06040042 -> 42 00 04 06 when the count is written.
    for (s, v) in [(1, 0x6064_0020), (2, 0x606C_0020), (3, 0x6064_0020)] {
        assert_eq!(r.sdo(dl32(0x1A00, s, v)), Ok(None));
    }
    assert_eq!(
        write(&mut r, dl8(0x1A00, 0, 3)),
        [0x80, 0x00, 0x1A, 0x00, 0x42, 0x00, 0x04, 0x06]
    );
    assert_eq!(
        r.sdo(dl8(0x1A00, 0, 9)),
        Err(abort(SdoAbortCode::PDO_LENGTH))
    );
    // count 2 is fine; then entries are locked until the count is 0 again.
    assert_eq!(r.sdo(dl8(0x1A00, 0, 2)), Ok(None));
    assert_eq!(
        r.sdo(dl32(0x1A00, 3, 0x6041_0010)),
        Err(abort(SdoAbortCode::UNSUPPORTED_ACCESS))
    );
    // Transmission type 250 is reserved.
    assert_eq!(
        r.sdo(dl8(0x1800, 2, 250)),
        Err(abort(SdoAbortCode::VALUE_RANGE))
    );
    // Every 2nd SYNC (type 2), on COB-ID 0x190: position + velocity, 8 bytes.
    assert_eq!(r.sdo(dl8(0x1800, 2, 2)), Ok(None));
    assert_eq!(r.sdo(dl32(0x1800, 1, 0x190)), Ok(None));
    r.send(encode_nmt(NmtCommand::Start, NmtTarget::All));
    r.to_host.clear();
    for _ in 0..4 {
        r.send(crate::drive::cia402::nmt::encode_sync());
    }
    let tpdos: Vec<&CanFrame> = r.to_host.iter().filter(|f| f.id() == 0x190).collect();
    assert_eq!(tpdos.len(), 2);
    assert_eq!(tpdos[0].data(), &[0; 8]);
    // The sub 0 of comm objects is read-only.
    assert_eq!(
        r.sdo(dl8(0x1400, 0, 5)),
        Err(abort(SdoAbortCode::READ_ONLY))
    );
}

#[test]
fn rpdo_length_errors_send_emcy_and_are_dropped() {
    let mut r = Rig::new(config());
    r.start_up(HostLossReaction::FaultSignal);
    r.to_host.clear();
    // RPDO1 maps 4 bytes; 3 bytes: EMCY 0x8210 -> 10 82 | 00
    r.send(CanFrame::new(0x205, &[0x06, 0x00, 0x00]).unwrap());
    assert_eq!(
        r.to_host,
        vec![frame(0x085, [0x10, 0x82, 0, 0, 0, 0, 0, 0])]
    );
    r.to_host.clear();
    r.send(CanFrame::new(0x205, &[0x06, 0, 0, 0, 0]).unwrap());
    assert_eq!(
        r.to_host,
        vec![frame(0x085, [0x20, 0x82, 0, 0, 0, 0, 0, 0])]
    );
    r.send(crate::drive::cia402::nmt::encode_sync());
    assert_eq!(r.drive.power_state(), PowerState::SwitchOnDisabled);
}

/// Thousands of pseudo-random frames and times: no panic, invariants hold, and the drive
/// still answers SDO exactly afterwards.
#[test]
fn random_frame_storm_never_panics_or_corrupts() {
    let mut r = Rig::new(config());
    r.start_up(HostLossReaction::FaultSignal);
    let mut rng = Rng::new(0x5EED);
    let ids = [
        0x000, 0x080, 0x605, 0x205, 0x305, 0x405, 0x505, 0x710, 0x185, 0x585,
    ];
    for i in 0..20_000u32 {
        let x = rng.next_u64();
        let id = if x & 7 == 0 {
            (x >> 8) as u32 & 0x7FF
        } else {
            ids[(x >> 8) as usize % ids.len()]
        };
        let len = ((x >> 24) % 9) as usize;
        let mut d = rng.next_u64().to_le_bytes();
        if id == 0x605 && x & 0x10 != 0 {
            // aim at existing objects: a download to one of the dictionary's indices
            let idx = [
                0x1400u16, 0x1600, 0x1800, 0x1A00, 0x6040, 0x6060, 0x6071, 0x1016,
            ][(x >> 40) as usize % 8];
            d[0] = [0x2F, 0x2B, 0x23, 0x40][(x >> 44) as usize % 4];
            d[1..3].copy_from_slice(&idx.to_le_bytes());
            d[3] %= 4;
        }
        if id == 0x000 && x & 0x100 != 0 {
            // mostly start / pre-operational so that PDOs keep flowing
            d[0] = [0x01, 0x80, 0x01, 0x02, 0x81, 0x82][(x >> 40) as usize % 6];
            d[1] = [0, NODE][(x >> 48) as usize % 2];
        }
        let f = CanFrame::new(id, &d[..len]).unwrap();
        r.now_us += (x >> 52) % 1500;
        r.send(f);
        if i % 7 == 0 {
            r.advance(0);
        }
        r.to_host.clear();
        let t = r.drive.truth();
        assert!(t.plant.theta_rad.is_finite() && t.applied_torque_nm.is_finite());
        if r.drive.power_state() != PowerState::OperationEnabled {
            assert_eq!(r.drive.applied_torque_per_mille(), 0, "frame {i}: {f}");
        }
        assert!(PowerState::from_statusword(r.drive.statusword()).is_ok());
    }
    // Still a working SDO server with exact answers.
    r.send(encode_nmt(NmtCommand::ResetNode, NmtTarget::All));
    assert_eq!(
        ask(&mut r, [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]),
        [0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00]
    );
    assert_eq!(
        ask(&mut r, [0x40, 0x34, 0x12, 0x00, 0, 0, 0, 0]),
        [0x80, 0x34, 0x12, 0x00, 0x00, 0x00, 0x02, 0x06]
    );
    r.start_up(HostLossReaction::FaultSignal);
}
