//! End-to-end tests: the host stack of `crate::drive` (start-up plan, `Cia402CstDrive`)
//! against the simulated drive over a tiny in-test bus.

use super::*;
use crate::drive::cia402::emcy::Emcy;
use crate::drive::cia402::heartbeat::encode_heartbeat;
use crate::drive::cia402::nmt::NmtCommand;
use crate::drive::cia402::nmt::{encode_nmt, encode_sync, NmtTarget};
use crate::drive::cia402::sdo::{match_response_frame, SdoData, SdoMatchError, SdoRequest};
use crate::drive::cia402::startup::{
    cst_startup_plan, CstPdoMapping, CstStartupConfig, HostLossReaction,
};
use crate::drive::cia402::Cia402CstDrive;
use crate::drive::protocol::{AxisStatus, Consumed, DriveProtocol, PowerRequest};
use crate::model::{FrictionParams, JointParams, LinkParams};

pub const NODE: u8 = 5;
pub const HOST: u8 = 0x10;
/// Host heartbeat period in the rig, us (the drive's timeout for it is 150 ms).
pub const HOST_HB_US: u64 = 50_000;
pub const CYCLE_US: u64 = 1000;

pub fn node() -> NodeId {
    NodeId::new(NODE).unwrap()
}

/// No link, no friction: theta = 0.5*(T/J)*t^2 under constant torque.
pub fn bare_joint() -> JointParams {
    let mut j = JointParams::paper_default();
    j.link = LinkParams::massless();
    j.friction = FrictionParams::NONE;
    j
}

pub fn config() -> SimCia402Config {
    SimCia402Config::new(node(), PlantConfig::new(bare_joint()))
}

/// Host axis, drive and a lockstep bus between them.
pub struct Rig {
    pub drive: SimCia402Drive,
    pub host: Cia402CstDrive,
    pub now_us: u64,
    /// Frames from the drive not yet handed to the host.
    pub to_host: Vec<CanFrame>,
    pub emcys: Vec<(u64, Emcy)>,
    pub heartbeats: Vec<(u64, NmtState)>,
    pub sync_on: bool,
    pub rpdo_on: bool,
    pub host_hb_on: bool,
    pub last_host_hb_us: Option<u64>,
}

impl Rig {
    pub fn new(cfg: SimCia402Config) -> Self {
        let drive = SimCia402Drive::new(cfg).unwrap();
        let host = Cia402CstDrive::new(cfg.node, cfg.increments_per_rad, cfg.rated_torque_mnm, 0.3)
            .unwrap();
        let mut r = Self {
            drive,
            host,
            now_us: 0,
            to_host: Vec::new(),
            emcys: Vec::new(),
            heartbeats: Vec::new(),
            sync_on: true,
            rpdo_on: true,
            host_hb_on: true,
            last_host_hb_us: None,
        };
        r.advance(0);
        r
    }

    pub fn send(&mut self, f: CanFrame) {
        let mut q = FrameQueue::default();
        self.drive.receive(self.now_us, &f, &mut q);
        self.to_host.extend_from_slice(q.as_slice());
    }

    pub fn advance(&mut self, dt_us: u64) {
        self.now_us += dt_us;
        let mut q = FrameQueue::default();
        self.drive.advance(self.now_us, &mut q);
        self.to_host.extend_from_slice(q.as_slice());
    }

    pub fn inject_fault(&mut self, code: u16) -> Vec<CanFrame> {
        let mut q = FrameQueue::default();
        self.drive.inject_fault(code, &mut q);
        self.to_host.extend_from_slice(q.as_slice());
        q.as_slice().to_vec()
    }

    /// The host consumes what the drive sent.
    pub fn deliver(&mut self) {
        for f in std::mem::take(&mut self.to_host) {
            if !self.host.owns(&f) {
                continue;
            }
            match self.host.consume(&f) {
                Ok(Consumed::Emergency(e)) => self.emcys.push((self.now_us, e)),
                Ok(Consumed::Heartbeat(s)) => self.heartbeats.push((self.now_us, s)),
                Ok(_) => {}
                Err(e) => panic!("host rejected {f}: {e}"),
            }
        }
    }

    /// Send a raw SDO frame; the drive's SDO answer, if any (other frames stay queued).
    pub fn sdo_raw(&mut self, f: CanFrame) -> Option<CanFrame> {
        self.send(f);
        let i = self
            .to_host
            .iter()
            .position(|f| f.id() == 0x580 + u32::from(NODE))?;
        Some(self.to_host.remove(i))
    }

