//! [`SimCia402Drive`]: a CANopen CiA 402 drive in cyclic synchronous torque mode (mode 10)
//! in front of a [`Plant`], close enough to a real one that the host stack
//! ([`crate::drive::cia402`]) cannot tell the difference.
//!
//! What it implements, and where:
//! - object dictionary subset with access rights (`od`); expedited SDO server with the
//!   CiA 301 abort codes, PDO mapping edits under the CiA 301 rules (`sdo_server`);
//! - NMT (start / stop / pre-operational / reset node / reset communication, boot-up) and
//!   the power state machine ([`drive_transition`](crate::drive::cia402::state::drive_transition)) with faults (`power`); torque only
//!   in Operation enabled with mode 10, limited by 0x6072, current = torque / true K_t;
//! - SYNC consumer (`pdo_io`): synchronous RPDOs are actuated at the next SYNC, then the
//!   TPDOs are sampled and sent; so a command sent after SYNC k acts from SYNC k+1;
//! - heartbeat producer (0x1017), host heartbeat consumer (0x1016, reaction 0x6007) and
//!   the drive-side watchdog (`supervision`): in Operation enabled, no SYNC or no RPDO
//!   for the timeout means Fault, torque off at that microsecond, EMCY 0x8100.
//!
//! Safety behaviours worth knowing:
//! - outside Operation enabled, target torque 0x6071 is held at 0 (writes are acked but
//!   read back 0), and a fault drops RPDOs waiting for SYNC: re-enabling never applies
//!   a torque sent before;
//! - a fault reset succeeds only once the cause is gone: SYNC and RPDO seen within the
//!   watchdog timeout, host heartbeat alive, no held fault ([`SimCia402Drive::hold_fault`]);
//!   a successful reset sends the EMCY error reset (code 0);
//! - `DriveTruth::watchdog_tripped` stays set until a fault reset, NMT reset or the next
//!   entry into Operation enabled.
//!
//! Power-on is the first call ([`SimDrive::receive`] or [`SimDrive::advance`]): the boot-up
//! message is sent then and the plant's clock starts at that bus time.

pub mod eds;
mod od;
mod pdo_io;
mod power;
mod sdo_server;
mod supervision;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_sdo;

use super::{DriveTruth, FrameQueue, SimDrive, SimDriveConfigError};
use crate::drive::cia402::emcy::{ERR_REG_COMMUNICATION, ERR_REG_CURRENT, ERR_REG_GENERIC};
use crate::drive::cia402::emcy::{ERR_REG_TEMPERATURE, ERR_REG_VOLTAGE};
use crate::drive::cia402::heartbeat::{HeartbeatConsumer, NmtState};
use crate::drive::cia402::objects::{MODES_OF_OPERATION, MODE_CST, RATED_TORQUE};
use crate::drive::cia402::pdo::PdoValues;
use crate::drive::cia402::state::{PowerState, SW_INTERNAL_LIMIT, SW_REMOTE, SW_VOLTAGE_ENABLED};
use crate::drive::cia402::{NodeId, COB_NMT, COB_SDO_RX, COB_SYNC};
use crate::drive::CanFrame;
use crate::model::NominalParams;
use crate::sim::{Environment, Plant, PlantConfig, Truth};
use od::{ObjectDictionary, OdDefaults};
use pdo_io::PdoTable;

/// Object 0x1018.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    pub vendor_id: u32,
    pub product_code: u32,
    pub revision: u32,
    pub serial: u32,
}

impl Identity {
    /// The simulator's identity ("RTOB" vendor id, product "S402").
    pub const SIM: Self = Self {
        vendor_id: 0x5254_4F42,
        product_code: 0x5334_3032,
        revision: 0x0001_0000,
        serial: 1,
    };
}

