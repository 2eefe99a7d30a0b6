//! The serde layer: exactly what the TOML file says, nothing derived.
//!
//! Every field is an `Option` so that validation, not serde, decides defaults and can say
//! *which* key is missing with its full path. Integers are read as `i64` so that an
//! out-of-range value gets a message with the allowed range instead of serde's
//! "expected u8". `deny_unknown_fields` everywhere: a misspelt safety limit must be an
//! error, never a silently ignored key.

use serde::Deserialize;
use std::path::PathBuf;

/// The whole file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawConfig {
    pub daemon: RawDaemon,
    pub bus: RawBuses,
    pub safety: RawSafety,
    pub ipc: RawIpc,
    pub axis: Vec<RawAxis>,
    pub pair: Vec<RawPair>,
    pub arm: Vec<RawArm>,
    /// `[[arm-pair]]`: the same keys as `[[pair]]`, with `master` and `slave` naming
    /// `[[arm]]`s; it stands for one pair per joint.
    pub arm_pair: Vec<RawPair>,
    pub clutch: RawClutch,
}

/// `[clutch]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawClutch {
    pub pedal: Option<RawPedal>,
}

/// `pedal = { ... }` of `[clutch]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawPedal {
    pub bus: Option<String>,
    pub can_id: Option<i64>,
    pub byte: Option<i64>,
    pub bit: Option<i64>,
    pub pressed_when: Option<i64>,
    pub timeout_ms: Option<f64>,
}

/// `[daemon]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawDaemon {
    pub loop_rate_hz: Option<i64>,
    pub realtime_priority: Option<i64>,
    pub cpu_affinity: Option<Vec<i64>>,
    pub require_realtime: Option<bool>,
    pub mode_at_start: Option<StartMode>,
    pub command_socket: Option<PathBuf>,
    pub command_group: Option<String>,
    pub receive_deadline_fraction: Option<f64>,
}

/// What the daemon does once the drives are up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartMode {
    /// Zero torque until commanded.
    #[default]
    Idle,
    /// Gravity hold with damping ("stop anywhere").
    Hold,
    /// Bilateral control of every pair.
    Bilateral,
}

/// One `[bus]` table or `[[bus]]` entry.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawBus {
    pub name: Option<String>,
    pub kind: Option<BusKind>,
    pub interface: Option<String>,
    pub bitrate: Option<i64>,
    pub data_bitrate: Option<i64>,
    pub fd: Option<bool>,
    pub bit_rate_switch: Option<bool>,
    pub sim_mode: Option<SimMode>,
    pub bus_load_warn: Option<f64>,
    pub sdo_timeout_ms: Option<i64>,
    pub boot_timeout_ms: Option<i64>,
    pub drive_clock: Option<RawDriveClock>,
}

/// `[bus]` (one bus) or `[[bus]]` (several).
#[derive(Debug, Clone)]
pub enum RawBuses {
    One(RawBus),
    Many(Vec<RawBus>),
}

impl Default for RawBuses {
    fn default() -> Self {
        Self::One(RawBus::default())
    }
}

/// A table is one bus, an array of tables several; each is read as [`RawBus`], so its
/// errors keep their keys and spans.
impl<'de> Deserialize<'de> for RawBuses {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = RawBuses;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [bus] table or a [[bus]] list")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<RawBuses, A::Error> {
                RawBus::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(RawBuses::One)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<RawBuses, A::Error> {
                Vec::<RawBus>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq))
                    .map(RawBuses::Many)
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// `bus.drive-clock` (maps to `drive::DriveClock`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RawDriveClock {
    Wall,
    SyncLocked,
}

/// Which bus the daemon opens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BusKind {
    /// In-process simulated drives (`[axis.sim]`).
    Sim,
    /// A SocketCAN interface.
    Socketcan,
}

/// How simulated time relates to the wall clock (maps to `bus::SimBusMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SimMode {
    Realtime,
    Lockstep,
    Paced,
}

/// `[safety]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawSafety {
    pub feedback_missing_cycles: Option<i64>,
    pub heartbeat_timeout_ms: Option<i64>,
    pub host_heartbeat_ms: Option<i64>,
    pub drive_watchdog_ms: Option<i64>,
    pub max_position_jump_rad: Option<f64>,
    pub overrun_storm_cycles: Option<i64>,
    pub stop_mode: Option<StopMode>,
    pub stop_damping_nm_s_per_rad: Option<f64>,
}