    pub fn sdo(&mut self, req: SdoRequest) -> Result<Option<SdoData>, SdoMatchError> {
        let resp = self.sdo_raw(req.to_frame(node())).expect("no SDO response");
        match_response_frame(&req, &resp, node())
    }

    /// One 1 kHz cycle: host heartbeat when due, SYNC, host consumes TPDOs, host RPDO.
    pub fn cycle(&mut self, torque_nm: f64) {
        self.now_us += CYCLE_US;
        let hb_due = self
            .last_host_hb_us
            .is_none_or(|t| self.now_us - t >= HOST_HB_US);
        if self.host_hb_on && hb_due {
            self.last_host_hb_us = Some(self.now_us);
            self.send(encode_heartbeat(
                NodeId::new(HOST).unwrap(),
                NmtState::Operational,
            ));
        }
        if self.sync_on {
            self.send(encode_sync());
        } else {
            self.advance(0);
        }
        self.deliver();
        if self.rpdo_on {
            let c = self.host.command_frames(torque_nm).unwrap();
            for f in c.as_slice() {
                self.send(*f);
            }
        }
    }

    /// The start-up plan (every write acknowledged), then NMT start.
    pub fn start_up(&mut self, reaction: HostLossReaction) {
        self.start_up_mapped(reaction, CstPdoMapping::Standard);
    }

    /// [`Self::start_up`] with the PDOs of `mapping`; the host axis decodes the same.
    pub fn start_up_mapped(&mut self, reaction: HostLossReaction, mapping: CstPdoMapping) {
        self.host = self.host.with_pdo_mapping(mapping);
        let plan = cst_startup_plan(&CstStartupConfig {
            node: node(),
            producer_heartbeat_ms: 100,
            host_node: NodeId::new(HOST).unwrap(),
            host_heartbeat_timeout_ms: 150,
            host_loss_reaction: reaction,
            cycle_period_us: 1000,
            rpdo_timeout_ms: 5,
            disable_unused_pdos: true,
            boot_timeout_ms: 2000,
            pdo_mapping: mapping,
        })
        .unwrap();
        for req in plan {
            assert_eq!(self.sdo(req), Ok(None), "{req:?}");
        }
        self.send(encode_nmt(NmtCommand::Start, NmtTarget::Node(node())));
        assert_eq!(self.drive.nmt_state(), NmtState::Operational);
    }

    /// Cycle with zero torque until the host sees Operation enabled; the cycle count.
    pub fn enable(&mut self) -> usize {
        self.host.set_power(PowerRequest::Enable);
        for n in 1..=20 {
            self.cycle(0.0);
            if self.host.feedback().status == AxisStatus::Enabled {
                return n;
            }
        }
        panic!("not enabled: {}", self.drive.power_state());
    }

    /// Started, enabled, and one cycle with `torque_nm` sent.
    pub fn running(torque_nm: f64) -> Self {
        let mut r = Self::new(config());
        r.start_up(HostLossReaction::FaultSignal);
        r.enable();
        r.cycle(torque_nm);
        r.cycle(torque_nm);
        r
    }

    pub fn per_mille(&self, torque_nm: f64) -> i16 {
        (torque_nm * 1.0e6 / f64::from(config().rated_torque_mnm)).round() as i16
    }

    pub fn nm(&self, per_mille: i16) -> f64 {
        f64::from(per_mille) * f64::from(config().rated_torque_mnm) * 1.0e-6
    }
}

pub fn emcy_bytes(e: &Emcy) -> [u8; 8] {
    e.to_frame(node()).raw_data()
}

#[test]
fn boots_into_pre_operational_with_a_boot_up_message() {
    let r = Rig::new(config());
    // boot-up: id 0x700 + 5, one byte 0x00
    assert_eq!(r.to_host, vec![CanFrame::new(0x705, &[0x00]).unwrap()]);
    assert_eq!(r.drive.nmt_state(), NmtState::PreOperational);
    assert_eq!(r.drive.power_state(), PowerState::SwitchOnDisabled);
    // statusword 0x0250: switch on disabled | voltage enabled | remote
    assert_eq!(r.drive.statusword(), 0x0250);
}