/// How a [`SimCia402Drive`] is built. Fields are public: start from [`Self::new`] and
/// change what differs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimCia402Config {
    /// CANopen node id.
    pub node: NodeId,
    /// The joint behind the drive.
    pub plant: PlantConfig,
    /// Disturbances, wall, hand.
    pub environment: Environment,
    /// What the controller believes (defines [`Truth::disturbance_nm`]).
    pub nominal: NominalParams,
    /// Scaling of 0x6064 / 0x606C, increments per motor rad.
    pub increments_per_rad: f64,
    /// 0x6076 default, mN*m: the per-mille base of 0x6071 / 0x6072 / 0x6077.
    pub rated_torque_mnm: u32,
    /// 0x6072 default, per mille of rated torque.
    pub max_torque_per_mille: u16,
    /// 0x1017 default, ms (0 = no heartbeat until the host configures one).
    pub producer_heartbeat_ms: u16,
    /// SYNC watchdog timeout, once the master has configured SYNC monitoring by writing
    /// the communication cycle period 0x1006; `None`: 3 x 0x1006. (RPDO deadlines are
    /// each RPDO's event timer, 0x1400+n sub 5.)
    pub watchdog_timeout_us: Option<u64>,
    /// Longest plant integration call, us (one current-noise draw per call).
    pub max_step_us: u64,
    /// Object 0x1018.
    pub identity: Identity,
    /// A holding brake, controlled by the power state machine as real drives do:
    /// engaged outside Operation enabled (and at power-on), released on entering it.
    pub holding_brake: bool,
    /// Time from power-on or an NMT reset to the boot-up message, us; the drive answers
    /// nothing meanwhile, as a real one initialising does (they take tens to hundreds of
    /// ms). 0: at once.
    pub boot_time_us: u64,
}

impl SimCia402Config {
    /// Defaults derived from the joint: one increment per encoder pulse, rated torque the
    /// joint's motor-side rating, 0x6072 = 2000 per mille, nominal = true motor parameters.
    pub fn new(node: NodeId, plant: PlantConfig) -> Self {
        let j = plant.joint;
        let rated = (j.rated_torque_motor_nm() * 1000.0).round();
        Self {
            node,
            plant,
            environment: Environment::default(),
            nominal: NominalParams {
                inertia_kg_m2: j.motor.inertia_kg_m2,
                torque_constant_nm_per_a: j.motor.torque_constant_nm_per_a,
            },
            increments_per_rad: f64::from(j.encoder_pulses_per_rev) / std::f64::consts::TAU,
            // `as` saturates; NaN becomes 0 and is rejected by `SimCia402Drive::new`.
            rated_torque_mnm: rated as u32,
            max_torque_per_mille: 2000,
            producer_heartbeat_ms: 0,
            watchdog_timeout_us: None,
            max_step_us: 1000,
            identity: Identity::SIM,
            holding_brake: false,
            boot_time_us: 0,
        }
    }
}

/// Why the drive is in Fault (several may hold at once).
mod cause {
    pub const SYNC: u8 = 0x01;
    pub const RPDO: u8 = 0x02;
    pub const HEARTBEAT: u8 = 0x04;
    pub const INJECTED: u8 = 0x08;
    pub const HELD: u8 = 0x10;
}

/// EMCY error code of a lost SYNC (manufacturer byte 0: 1).
pub const EMCY_COMMUNICATION: u16 = 0x8100;
/// EMCY error code of an RPDO past its deadline (CiA 301 "RPDO timeout"; manufacturer
/// byte 0: the RPDO number).
pub const EMCY_RPDO_TIMEOUT: u16 = 0x8250;
/// EMCY error code of a lost host heartbeat.
pub const EMCY_HEARTBEAT: u16 = 0x8130;
/// EMCY error code of an RPDO shorter than its mapping.
pub const EMCY_PDO_LENGTH: u16 = 0x8210;
/// EMCY error code of an RPDO longer than its mapping.
pub const EMCY_PDO_TOO_LONG: u16 = 0x8220;

/// Error register bits for an EMCY error code (generic always, plus its class).
pub const fn error_register_for(code: u16) -> u8 {
    ERR_REG_GENERIC
        | match code >> 8 {
            0x20..=0x2F => ERR_REG_CURRENT,
            0x30..=0x3F => ERR_REG_VOLTAGE,
            0x40..=0x4F => ERR_REG_TEMPERATURE,
            0x81..=0x82 => ERR_REG_COMMUNICATION,
            _ => 0,
        }
}

