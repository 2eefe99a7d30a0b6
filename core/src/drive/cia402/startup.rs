//! The ordered SDO writes that configure a CiA 402 drive for cyclic synchronous torque
//! (run in NMT pre-operational, before NMT start and before enabling the power stage).

use super::objects::CONTROLWORD;
use super::objects::{
    ABORT_CONNECTION_OPTION, COMM_CYCLE_PERIOD, CONSUMER_HEARTBEAT_TIME, MODES_OF_OPERATION,
    MODE_CST, POSITION_ACTUAL, PRODUCER_HEARTBEAT_TIME, STATUSWORD, TARGET_TORQUE, TORQUE_ACTUAL,
    VELOCITY_ACTUAL,
};
use super::pdo::{
    pdo_config_writes, pdo_disable_write, PdoBits, PdoChannel, PdoConfigBuildError, PdoEntry,
    PdoMapping, PDO_EVENT_TIMER_SUB, TRANSMISSION_SYNC_EVERY,
};
use super::sdo::{SdoData, SdoRequest};
use super::NodeId;

const fn fixed(m: Result<PdoMapping, super::pdo::PdoMappingBuildError>) -> PdoMapping {
    match m {
        Ok(m) => m,
        // Evaluated in a `const` item: an invalid fixed mapping fails the build, never at run time.
        Err(_) => panic!("invalid fixed PDO mapping"),
    }
}

/// RPDO1 (host -> drive, 4 bytes): controlword 0x6040 (u16) + target torque 0x6071 (i16).
pub const RPDO1_MAPPING: PdoMapping = fixed(PdoMapping::new(&[
    PdoEntry::new(CONTROLWORD, 0, PdoBits::B16),
    PdoEntry::new(TARGET_TORQUE, 0, PdoBits::B16),
]));

/// TPDO1 (drive -> host, 8 bytes): statusword 0x6041 (u16) + torque actual 0x6077 (i16)
/// + position actual 0x6064 (i32): 16 + 16 + 32 = 64 bits.
pub const TPDO1_MAPPING: PdoMapping = fixed(PdoMapping::new(&[
    PdoEntry::new(STATUSWORD, 0, PdoBits::B16),
    PdoEntry::new(TORQUE_ACTUAL, 0, PdoBits::B16),
    PdoEntry::new(POSITION_ACTUAL, 0, PdoBits::B32),
]));

/// TPDO2 (drive -> host, 4 bytes): velocity actual 0x606C (i32, increments/s).
pub const TPDO2_MAPPING: PdoMapping = fixed(PdoMapping::new(&[PdoEntry::new(
    VELOCITY_ACTUAL,
    0,
    PdoBits::B32,
)]));

/// Which PDOs carry a CST axis's cyclic exchange (every one synchronous, transmission
/// type 1, on its predefined COB-ID). The host's velocity is its position-based estimate
/// with either mapping: the control path never reads the drive's velocity actual.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CstPdoMapping {
    /// RPDO1 ([`RPDO1_MAPPING`], 4 bytes), TPDO1 ([`TPDO1_MAPPING`], 8 bytes) and TPDO2
    /// ([`TPDO2_MAPPING`], velocity actual, 4 bytes).
    #[default]
    Standard,
    /// RPDO1 and TPDO1 only: TPDO2 is disabled (0x1801:1 bit 31), so the drive sends one
    /// frame per SYNC and the bus carries no velocity actual.
    Compact,
}

const STANDARD_PDOS: [(PdoChannel, PdoMapping); 3] = [
    (PdoChannel::Rpdo1, RPDO1_MAPPING),
    (PdoChannel::Tpdo1, TPDO1_MAPPING),
    (PdoChannel::Tpdo2, TPDO2_MAPPING),
];
const COMPACT_PDOS: [(PdoChannel, PdoMapping); 2] = [
    (PdoChannel::Rpdo1, RPDO1_MAPPING),
    (PdoChannel::Tpdo1, TPDO1_MAPPING),
];