/// What an axis does when the daemon stops it for a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopMode {
    /// Command zero torque (the joint falls under gravity).
    ZeroTorque,
    /// Command viscous braking `-K_D*omega`.
    #[default]
    Damping,
}

/// `[ipc]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawIpc {
    pub estimate_service: Option<String>,
    pub status_service: Option<String>,
    /// Not a setting (the event service is derived); read only to refuse it clearly.
    pub event_service: Option<String>,
    pub status_rate_hz: Option<f64>,
}

/// `[[axis]]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawAxis {
    pub name: Option<String>,
    pub bus: Option<String>,
    pub protocol: Option<Protocol>,
    pub node_id: Option<i64>,
    pub mit_reply_id: Option<i64>,
    pub mit_limits: Option<RawMitLimits>,
    pub pdo_mapping: Option<RawPdoMapping>,
    pub increments_per_rev: Option<i64>,
    pub gear_ratio: Option<f64>,
    pub gear_efficiency: Option<f64>,
    pub rated_torque_output_nm: Option<f64>,
    pub current_limit_a: Option<f64>,
    pub torque_limit_nm: Option<f64>,
    pub position_min_rad: Option<f64>,
    pub position_max_rad: Option<f64>,
    pub velocity_limit_rad_s: Option<f64>,
    pub nominal: Option<RawNominal>,
    pub identified: Option<RawIdentified>,
    pub observer: Option<RawObserver>,
    pub sim: Option<RawSim>,
}

/// Wire protocol of an axis (maps to `drive::ProtocolKind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    Cia402,
    MitCubemars,
    MitDamiao,
}

/// `axis.pdo-mapping` of a CiA 402 axis (maps to `drive::cia402::startup::CstPdoMapping`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RawPdoMapping {
    Standard,
    Compact,
}

/// `[axis.mit-limits]`: the motor's MIT ranges; absent fields take the protocol's preset.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawMitLimits {
    pub p_min_rad: Option<f64>,
    pub p_max_rad: Option<f64>,
    pub v_min_rad_s: Option<f64>,
    pub v_max_rad_s: Option<f64>,
    pub kp_max_nm_per_rad: Option<f64>,
    pub kd_max_nm_s_per_rad: Option<f64>,
    pub t_min_nm: Option<f64>,
    pub t_max_nm: Option<f64>,
}

/// `[axis.nominal]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawNominal {
    pub inertia_kg_m2: Option<f64>,
    pub torque_constant_nm_per_a: Option<f64>,
}

/// `[axis.identified]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawIdentified {
    pub inertia_kg_m2: Option<f64>,
    pub torque_constant_nm_per_a: Option<f64>,
    pub friction: Option<RawFriction>,
    pub gravity: Option<RawGravity>,
    pub calibration_file: Option<PathBuf>,
}

/// `friction = { ... }`, motor side.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawFriction {
    pub coulomb_nm: Option<f64>,
    pub static_nm: Option<f64>,
    pub stribeck_velocity_rad_s: Option<f64>,
    pub viscous_nm_s_per_rad: Option<f64>,
}

/// `gravity = { ... }`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawGravity {
    pub amplitude_motor_nm: Option<f64>,
    pub offset_rad: Option<f64>,
}

/// `[axis.observer]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawObserver {
    pub velocity_cutoff_hz: Option<f64>,
    pub velocity_cutoff_rad_s: Option<f64>,
    pub dob_cutoff_hz: Option<f64>,
    pub dob_cutoff_rad_s: Option<f64>,
    pub rtob_cutoff_hz: Option<f64>,
    pub rtob_cutoff_rad_s: Option<f64>,
    pub discretization: Option<DiscretizationKind>,
    pub allow_above_nyquist: Option<bool>,
    pub friction_feedforward: Option<bool>,
    pub friction_sign_smoothing_rad_s: Option<f64>,
    pub hold_damping_nm_s_per_rad: Option<f64>,
}

/// Maps to `filter::Discretization`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DiscretizationKind {
    Zoh,
    Tustin,
}