/// A simulated CiA 402 CST drive. See the module documentation.
#[derive(Debug, Clone)]
pub struct SimCia402Drive {
    cfg: SimCia402Config,
    od: ObjectDictionary,
    plant: Plant,
    truth: Truth,
    booted: bool,
    /// Initialising after power-on or a reset until then (no boot-up sent yet), us.
    booting_until_us: Option<u64>,
    now_us: u64,
    nmt: NmtState,
    state: PowerState,
    prev_cw: u16,
    applied_per_mille: i16,
    applied_nm: f64,
    torque_limited: bool,
    error_code: u16,
    error_register: u8,
    fault_causes: u8,
    held_fault: Option<u16>,
    watchdog_tripped: bool,
    pdo: PdoTable,
    /// Synchronous RPDOs received since the last SYNC, actuated at the next one.
    pending: [Option<PdoValues>; 4],
    tpdo_sync_count: [u8; 4],
    last_sync_us: u64,
    /// Reception time of each RPDO (or the last entry into Operation enabled), us.
    rpdo_seen_us: [u64; 4],
    /// Event-driven TPDOs: when each was last sent, and what it carried.
    tpdo_sent: [Option<(u64, [u32; crate::drive::cia402::pdo::MAX_PDO_ENTRIES])>; 4],
    next_heartbeat_us: Option<u64>,
    host: Option<HeartbeatConsumer>,
    host_lost: bool,
}

impl SimCia402Drive {
    /// Validate `cfg` and build the drive (powered off until the first call).
    pub fn new(cfg: SimCia402Config) -> Result<Self, SimDriveConfigError> {
        if !(cfg.increments_per_rad.is_finite() && cfg.increments_per_rad > 0.0) {
            return Err(SimDriveConfigError::BadIncrementsPerRad);
        }
        if cfg.rated_torque_mnm == 0 {
            return Err(SimDriveConfigError::ZeroRatedTorque);
        }
        let (kt, kt_drive) = (
            cfg.plant.joint.motor.torque_constant_nm_per_a,
            cfg.nominal.torque_constant_nm_per_a,
        );
        if !(kt.is_finite() && kt > 0.0 && kt_drive.is_finite() && kt_drive > 0.0) {
            return Err(SimDriveConfigError::BadTorqueConstant);
        }
        if cfg.max_step_us == 0 {
            return Err(SimDriveConfigError::ZeroStep);
        }
        let id = cfg.identity;
        let od = ObjectDictionary::new(&OdDefaults {
            node: cfg.node,
            identity: [id.vendor_id, id.product_code, id.revision, id.serial],
            producer_heartbeat_ms: cfg.producer_heartbeat_ms,
            rated_torque_mnm: cfg.rated_torque_mnm,
            max_torque_per_mille: cfg.max_torque_per_mille,
        });
        let mut plant = Plant::new(cfg.plant);
        plant.set_brake(cfg.holding_brake);
        // Zero-length advance: the initial truth (gravity, environment) without motion.
        let truth = plant.advance(0.0, 0.0, &cfg.environment, &cfg.nominal);
        let pdo = PdoTable::from_od(&od);
        Ok(Self {
            cfg,
            od,
            plant,
            truth,
            booted: false,
            booting_until_us: None,
            now_us: 0,
            nmt: NmtState::BootUp,
            state: PowerState::NotReadyToSwitchOn,
            prev_cw: 0,
            applied_per_mille: 0,
            applied_nm: 0.0,
            torque_limited: false,
            error_code: 0,
            error_register: 0,
            fault_causes: 0,
            held_fault: None,
            watchdog_tripped: false,
            pdo,
            pending: [None; 4],
            tpdo_sync_count: [0; 4],
            last_sync_us: 0,
            rpdo_seen_us: [0; 4],
            tpdo_sent: [None; 4],
            next_heartbeat_us: None,
            host: None,
            host_lost: false,
        })
    }

    /// The node id.
    pub fn node(&self) -> NodeId {
        self.cfg.node
    }

    /// NMT state ([`NmtState::BootUp`] before power-on).
    pub fn nmt_state(&self) -> NmtState {
        self.nmt
    }

    /// CiA 402 power state.
    pub fn power_state(&self) -> PowerState {
        self.state
    }