#[test]
fn full_start_up_enable_constant_torque_fault_reset_and_shutdown() {
    let mut r = Rig::new(config());
    r.start_up(HostLossReaction::FaultSignal);
    assert!(r.enable() <= 6);
    assert_eq!(r.drive.power_state(), PowerState::OperationEnabled);
    // The enabling RPDOs carried zero torque.
    assert_eq!(r.drive.applied_torque_per_mille(), 0);

    // Constant torque. Sent after SYNC j = 0, latched at SYNC 1: the TPDO of SYNC j shows
    // the motion of (j - 1) ms of torque.
    let torque_nm = 0.1;
    let applied_nm = r.nm(r.per_mille(torque_nm));
    let alpha = applied_nm / bare_joint().effective_inertia_kg_m2();
    let count_rad = 1.0 / config().increments_per_rad;
    r.cycle(torque_nm);
    for j in 1..=100u32 {
        r.cycle(torque_nm);
        let t = f64::from(j - 1) * 1e-3;
        let fb = r.host.feedback();
        let expect = 0.5 * alpha * t * t;
        assert!(
            (fb.position_rad - expect).abs() <= 2.0 * count_rad,
            "j={j}: {} vs {expect}",
            fb.position_rad
        );
        assert!((fb.velocity_rad_s - alpha * t).abs() <= count_rad);
        if j > 1 {
            assert!(
                (fb.torque_nm - applied_nm).abs() < 1e-12,
                "{}",
                fb.torque_nm
            );
        }
    }
    assert!((r.drive.truth().applied_torque_nm - applied_nm).abs() < 1e-15);
    assert!(r.drive.truth().enabled);

    // Injected over-current: EMCY 0x085 [10 23 | 03 (generic | current) | 0 0 0 0 0].
    let frames = r.inject_fault(0x2310);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].id(), 0x085);
    assert_eq!(frames[0].data(), &[0x10, 0x23, 0x03, 0, 0, 0, 0, 0]);
    let t = r.drive.truth();
    assert!(t.fault && !t.enabled && !t.watchdog_tripped);
    assert_eq!(t.applied_torque_nm, 0.0);
    r.deliver();
    assert_eq!(r.emcys.last().unwrap().1.error_code, 0x2310);
    assert_eq!(r.drive.error_code(), 0x2310);
    r.cycle(torque_nm);
    assert_eq!(r.host.feedback().status, AxisStatus::Fault);

    // The host keeps asking for Enable: fault reset, then the enable sequence again.
    let mut entered = None;
    for n in 0..10 {
        let before = r.drive.power_state();
        r.cycle(torque_nm);
        if before != PowerState::OperationEnabled
            && r.drive.power_state() == PowerState::OperationEnabled
        {
            // No stale torque when Operation enabled is entered.
            assert_eq!(r.drive.applied_torque_per_mille(), 0);
            entered = Some(n);
        }
    }
    assert!(entered.is_some());
    // EMCY error reset 0x0000 after the fault reset.
    assert_eq!(r.emcys.last().unwrap().1, emcy_reset());
    assert_eq!(r.drive.error_code(), 0);
    assert_eq!(r.drive.applied_torque_per_mille(), r.per_mille(torque_nm));

    // Shutdown back to Switch on disabled.
    r.host.set_power(PowerRequest::Disable);
    r.cycle(0.0);
    r.cycle(0.0);
    assert_eq!(r.drive.power_state(), PowerState::SwitchOnDisabled);
    assert_eq!(r.host.feedback().status, AxisStatus::Disabled);
    assert_eq!(r.drive.truth().applied_torque_nm, 0.0);
}

fn emcy_reset() -> Emcy {
    Emcy {
        error_code: 0,
        error_register: 0,
        manufacturer: [0; 5],
    }
}

#[test]
fn re_enable_over_sdo_after_a_fault_applies_no_stale_torque() {
    let mut r = Rig::running(0.2);
    assert_eq!(r.drive.applied_torque_per_mille(), r.per_mille(0.2));
    r.inject_fault(0x2310);
    for cw in [0x0080u16, 0x0006, 0x0007, 0x000F] {
        assert_eq!(
            r.sdo(SdoRequest::download(0x6040, 0, SdoData::from_u16(cw))),
            Ok(None)
        );
    }
    assert_eq!(r.drive.power_state(), PowerState::OperationEnabled);
    assert_eq!(r.drive.applied_torque_per_mille(), 0);
    let t = r.sdo(SdoRequest::upload(0x6071, 0)).unwrap().unwrap();
    assert_eq!(t.as_i16(), Ok(0));
    // The host's next RPDO brings a fresh torque.
    r.cycle(0.1);
    r.cycle(0.1);
    assert_eq!(r.drive.applied_torque_per_mille(), r.per_mille(0.1));
}