/// `[axis.sim]`: the simulated plant's true values and its environment.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawSim {
    pub inertia_variation_percent: Option<f64>,
    pub torque_constant_variation_percent: Option<f64>,
    pub motor_damping_nm_s_per_rad: Option<f64>,
    pub link_shaft_mass_kg: Option<f64>,
    pub link_load_mass_kg: Option<f64>,
    pub link_com_distance_m: Option<f64>,
    pub link_inertia_zz_kg_m2: Option<f64>,
    pub link_offset_rad: Option<f64>,
    pub gravity_m_s2: Option<f64>,
    pub friction: Option<RawFriction>,
    pub quantise_encoder: Option<bool>,
    pub current_lag_ms: Option<f64>,
    pub substep_us: Option<f64>,
    pub current_noise_std_a: Option<f64>,
    pub initial_theta_rad: Option<f64>,
    pub seed: Option<i64>,
    pub disturbance: Option<RawDisturbance>,
    pub wall: Option<RawWall>,
    pub hand: Option<RawHand>,
    pub holding_brake: Option<bool>,
    pub boot_time_ms: Option<i64>,
    pub heartbeat_ms: Option<i64>,
    pub watchdog_ms: Option<i64>,
    pub command_timeout_ms: Option<i64>,
}

/// `disturbance = { ... }`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawDisturbance {
    pub kind: Option<DisturbanceKind>,
    pub amplitude_nm: Option<f64>,
    pub frequency_hz: Option<f64>,
    pub phase_rad: Option<f64>,
    pub sign_smoothing_rad_s: Option<f64>,
}

/// The paper's disturbance kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    None,
    Periodic,
    Supporting,
    Opposing,
}

/// `wall = { ... }`, link side.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawWall {
    pub angle_rad: Option<f64>,
    pub stiffness_nm_per_rad: Option<f64>,
    pub damping_nm_s_per_rad: Option<f64>,
}

/// `hand = { ... }`, link side.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawHand {
    pub amplitude_rad: Option<f64>,
    pub frequency_hz: Option<f64>,
    pub offset_rad: Option<f64>,
    pub stiffness_nm_per_rad: Option<f64>,
    pub damping_nm_s_per_rad: Option<f64>,
    pub start_s: Option<f64>,
}

/// `[[pair]]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawPair {
    pub name: Option<String>,
    pub master: Option<String>,
    pub slave: Option<String>,
    pub gains: Option<RawGains>,
    pub position_scale: Option<f64>,
    pub force_scale: Option<f64>,
    pub hand_off: Option<RawHandOff>,
}

/// `hand-off = { ... }` of a `[[pair]]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawHandOff {
    pub torque_nm: Option<f64>,
    pub after_s: Option<f64>,
    pub grip_torque_nm: Option<f64>,
}

/// `gains = { ... }`: a preset, or explicit per-side gains.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawGains {
    pub preset: Option<GainsPreset>,
    pub kp_per_s2: Option<f64>,
    pub kd_per_s: Option<f64>,
    pub kf: Option<f64>,
    pub master: Option<RawSideGains>,
    pub slave: Option<RawSideGains>,
}

/// Named gain designs of `control::BilateralGains`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainsPreset {
    PaperTable1,
    FourChannel,
}

/// `master = { ... }` / `slave = { ... }` in `gains`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawSideGains {
    pub kp_per_s2: Option<f64>,
    pub kd_per_s: Option<f64>,
    pub kf: Option<f64>,
}

/// `[[arm]]`: a URDF serial arm whose revolute joints are axes.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawArm {
    pub name: Option<String>,
    pub urdf: Option<PathBuf>,
    pub gravity_m_s2: Option<Vec<f64>>,
    pub rtob_dynamics: Option<bool>,
    pub dob_inertia_follows_posture: Option<bool>,
    pub joints: Option<Vec<RawArmJoint>>,
}

/// One entry of `[[arm]] joints`: a URDF joint and the axis that drives it.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct RawArmJoint {
    pub urdf_joint: Option<String>,
    pub axis: Option<String>,
    pub zero_offset_rad: Option<f64>,
    pub rotor_inertia_kg_m2: Option<f64>,
}