impl CstPdoMapping {
    /// The PDOs exchanged every cycle, with their mappings: the host's RPDO first, then
    /// the drive's TPDOs in the order it sends them after SYNC.
    pub const fn pdos(self) -> &'static [(PdoChannel, PdoMapping)] {
        match self {
            Self::Standard => &STANDARD_PDOS,
            Self::Compact => &COMPACT_PDOS,
        }
    }

    /// PDOs the start-up plan must disable because this mapping leaves them out (a
    /// drive's default TPDO2 would otherwise keep answering SYNC).
    pub const fn disabled_pdos(self) -> &'static [PdoChannel] {
        match self {
            Self::Standard => &[],
            Self::Compact => &[PdoChannel::Tpdo2],
        }
    }

    /// Feedback frames (TPDOs) the drive sends per SYNC: 2 standard, 1 compact.
    pub fn tpdos_per_sync(self) -> u8 {
        self.pdos().iter().filter(|(ch, _)| !ch.is_rpdo()).count() as u8
    }

    /// `true` if a TPDO carries the drive's velocity actual (0x606C).
    pub fn carries_velocity(self) -> bool {
        self.pdos()
            .iter()
            .any(|(_, m)| m.entries().iter().any(|e| e.addr.index == VELOCITY_ACTUAL))
    }
}

/// Drive reaction to loss of the host (object 0x6007 abort connection option code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(i16)]
pub enum HostLossReaction {
    /// 1: malfunction / fault signal (drive goes to Fault).
    FaultSignal = 1,
    /// 2: disable voltage (power stage off, motor coasts).
    DisableVoltage = 2,
}

/// Parameters of [`cst_startup_plan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CstStartupConfig {
    /// The drive.
    pub node: NodeId,
    /// Drive's producer heartbeat time (0x1017), ms; must be > 0.
    pub producer_heartbeat_ms: u16,
    /// Node id under which the host produces its heartbeat.
    pub host_node: NodeId,
    /// Drive's consumer heartbeat time for the host (0x1016 sub 1), ms; must be > 0.
    pub host_heartbeat_timeout_ms: u16,
    /// What the drive does when the host heartbeat is lost (0x6007).
    pub host_loss_reaction: HostLossReaction,
    /// Communication cycle period (0x1006) = SYNC period, us; must be > 0. A drive
    /// that monitors SYNC does so from this period.
    pub cycle_period_us: u32,
    /// RPDO1 deadline (its event timer, 0x1400 sub 5), ms: the drive stops itself when
    /// no command arrived for this long. 0: not written (left to the drive's default).
    pub rpdo_timeout_ms: u16,
    /// Also disable RPDO2..4 and TPDO3..4 (COB-ID bit 31) so default mappings do not load
    /// the bus. Drives that lack those objects abort with 0x06020000; then leave it off.
    pub disable_unused_pdos: bool,
    /// How long the drive may take from NMT reset communication to its boot-up message,
    /// ms (real drives: tens to hundreds of ms; bring-up waits for it, bounded).
    pub boot_timeout_ms: u32,
    /// Which PDOs the cyclic exchange uses.
    pub pdo_mapping: CstPdoMapping,
}

/// Why a startup plan could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StartupPlanBuildError {
    /// Producer heartbeat time 0 would switch the drive's heartbeat off.
    #[error("producer heartbeat time must be > 0 ms")]
    ProducerHeartbeatOff,
    /// Consumer heartbeat time 0 would switch host supervision off.
    #[error("host heartbeat timeout must be > 0 ms")]
    HostSupervisionOff,
    /// The host and the drive cannot share a node id.
    #[error("host and drive have the same node id")]
    HostNodeIsDriveNode,
    /// A cycle period of 0 us.
    #[error("cycle period must be > 0 us")]
    ZeroCyclePeriod,
    /// A PDO COB-ID was invalid.
    #[error("PDO configuration: {0}")]
    Pdo(PdoConfigBuildError),
}

impl From<PdoConfigBuildError> for StartupPlanBuildError {
    fn from(e: PdoConfigBuildError) -> Self {
        Self::Pdo(e)
    }
}

/// 0x1016 sub-entry value: `node << 16 | time_ms` (bits 24..31 reserved 0).
pub const fn consumer_heartbeat_value(node: NodeId, time_ms: u16) -> u32 {
    ((node.get() as u32) << 16) | time_ms as u32
}