#[test]
fn watchdog_trips_on_lost_sync_and_rpdo_and_removes_torque_on_time() {
    let mut r = Rig::running(0.1);
    let alpha = r.nm(r.per_mille(0.1)) / bare_joint().effective_inertia_kg_m2();
    // Torque was latched at the last SYNC, one cycle ago.
    let latched_us = r.now_us;
    r.cycle(0.1);
    let last_sync_us = r.now_us;
    r.deliver();
    r.emcys.clear();
    r.sync_on = false;
    r.rpdo_on = false;
    let timeout = r.drive.sync_timeout_us().unwrap();
    assert_eq!(timeout, 3000, "3 x 0x1006");
    let mut tripped_at = None;
    for _ in 0..10 {
        r.cycle(0.1);
        if r.drive.truth().fault && tripped_at.is_none() {
            tripped_at = Some(r.now_us);
        }
    }
    let tripped_at = tripped_at.expect("watchdog did not trip");
    assert!(tripped_at <= last_sync_us + timeout + CYCLE_US);
    let t = r.drive.truth();
    assert!(t.watchdog_tripped && t.fault && !t.enabled);
    assert_eq!(t.applied_torque_nm, 0.0);
    // EMCY 0x8100 communication: 00 81 | 11 (generic | communication) | 01 (SYNC lost).
    assert_eq!(r.emcys.len(), 1);
    assert_eq!(
        emcy_bytes(&r.emcys[0].1),
        [0x00, 0x81, 0x11, 0x01, 0, 0, 0, 0]
    );
    // Torque acted from the latch until exactly 1 us past the timeout, then coasting.
    let on_s = (last_sync_us + timeout + 1 - latched_us) as f64 * 1e-6;
    assert!(
        (t.plant.omega_rad_s - alpha * on_s).abs() < 1e-9 * alpha,
        "{} vs {}",
        t.plant.omega_rad_s,
        alpha * on_s
    );
}

#[test]
fn watchdog_trips_on_lost_rpdo_and_reset_waits_for_the_host() {
    let mut r = Rig::running(0.1);
    r.deliver();
    r.emcys.clear();
    r.rpdo_on = false;
    // The start-up plan set RPDO1's deadline (event timer) to 5 ms.
    assert_eq!(r.drive.rpdo_timeout_us(0), Some(5000));
    assert_eq!(r.drive.rpdo_timeout_us(1), None, "RPDO2 disabled");
    for _ in 0..5 {
        r.cycle(0.1);
    }
    assert!(
        !r.drive.truth().fault,
        "5 ms without RPDO is within the deadline"
    );
    r.cycle(0.1);
    assert!(r.drive.truth().fault && r.drive.truth().watchdog_tripped);
    // EMCY 0x8250 RPDO timeout: 50 82 | 11 (generic | communication) | 01 (RPDO1)
    assert_eq!(
        emcy_bytes(&r.emcys[0].1),
        [0x50, 0x82, 0x11, 0x01, 0, 0, 0, 0]
    );
    // Fault reset over SDO while RPDOs are still missing: acknowledged, refused.
    assert_eq!(
        r.sdo(SdoRequest::download(0x6040, 0, SdoData::from_u16(0x0080))),
        Ok(None)
    );
    assert_eq!(r.drive.power_state(), PowerState::Fault);
    let _ = r.sdo(SdoRequest::download(0x6040, 0, SdoData::from_u16(0)));
    // The host comes back: its own fault reset works and it re-enables.
    r.rpdo_on = true;
    for _ in 0..10 {
        r.cycle(0.1);
    }
    assert_eq!(r.drive.power_state(), PowerState::OperationEnabled);
    assert!(!r.drive.truth().watchdog_tripped);
}

#[test]
fn host_heartbeat_loss_faults_the_drive() {
    let mut r = Rig::running(0.1);
    r.deliver();
    r.emcys.clear();
    r.host_hb_on = false;
    let last_hb = r.last_host_hb_us.unwrap();
    let mut tripped_at = None;
    for _ in 0..250 {
        r.cycle(0.1);
        if r.drive.truth().fault && tripped_at.is_none() {
            tripped_at = Some(r.now_us);
        }
    }
    let tripped_at = tripped_at.expect("heartbeat loss not detected");
    assert!(tripped_at > last_hb + 150_000);
    assert!(tripped_at <= last_hb + 150_000 + CYCLE_US);
    let t = r.drive.truth();
    assert!(t.watchdog_tripped && t.fault);
    assert_eq!(t.applied_torque_nm, 0.0);
    // EMCY 0x8130 heartbeat error: 30 81 | 11 | 0 0 0 0 0
    assert_eq!(r.emcys.len(), 1);
    assert_eq!(emcy_bytes(&r.emcys[0].1), [0x30, 0x81, 0x11, 0, 0, 0, 0, 0]);
    assert_eq!(r.drive.error_code(), 0x8130);
    // Still no heartbeat: the host's fault resets are refused.
    for _ in 0..5 {
        r.cycle(0.1);
    }
    assert_eq!(r.drive.power_state(), PowerState::Fault);
    // Heartbeat back: recovery.
    r.host_hb_on = true;
    for _ in 0..10 {
        r.cycle(0.1);
    }
    assert_eq!(r.drive.power_state(), PowerState::OperationEnabled);
}