    /// Statusword 0x6041 as it would be sent now.
    pub fn statusword(&self) -> u16 {
        let limit = if self.torque_limited {
            SW_INTERNAL_LIMIT
        } else {
            0
        };
        self.state.statusword_bits() | SW_VOLTAGE_ENABLED | SW_REMOTE | limit
    }

    /// Error code 0x603F (0 = none).
    pub fn error_code(&self) -> u16 {
        self.error_code
    }

    /// Torque the power stage applies, per mille of rated torque.
    pub fn applied_torque_per_mille(&self) -> i16 {
        self.applied_per_mille
    }

    /// Raw value of an object (bits zero-extended), as an SDO upload would read it, but
    /// ignoring access rights.
    pub fn object_value(&self, index: u16, subindex: u8) -> Option<u32> {
        if let Some((_, v)) = self.live_values().iter().find(|(i, _)| *i == index) {
            return (subindex == 0).then_some(*v);
        }
        self.od
            .entry(crate::drive::cia402::sdo::ObjectAddr::new(index, subindex))
            .ok()
            .map(|e| e.value)
    }

    /// The SYNC watchdog timeout in force, us; `None` while the master has not
    /// configured SYNC monitoring (0x1006 = 0).
    pub fn sync_timeout_us(&self) -> Option<u64> {
        match u64::from(
            self.od
                .get(crate::drive::cia402::objects::COMM_CYCLE_PERIOD, 0),
        ) {
            0 => None,
            p => Some(self.cfg.watchdog_timeout_us.unwrap_or(p.saturating_mul(3))),
        }
    }

    /// RPDO `ch`'s deadline (its event timer), us; `None` when not monitored (invalid
    /// PDO or event timer 0).
    pub fn rpdo_timeout_us(&self, ch: usize) -> Option<u64> {
        let slot = self.pdo.rpdo.get(ch)?;
        (slot.valid && slot.event_timer_ms > 0).then(|| u64::from(slot.event_timer_ms) * 1000)
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The environment in force.
    pub fn environment(&self) -> &Environment {
        &self.cfg.environment
    }

    /// Change the environment (e.g. a hand starts pushing), from the current time on.
    pub fn set_environment(&mut self, env: Environment) {
        self.cfg.environment = env;
    }

    /// A transient internal fault (e.g. 0x2310 over-current): EMCY, then Fault; a fault
    /// reset clears it.
    pub fn inject_fault(&mut self, code: u16, out: &mut FrameQueue) {
        self.raise_fault(code, cause::INJECTED, [0; 5], out);
    }

    /// A persistent fault condition: like [`Self::inject_fault`], but fault resets are
    /// refused until [`Self::release_fault`].
    pub fn hold_fault(&mut self, code: u16, out: &mut FrameQueue) {
        self.held_fault = Some(code);
        self.raise_fault(code, cause::HELD, [0; 5], out);
    }

    /// End a held fault condition (the fault stays latched until a fault reset).
    pub fn release_fault(&mut self) {
        self.held_fault = None;
    }

    // --- time ----------------------------------------------------------------------

    /// Integrate the plant over `dt_us` with the current in force, in calls of at most
    /// `max_step_us`.
    fn integrate(&mut self, mut dt_us: u64) {
        // The drive turns torque into current with the K_t it believes (the nominal,
        // datasheet value); the motor answers with its true K_t (eq. 29).
        let kt = self.cfg.nominal.torque_constant_nm_per_a;
        let current_a = self.applied_nm / kt;
        while dt_us > 0 {
            let step = dt_us.min(self.cfg.max_step_us);
            dt_us -= step;
            self.truth = self.plant.advance(
                current_a,
                step as f64 * 1e-6,
                &self.cfg.environment,
                &self.cfg.nominal,
            );
        }
    }

    /// Move to `now_us`: integrate, stopping at each supervision / heartbeat instant so a
    /// watchdog trip removes torque exactly when it fires. Earlier times do nothing.
    fn step_to(&mut self, now_us: u64, out: &mut FrameQueue) {
        if !self.booted {
            self.power_on(now_us, out);
        }
        while self.now_us < now_us {
            let target = match self.next_event_us() {
                Some(t) if t > self.now_us && t < now_us => t,
                _ => now_us,
            };
            self.integrate(target - self.now_us);
            self.now_us = target;
            self.time_checks(out);
            self.send_event_tpdos(out);
        }
    }

    /// Process values sampled now: error register / code, statusword, mode display,
    /// position, velocity, torque actual (the drive's K_t x flowing current).
    fn live_values(&self) -> [(u16, u32); 7] {
        use crate::drive::cia402::objects as o;
        let inc = self.cfg.increments_per_rad;
        let rated = f64::from(self.od.get(RATED_TORQUE, 0).max(1));
        let kt = self.cfg.nominal.torque_constant_nm_per_a;
        let torque_pm = (kt * self.truth.current_a * 1.0e6 / rated).round();
        let t = if torque_pm.is_finite() {
            torque_pm.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
        } else {
            0
        };
        [
            (od::ERROR_REGISTER, u32::from(self.error_register)),
            (od::ERROR_CODE, u32::from(self.error_code)),
            (o::STATUSWORD, u32::from(self.statusword())),
            (
                o::MODES_OF_OPERATION_DISPLAY,
                self.od.get(MODES_OF_OPERATION, 0),
            ),
            (o::POSITION_ACTUAL, wrap_i32(self.plant.encoder_rad() * inc)),
            (o::VELOCITY_ACTUAL, wrap_i32(self.truth.omega_rad_s * inc)),
            (o::TORQUE_ACTUAL, u32::from(t as u16)),
        ]
    }

    fn refresh_live(&mut self) {
        for (index, v) in self.live_values() {
            self.od.set(index, 0, v);
        }
    }
}

/// A measured value as a wrapping 32-bit counter (as drives report position), raw bits.
fn wrap_i32(x: f64) -> u32 {
    let r = x.round();
    if r.is_finite() {
        // f64 -> i64 saturates; i64 -> i32 wraps like a 32-bit position counter.
        (r as i64) as i32 as u32
    } else {
        0
    }
}

impl SimDrive for SimCia402Drive {
    fn inject_fault(&mut self, error_code: u16, out: &mut FrameQueue) {
        SimCia402Drive::inject_fault(self, error_code, out);
    }