/// The ordered SDO writes: mode 10 (0x6060), the PDOs of [`CstStartupConfig::pdo_mapping`]
/// with transmission type 1 (RPDO1 / TPDO1 / TPDO2, or RPDO1 / TPDO1 and TPDO2 disabled),
/// (optionally unused PDOs off), producer heartbeat (0x1017),
/// consumer heartbeat of the host (0x1016:1), host loss reaction (0x6007), cycle
/// period (0x1006), RPDO1 deadline (0x1400:5, when set). Every write expects a 0x60
/// download confirmation.
pub fn cst_startup_plan(cfg: &CstStartupConfig) -> Result<Vec<SdoRequest>, StartupPlanBuildError> {
    if cfg.producer_heartbeat_ms == 0 {
        return Err(StartupPlanBuildError::ProducerHeartbeatOff);
    }
    if cfg.host_heartbeat_timeout_ms == 0 {
        return Err(StartupPlanBuildError::HostSupervisionOff);
    }
    if cfg.host_node == cfg.node {
        return Err(StartupPlanBuildError::HostNodeIsDriveNode);
    }
    if cfg.cycle_period_us == 0 {
        return Err(StartupPlanBuildError::ZeroCyclePeriod);
    }
    let n = cfg.node;
    let mut w = vec![SdoRequest::download(
        MODES_OF_OPERATION,
        0,
        SdoData::from_i8(MODE_CST),
    )];
    for (ch, map) in cfg.pdo_mapping.pdos() {
        w.extend(pdo_config_writes(
            *ch,
            ch.default_cob_id(n),
            map,
            TRANSMISSION_SYNC_EVERY,
        )?);
    }
    for &ch in cfg.pdo_mapping.disabled_pdos() {
        w.push(pdo_disable_write(ch, ch.default_cob_id(n))?);
    }
    if cfg.disable_unused_pdos {
        for ch in [
            PdoChannel::Rpdo2,
            PdoChannel::Rpdo3,
            PdoChannel::Rpdo4,
            PdoChannel::Tpdo3,
            PdoChannel::Tpdo4,
        ] {
            w.push(pdo_disable_write(ch, ch.default_cob_id(n))?);
        }
    }
    w.push(SdoRequest::download(
        PRODUCER_HEARTBEAT_TIME,
        0,
        SdoData::from_u16(cfg.producer_heartbeat_ms),
    ));
    w.push(SdoRequest::download(
        CONSUMER_HEARTBEAT_TIME,
        1,
        SdoData::from_u32(consumer_heartbeat_value(
            cfg.host_node,
            cfg.host_heartbeat_timeout_ms,
        )),
    ));
    w.push(SdoRequest::download(
        ABORT_CONNECTION_OPTION,
        0,
        SdoData::from_i16(cfg.host_loss_reaction as i16),
    ));
    w.push(SdoRequest::download(
        COMM_CYCLE_PERIOD,
        0,
        SdoData::from_u32(cfg.cycle_period_us),
    ));
    if cfg.rpdo_timeout_ms > 0 {
        w.push(SdoRequest::download(
            PdoChannel::Rpdo1.comm_index(),
            PDO_EVENT_TIMER_SUB,
            SdoData::from_u16(cfg.rpdo_timeout_ms),
        ));
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> CstStartupConfig {
        CstStartupConfig {
            node: NodeId::new(5).unwrap(),
            producer_heartbeat_ms: 100,
            host_node: NodeId::new(0x10).unwrap(),
            host_heartbeat_timeout_ms: 150,
            host_loss_reaction: HostLossReaction::DisableVoltage,
            cycle_period_us: 1000,
            rpdo_timeout_ms: 0,
            disable_unused_pdos: false,
            boot_timeout_ms: 2000,
            pdo_mapping: CstPdoMapping::Standard,
        }
    }

    #[test]
    fn fixed_mappings() {
        assert_eq!(RPDO1_MAPPING.byte_len(), 4);
        assert_eq!(TPDO1_MAPPING.total_bits(), 64);
        assert_eq!(TPDO2_MAPPING.byte_len(), 4);
        assert_eq!(RPDO1_MAPPING.entries()[1].mapping_value(), 0x6071_0010);
    }

    #[test]
    fn plan_exact_frames() {
        let plan = cst_startup_plan(&cfg()).unwrap();
        let n = cfg().node;
        assert!(plan.iter().all(|r| r.to_frame(n).id() == 0x605));
        let got: Vec<[u8; 8]> = plan.iter().map(|r| r.to_frame(n).raw_data()).collect();
        let expected: Vec<[u8; 8]> = vec![
            // 0x6060:0 = 10 (i8, 0x2F)
            [0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0],
            // RPDO1: 0x1400:1 = 0x80000205 (disable) -> 05 02 00 80
            [0x23, 0x00, 0x14, 0x01, 0x05, 0x02, 0x00, 0x80],
            // 0x1600:0 = 0
            [0x2F, 0x00, 0x16, 0x00, 0x00, 0, 0, 0],
            // 0x1600:1 = 0x60400010 -> 10 00 40 60
            [0x23, 0x00, 0x16, 0x01, 0x10, 0x00, 0x40, 0x60],
            // 0x1600:2 = 0x60710010
            [0x23, 0x00, 0x16, 0x02, 0x10, 0x00, 0x71, 0x60],
            // 0x1600:0 = 2
            [0x2F, 0x00, 0x16, 0x00, 0x02, 0, 0, 0],
            // 0x1400:2 = 1
            [0x2F, 0x00, 0x14, 0x02, 0x01, 0, 0, 0],
            // 0x1400:1 = 0x00000205 (enable)
            [0x23, 0x00, 0x14, 0x01, 0x05, 0x02, 0x00, 0x00],
            // TPDO1: 0x1800:1 = 0x80000185
            [0x23, 0x00, 0x18, 0x01, 0x85, 0x01, 0x00, 0x80],
            [0x2F, 0x00, 0x1A, 0x00, 0x00, 0, 0, 0],
            // 0x1A00:1..3 = 0x60410010, 0x60770010, 0x60640020
            [0x23, 0x00, 0x1A, 0x01, 0x10, 0x00, 0x41, 0x60],
            [0x23, 0x00, 0x1A, 0x02, 0x10, 0x00, 0x77, 0x60],
            [0x23, 0x00, 0x1A, 0x03, 0x20, 0x00, 0x64, 0x60],
            [0x2F, 0x00, 0x1A, 0x00, 0x03, 0, 0, 0],
            [0x2F, 0x00, 0x18, 0x02, 0x01, 0, 0, 0],
            [0x23, 0x00, 0x18, 0x01, 0x85, 0x01, 0x00, 0x00],
            // TPDO2: 0x1801:1 = 0x80000285, mapping 0x1A01:1 = 0x606C0020
            [0x23, 0x01, 0x18, 0x01, 0x85, 0x02, 0x00, 0x80],
            [0x2F, 0x01, 0x1A, 0x00, 0x00, 0, 0, 0],
            [0x23, 0x01, 0x1A, 0x01, 0x20, 0x00, 0x6C, 0x60],
            [0x2F, 0x01, 0x1A, 0x00, 0x01, 0, 0, 0],
            [0x2F, 0x01, 0x18, 0x02, 0x01, 0, 0, 0],
            [0x23, 0x01, 0x18, 0x01, 0x85, 0x02, 0x00, 0x00],
            // 0x1017:0 = 100 ms (u16, 0x2B) -> 64 00
            [0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0],
            // 0x1016:1 = 0x10 << 16 | 150 = 0x00100096 -> 96 00 10 00
            [0x23, 0x16, 0x10, 0x01, 0x96, 0x00, 0x10, 0x00],
            // 0x6007:0 = 2 (i16) -> 02 00
            [0x2B, 0x07, 0x60, 0x00, 0x02, 0x00, 0, 0],
            // 0x1006:0 = 1000 us = 0x3E8 -> E8 03 00 00
            [0x23, 0x06, 0x10, 0x00, 0xE8, 0x03, 0x00, 0x00],
        ];
        assert_eq!(got, expected);
        // With an RPDO deadline: 0x1400:5 = 12 ms (u16) -> 0C 00, last.
        let mut c = cfg();
        c.rpdo_timeout_ms = 12;
        let plan = cst_startup_plan(&c).unwrap();
        assert_eq!(plan.len(), expected.len() + 1);
        assert_eq!(
            plan.last().unwrap().to_frame(n).raw_data(),
            [0x2B, 0x00, 0x14, 0x05, 0x0C, 0x00, 0, 0]
        );
    }

    #[test]
    fn mapping_choices() {
        use PdoChannel::*;
        let chans = |m: CstPdoMapping| m.pdos().iter().map(|p| p.0).collect::<Vec<_>>();
        assert_eq!(chans(CstPdoMapping::Standard), [Rpdo1, Tpdo1, Tpdo2]);
        assert_eq!(chans(CstPdoMapping::Compact), [Rpdo1, Tpdo1]);
        assert_eq!(CstPdoMapping::Compact.disabled_pdos(), &[Tpdo2]);
        assert!(CstPdoMapping::Standard.disabled_pdos().is_empty());
        assert_eq!(CstPdoMapping::Standard.tpdos_per_sync(), 2);
        assert_eq!(CstPdoMapping::Compact.tpdos_per_sync(), 1);
        assert!(CstPdoMapping::Standard.carries_velocity());
        assert!(!CstPdoMapping::Compact.carries_velocity());
        assert_eq!(CstPdoMapping::default(), CstPdoMapping::Standard);
        // The compact TPDO1 is the standard one: statusword, torque actual, position
        // actual, 16 + 16 + 32 = 64 bits.
        assert_eq!(CstPdoMapping::Compact.pdos()[1].1, TPDO1_MAPPING);
    }

    #[test]
    fn compact_plan_disables_tpdo2_instead_of_mapping_it() {
        let standard = cst_startup_plan(&cfg()).unwrap();
        let mut c = cfg();
        c.pdo_mapping = CstPdoMapping::Compact;
        let plan = cst_startup_plan(&c).unwrap();
        let n = c.node;
        let raw = |p: &[SdoRequest]| -> Vec<[u8; 8]> {
            p.iter().map(|r| r.to_frame(n).raw_data()).collect()
        };
        // 1 mode + 7 RPDO1 + 8 TPDO1 writes, then TPDO2 off, then the 4 supervision writes.
        assert_eq!(plan.len(), 1 + 7 + 8 + 1 + 4);
        // Mode, RPDO1 and TPDO1 exactly as in the standard plan (checked byte for byte in
        // `plan_exact_frames`).
        assert_eq!(raw(&plan[..16]), raw(&standard[..16]));
        // TPDO2 off: 0x1801:1 = 0x80000285 (bit 31 set: not valid), expedited 4 bytes
        // (0x23), index 01 18, sub 01, value 85 02 00 80.
        assert_eq!(
            plan[16].to_frame(n).raw_data(),
            [0x23, 0x01, 0x18, 0x01, 0x85, 0x02, 0x00, 0x80]
        );
        // Nothing is written to TPDO2's mapping 0x1A01 or transmission type 0x1801:2.
        assert!(plan
            .iter()
            .all(|r| r.to_frame(n).raw_data()[1..3] != [0x01, 0x1A]
                && r.to_frame(n).raw_data()[..4] != [0x2F, 0x01, 0x18, 0x02]));
        // The rest as in the standard plan: 0x1017, 0x1016:1, 0x6007, 0x1006.
        assert_eq!(raw(&plan[17..]), raw(&standard[22..]));
        // With the unused PDOs off too, TPDO2 is disabled once, before them.
        c.disable_unused_pdos = true;
        let plan = cst_startup_plan(&c).unwrap();
        assert_eq!(plan.len(), 21 + 5);
        let tpdo2_off = [0x23, 0x01, 0x18, 0x01, 0x85, 0x02, 0x00, 0x80];
        assert_eq!(raw(&plan).iter().filter(|f| **f == tpdo2_off).count(), 1);
        // RPDO2 off right after it: 0x1401:1 = 0x80000305
        assert_eq!(
            plan[17].to_frame(n).raw_data(),
            [0x23, 0x01, 0x14, 0x01, 0x05, 0x03, 0x00, 0x80]
        );
    }

    #[test]
    fn plan_optionally_disables_unused_pdos() {
        let mut c = cfg();
        c.disable_unused_pdos = true;
        c.host_loss_reaction = HostLossReaction::FaultSignal;
        let plan = cst_startup_plan(&c).unwrap();
        assert_eq!(plan.len(), 26 + 5);
        // RPDO2 off: 0x1401:1 = 0x80000305 -> 05 03 00 80
        assert_eq!(
            plan[22].to_frame(c.node).raw_data(),
            [0x23, 0x01, 0x14, 0x01, 0x05, 0x03, 0x00, 0x80]
        );
        // TPDO4 off: 0x1803:1 = 0x80000485
        assert_eq!(
            plan[26].to_frame(c.node).raw_data(),
            [0x23, 0x03, 0x18, 0x01, 0x85, 0x04, 0x00, 0x80]
        );
        // 0x6007 = 1
        assert_eq!(
            plan[29].to_frame(c.node).raw_data(),
            [0x2B, 0x07, 0x60, 0x00, 0x01, 0x00, 0, 0]
        );
    }

    #[test]
    fn plan_rejects_unsafe_configs() {
        let mut c = cfg();
        c.producer_heartbeat_ms = 0;
        assert_eq!(
            cst_startup_plan(&c),
            Err(StartupPlanBuildError::ProducerHeartbeatOff)
        );
        let mut c = cfg();
        c.host_heartbeat_timeout_ms = 0;
        assert_eq!(
            cst_startup_plan(&c),
            Err(StartupPlanBuildError::HostSupervisionOff)
        );
        let mut c = cfg();
        c.host_node = c.node;
        assert_eq!(
            cst_startup_plan(&c),
            Err(StartupPlanBuildError::HostNodeIsDriveNode)
        );
        let mut c = cfg();
        c.cycle_period_us = 0;
        assert_eq!(
            cst_startup_plan(&c),
            Err(StartupPlanBuildError::ZeroCyclePeriod)
        );
    }
}