#[test]
fn host_heartbeat_loss_with_disable_voltage_reaction() {
    let mut r = Rig::new(config());
    r.start_up(HostLossReaction::DisableVoltage);
    r.enable();
    r.cycle(0.1);
    r.deliver();
    r.emcys.clear();
    r.host_hb_on = false;
    for _ in 0..200 {
        r.cycle(0.1);
        if r.drive.power_state() != PowerState::OperationEnabled {
            break;
        }
    }
    // (the host, still asking for Enable, would walk it up again from here)
    assert_eq!(r.drive.power_state(), PowerState::SwitchOnDisabled);
    let t = r.drive.truth();
    assert!(!t.fault && t.watchdog_tripped && t.applied_torque_nm == 0.0);
    assert_eq!(emcy_bytes(&r.emcys[0].1), [0x30, 0x81, 0x11, 0, 0, 0, 0, 0]);
    r.host_hb_on = true;
    r.cycle(0.1);
    r.cycle(0.1);
    // error reset EMCY once the host is back
    assert_eq!(r.emcys.last().unwrap().1, emcy_reset());
}

#[test]
fn heartbeat_producer_follows_0x1017() {
    let mut r = Rig::new(config());
    r.start_up(HostLossReaction::FaultSignal);
    r.heartbeats.clear();
    r.deliver();
    r.heartbeats.clear();
    for _ in 0..1000 {
        r.cycle(0.0);
    }
    let times: Vec<u64> = r.heartbeats.iter().map(|h| h.0).collect();
    assert_eq!(times.len(), 10, "{times:?}");
    assert!(times.windows(2).all(|w| w[1] - w[0] == 100_000));
    assert!(r.heartbeats.iter().all(|h| h.1 == NmtState::Operational));
}

/// The compact mapping as the host writes it: the drive stores TPDO2's COB-ID with bit 31
/// set, answers each SYNC with TPDO1 alone, and the host follows the motion from it.
#[test]
fn compact_mapping_sends_one_tpdo_per_sync() {
    let mut r = Rig::new(config());
    r.start_up_mapped(HostLossReaction::FaultSignal, CstPdoMapping::Compact);
    // 0x1801:1 as the drive keeps it: 0x80000285 (disabled, predefined id 0x280 + 5).
    assert_eq!(
        r.sdo(SdoRequest::upload(0x1801, 1)),
        Ok(Some(SdoData::from_u32(0x8000_0285)))
    );
    // TPDO1 mapping 0x1A00: 3 entries, 0x60410010, 0x60770010, 0x60640020.
    for (sub, v) in [(0, 3), (1, 0x6041_0010), (2, 0x6077_0010), (3, 0x6064_0020)] {
        let got = r.sdo(SdoRequest::upload(0x1A00, sub)).unwrap().unwrap();
        assert_eq!(got.to_u32_lossless(), v, "0x1A00:{sub}");
    }
    assert!(r.enable() <= 6);
    let torque_nm = 0.1;
    let applied_nm = r.nm(r.per_mille(torque_nm));
    let alpha = applied_nm / bare_joint().effective_inertia_kg_m2();
    let count_rad = 1.0 / config().increments_per_rad;
    r.cycle(torque_nm);
    for j in 1..=50u32 {
        // What the drive sends for this SYNC: TPDO1 (0x185, 8 bytes) and nothing on 0x285.
        r.now_us += CYCLE_US;
        r.send(encode_sync());
        let pdos: Vec<(u32, u8)> = r
            .to_host
            .iter()
            .filter(|f| (0x180..0x580).contains(&f.id()))
            .map(|f| (f.id(), f.len()))
            .collect();
        assert_eq!(pdos, vec![(0x185, 8)], "SYNC {j}");
        let before = r.host.feedback().position_updates;
        r.deliver();
        assert_eq!(r.host.feedback().position_updates, before.wrapping_add(1));
        for f in r.host.command_frames(torque_nm).unwrap().as_slice() {
            r.send(*f);
        }
        let t = f64::from(j - 1) * 1e-3;
        let fb = r.host.feedback();
        assert!(
            (fb.position_rad - 0.5 * alpha * t * t).abs() <= 2.0 * count_rad,
            "j={j}: {}",
            fb.position_rad
        );
        // No velocity on the bus: the host's estimator differentiates the position.
        assert_eq!(fb.velocity_rad_s, 0.0);
    }
    assert_eq!(r.host.feedback().status, AxisStatus::Enabled);
}