    fn sim_plant(&self) -> Option<&Plant> {
        Some(&self.plant)
    }

    fn sim_plant_mut(&mut self) -> Option<&mut Plant> {
        Some(&mut self.plant)
    }

    fn motor_current_a(&self) -> f64 {
        self.applied_nm / self.cfg.nominal.torque_constant_nm_per_a
    }

    fn receive(&mut self, now_us: u64, frame: &CanFrame, out: &mut FrameQueue) {
        self.step_to(now_us, out);
        if self.booting_until_us.is_some() {
            // Initialising: deaf to everything, NMT included.
            return;
        }
        let id = frame.id();
        let node = self.cfg.node;
        if id == u32::from(COB_NMT) {
            self.on_nmt(frame, out);
        } else if self.nmt == NmtState::Stopped {
            // Stopped: only NMT (and the heartbeat consumer) are alive.
            self.observe_host(frame, out);
        } else if id == u32::from(COB_SYNC) {
            self.on_sync(frame, out);
        } else if id == u32::from(node.cob_id(COB_SDO_RX)) {
            self.on_sdo(frame, out);
        } else if let Some(ch) = self.pdo.rpdo_for(id) {
            if self.nmt == NmtState::Operational {
                self.on_rpdo(ch, frame, out);
            }
        } else {
            self.observe_host(frame, out);
        }
        self.send_event_tpdos(out);
    }

    fn advance(&mut self, now_us: u64, out: &mut FrameQueue) {
        self.step_to(now_us, out);
    }

    fn sync_period_us(&self) -> u64 {
        u64::from(
            self.od
                .get(crate::drive::cia402::objects::COMM_CYCLE_PERIOD, 0),
        )
    }

    fn truth(&self) -> DriveTruth {
        let mode = self.od.get(MODES_OF_OPERATION, 0) as u8 as i8;
        DriveTruth {
            plant: self.truth,
            applied_torque_nm: self.applied_nm,
            enabled: self.state == PowerState::OperationEnabled && mode == MODE_CST,
            fault: self.state.is_fault(),
            watchdog_tripped: self.watchdog_tripped,
        }
    }
}