#[test]
fn pdos_only_in_operational_and_nmt_services() {
    let mut r = Rig::new(config());
    r.start_up(HostLossReaction::FaultSignal);
    r.send(encode_nmt(NmtCommand::EnterPreOperational, NmtTarget::All));
    r.to_host.clear();
    r.now_us += 1000;
    r.send(encode_sync());
    assert!(r.to_host.iter().all(|f| f.id() != 0x185 && f.id() != 0x285));
    // RPDO ignored in pre-operational: the controlword does nothing.
    r.send(CanFrame::new(0x205, &[0x06, 0x00, 0x00, 0x00]).unwrap());
    r.send(encode_sync());
    assert_eq!(r.drive.power_state(), PowerState::SwitchOnDisabled);
    // Operational: SYNC brings TPDO1 (8 bytes) and TPDO2 (4 bytes).
    r.send(encode_nmt(NmtCommand::Start, NmtTarget::All));
    r.to_host.clear();
    r.send(encode_sync());
    let ids: Vec<(u32, u8)> = r.to_host.iter().map(|f| (f.id(), f.len())).collect();
    assert_eq!(ids, vec![(0x185, 8), (0x285, 4)]);
    // TPDO1: statusword 0x0250, torque 0, position 0
    assert_eq!(r.to_host[0].data(), &[0x50, 0x02, 0, 0, 0, 0, 0, 0]);
    // Stopped: no SDO answer, heartbeat says 0x04.
    r.send(encode_nmt(NmtCommand::Stop, NmtTarget::Node(node())));
    assert_eq!(
        r.sdo_raw(SdoRequest::upload(0x1000, 0).to_frame(node())),
        None
    );
    r.to_host.clear();
    r.advance(100_000);
    assert!(r.to_host.contains(&CanFrame::new(0x705, &[0x04]).unwrap()));
    // NMT for another node is ignored.
    r.send(encode_nmt(
        NmtCommand::Start,
        NmtTarget::Node(NodeId::new(6).unwrap()),
    ));
    assert_eq!(r.drive.nmt_state(), NmtState::Stopped);
    // Reset communication: boot-up, PDO config back to defaults (TPDO1 = statusword +
    // mode display, event-driven), 0x6060 kept.
    r.to_host.clear();
    r.send(encode_nmt(NmtCommand::ResetCommunication, NmtTarget::All));
    assert_eq!(r.to_host, vec![CanFrame::new(0x705, &[0x00]).unwrap()]);
    assert_eq!(r.drive.object_value(0x1A00, 0), Some(2));
    assert_eq!(r.drive.object_value(0x1800, 2), Some(255));
    assert_eq!(r.drive.object_value(0x1017, 0), Some(0));
    assert_eq!(r.drive.object_value(0x6060, 0), Some(10));
    // Reset node: everything back, 0x6060 too.
    r.send(encode_nmt(NmtCommand::ResetNode, NmtTarget::All));
    assert_eq!(r.drive.object_value(0x6060, 0), Some(0));
    assert_eq!(r.drive.nmt_state(), NmtState::PreOperational);
}

#[test]
fn quick_stop_removes_torque_and_max_torque_limits() {
    let mut r = Rig::running(0.2);
    // 0x6072 = 300 per mille: 0.2 N*m (633 per mille) is limited, statusword bit 11.
    assert_eq!(
        r.sdo(SdoRequest::download(0x6072, 0, SdoData::from_u16(300))),
        Ok(None)
    );
    assert_eq!(r.drive.applied_torque_per_mille(), 300);
    assert_ne!(r.drive.statusword() & 0x0800, 0);
    // Quick stop (option 2 = stop, then switch on disabled).
    assert_eq!(
        r.sdo(SdoRequest::download(0x6040, 0, SdoData::from_u16(0x0002))),
        Ok(None)
    );
    assert_eq!(r.drive.power_state(), PowerState::SwitchOnDisabled);
    assert_eq!(r.drive.applied_torque_per_mille(), 0);
    // Mode 0 in Operation enabled: no torque either.
    let mut r = Rig::running(0.1);
    assert_eq!(
        r.sdo(SdoRequest::download(0x6060, 0, SdoData::from_i8(0))),
        Ok(None)
    );
    r.cycle(0.1);
    r.cycle(0.1);
    assert_eq!(r.drive.applied_torque_per_mille(), 0);
    assert!(!r.drive.truth().enabled);
}

#[test]
fn time_going_backwards_or_standing_still_is_harmless() {
    let mut r = Rig::running(0.1);
    let before = r.drive.truth();
    let mut q = FrameQueue::default();
    r.drive.advance(r.now_us, &mut q);
    r.drive.advance(r.now_us - 500, &mut q);
    r.drive.advance(0, &mut q);
    assert_eq!(r.drive.truth(), before);
    assert!(q.is_empty());
    r.cycle(0.1);
    assert!(r.drive.truth().plant.theta_rad > before.plant.theta_rad);
}

#[test]
fn held_fault_blocks_reset_until_released() {
    let mut r = Rig::running(0.0);
    let mut q = FrameQueue::default();
    r.drive.hold_fault(0x4310, &mut q);
    // 10 43 | 09 (generic | temperature)
    assert_eq!(q.as_slice()[0].data(), &[0x10, 0x43, 0x09, 0, 0, 0, 0, 0]);
    for _ in 0..5 {
        r.cycle(0.0);
    }
    assert_eq!(r.drive.power_state(), PowerState::Fault);
    r.drive.release_fault();
    for _ in 0..8 {
        r.cycle(0.0);
    }
    assert_eq!(r.drive.power_state(), PowerState::OperationEnabled);
}

#[test]
fn config_validation() {
    let mut c = config();
    c.increments_per_rad = 0.0;
    assert_eq!(
        SimCia402Drive::new(c).unwrap_err(),
        SimDriveConfigError::BadIncrementsPerRad
    );
    let mut c = config();
    c.rated_torque_mnm = 0;
    assert_eq!(
        SimCia402Drive::new(c).unwrap_err(),
        SimDriveConfigError::ZeroRatedTorque
    );
    let mut c = config();
    c.plant.joint.motor.torque_constant_nm_per_a = f64::NAN;
    assert_eq!(
        SimCia402Drive::new(c).unwrap_err(),
        SimDriveConfigError::BadTorqueConstant
    );
    let mut c = config();
    c.max_step_us = 0;
    assert_eq!(
        SimCia402Drive::new(c).unwrap_err(),
        SimDriveConfigError::ZeroStep
    );
    // paper joint: 25.3 N*m / 80 = 316.25 mN*m -> 316
    assert_eq!(config().rated_torque_mnm, 316);
}

#[test]
fn holding_brake_holds_the_joint_outside_operation_enabled() {
    // The paper joint with its link: gravity at theta = 0 exceeds stiction, so an
    // unbraked, disabled joint falls.
    let joint = JointParams::paper_default();
    let mut cfg = SimCia402Config::new(node(), PlantConfig::new(joint));
    cfg.holding_brake = true;
    let mut r = Rig::new(cfg);
    r.start_up(HostLossReaction::FaultSignal);
    for _ in 0..500 {
        r.cycle(0.0);
    }
    let t = r.drive.truth();
    assert_eq!((t.plant.theta_rad, t.plant.omega_rad_s), (0.0, 0.0));
    assert!(r.drive.plant().brake_engaged());
    assert_eq!(t.plant.brake_nm, -joint.gravity_motor_nm(0.0));
    // Enabled with zero torque: the brake is released and the joint falls.
    r.enable();
    assert!(!r.drive.plant().brake_engaged());
    for _ in 0..20 {
        r.cycle(0.0);
    }
    let fallen = r.drive.truth().plant.theta_rad;
    assert!(fallen < -1e-3, "{fallen}");
    // A fault engages it again at once: the joint stops where it was. (The host then
    // asks for a disable, so that it does not reset the fault and re-enable.)
    r.inject_fault(0x2310);
    assert!(r.drive.plant().brake_engaged());
    r.host.set_power(PowerRequest::Disable);
    let held = r.drive.truth().plant.theta_rad;
    for _ in 0..100 {
        r.cycle(0.0);
    }
    assert_eq!(r.drive.truth().plant.theta_rad, held);
    assert_eq!(r.drive.truth().plant.omega_rad_s, 0.0);

    // Without a brake (the default) the disabled joint falls.
    let mut r = Rig::new(SimCia402Config::new(node(), PlantConfig::new(joint)));
    r.start_up(HostLossReaction::FaultSignal);
    for _ in 0..50 {
        r.cycle(0.0);
    }
    assert!(r.drive.truth().plant.theta_rad < -1e-3);
}

#[test]
fn a_master_using_sdo_alone_enables_sets_cst_and_applies_torque_unsupervised() {
    // No start-up plan: the power-on defaults, no SYNC, no RPDO, no heartbeat.
    let mut r = Rig::new(config());
    r.sync_on = false;
    r.rpdo_on = false;
    r.host_hb_on = false;
    let dl = |i, s, d| SdoRequest::download(i, s, d);
    assert_eq!(r.sdo(dl(0x6060, 0, SdoData::from_i8(10))), Ok(None));
    for cw in [0x06u16, 0x07, 0x0F] {
        assert_eq!(r.sdo(dl(0x6040, 0, SdoData::from_u16(cw))), Ok(None));
    }
    assert_eq!(r.drive.power_state(), PowerState::OperationEnabled);
    assert_eq!(
        r.drive.sync_timeout_us(),
        None,
        "0x1006 = 0: SYNC not watched"
    );
    assert!((0..4).all(|ch| r.drive.rpdo_timeout_us(ch).is_none()));
    // 100 per mille of rated torque, by SDO, for 5 s of nothing else on the bus.
    assert_eq!(r.sdo(dl(0x6071, 0, SdoData::from_i16(100))), Ok(None));
    for _ in 0..5000 {
        r.cycle(0.0);
    }
    let t = r.drive.truth();
    assert!(t.enabled && !t.fault && !t.watchdog_tripped);
    let torque_nm = r.nm(100);
    assert!((t.applied_torque_nm - torque_nm).abs() < 1e-15);
    assert_eq!(r.drive.applied_torque_per_mille(), 100);
    let alpha = torque_nm / bare_joint().effective_inertia_kg_m2();
    assert!(
        (t.plant.theta_rad - 0.5 * alpha * 25.0).abs() < 1e-6 * alpha,
        "{} vs {}",
        t.plant.theta_rad,
        0.5 * alpha * 25.0
    );
    // The master reads the position it moved to (a 32-bit counter, wrapped).
    let inc = r
        .sdo(SdoRequest::upload(0x6064, 0))
        .unwrap()
        .unwrap()
        .as_i32()
        .unwrap();
    let expect = (r.drive.plant().encoder_rad() * config().increments_per_rad).round();
    assert_eq!(inc, expect as i64 as i32);
    // The torque offset 0x60B2 adds to the target: 100 - 30 = 70 per mille.
    assert_eq!(r.sdo(dl(0x60B2, 0, SdoData::from_i16(-30))), Ok(None));
    assert_eq!(r.drive.applied_torque_per_mille(), 70);
}

#[test]
fn default_tpdo1_is_sent_on_entering_operational_and_on_each_statusword_change() {
    let mut r = Rig::new(config());
    r.to_host.clear();
    // Pre-operational: no PDOs at all.
    let dl = |i, s, d| SdoRequest::download(i, s, d);
    assert_eq!(r.sdo(dl(0x6040, 0, SdoData::from_u16(0x06))), Ok(None));
    assert!(r.to_host.iter().all(|f| f.id() != 0x185));
    r.send(encode_nmt(NmtCommand::Start, NmtTarget::Node(node())));
    // Once on entering Operational: statusword 0x0231 (ready to switch on), mode 0.
    assert_eq!(
        r.to_host,
        vec![CanFrame::new(0x185, &[0x31, 0x02, 0x00]).unwrap()]
    );
    r.to_host.clear();
    r.advance(10_000);
    assert!(r.to_host.is_empty(), "nothing changed: nothing sent");
    // A controlword over RPDO2 (controlword + mode, acts at once): switched on, CST.
    r.send(CanFrame::new(0x305, &[0x07, 0x00, 10]).unwrap());
    assert_eq!(r.drive.power_state(), PowerState::SwitchedOn);
    assert_eq!(
        r.to_host,
        vec![CanFrame::new(0x185, &[0x33, 0x02, 10]).unwrap()]
    );
    // TPDO2 (position + torque actual) is synchronous: it answers SYNC.
    r.to_host.clear();
    r.send(encode_sync());
    assert_eq!(r.to_host.len(), 1);
    assert_eq!((r.to_host[0].id(), r.to_host[0].len()), (0x285, 6));
    // An event timer makes TPDO1 periodic as well: 20 ms.
    r.send(encode_nmt(NmtCommand::EnterPreOperational, NmtTarget::All));
    assert_eq!(r.sdo(dl(0x1800, 5, SdoData::from_u16(20))), Ok(None));
    r.send(encode_nmt(NmtCommand::Start, NmtTarget::All));
    r.to_host.clear();
    let mut sent_at = Vec::new();
    for _ in 0..100 {
        r.advance(1000);
        if r.to_host.drain(..).any(|f| f.id() == 0x185) {
            sent_at.push(r.now_us);
        }
    }
    let gaps: Vec<u64> = sent_at.windows(2).map(|w| w[1] - w[0]).collect();
    assert_eq!(gaps, vec![20_000; 4], "{sent_at:?}");
}
