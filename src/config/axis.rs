//! `[[axis]]`: one joint's drive, limits, nominal and identified models, observers and
//! simulated plant. The nominal/identified models are checked in `model.rs`, the protocol
//! specifics in `drive_check.rs`, conversions to the library's types are in `convert.rs`.

use super::check::{int, join, name, num, positive, real, real_or, required, Result};
use super::drive_check::{drive_limits, mit_limits};
use super::model::{identified, inertia, torque_constant, IdentifiedModel};
use super::observer::{observer, ObserverSettings};
use super::raw::{Protocol, RawAxis, RawPdoMapping};
use super::sim::{sim, SimSettings};
use super::ConfigError;
use crate::drive::cia402::startup::CstPdoMapping;
use crate::drive::mit::MitLimits;
use crate::drive::{FrameKind, ProtocolKind};
use crate::model::{GearboxParams, NominalParams};
use std::ops::Bound::{Excluded, Included};

pub use crate::wire::MAX_AXES;

pub use crate::rt::AxisLimits;

/// One `[[axis]]`, validated, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSettings {
    pub name: String,
    /// The bus the axis is on (index into [`super::BusSettings::interfaces`]).
    pub bus: usize,
    pub protocol: ProtocolKind,
    /// CANopen node id or MIT motor id, 1..=127.
    pub node_id: u8,
    /// MIT reply ("master") id; 0 for CiA 402.
    pub mit_reply_id: u16,
    /// MIT ranges (the protocol's preset unless `[axis.mit-limits]` overrides them).
    pub mit_limits: MitLimits,
    /// CiA 402: the PDOs of the cyclic exchange (`pdo-mapping`, default standard);
    /// standard for MIT, which ignores it.
    pub pdo_mapping: CstPdoMapping,
    /// The format of the axis's frames: CAN FD (with the bus's `bit-rate-switch`) for a
    /// Damiao axis on a `bus.fd = true` bus, classic otherwise
    /// ([`super::BusInterface::frame_kind_of`]).
    pub frame_kind: FrameKind,
    /// Encoder increments per motor revolution.
    pub increments_per_rev: u32,
    pub gearbox: GearboxParams,
    /// Rated torque at the gearbox output, N*m.
    pub rated_torque_output_nm: f64,
    pub limits: AxisLimits,
    pub nominal: NominalParams,
    pub identified: IdentifiedModel,
    pub observer: ObserverSettings,
    pub sim: SimSettings,
    /// Loop period T, s (copied from `[daemon]` for the observer conversion).
    pub period_s: f64,
}

impl AxisSettings {
    /// Rated torque at the motor `r*tau_rated_out`, N*m.
    pub fn rated_torque_motor_nm(&self) -> f64 {
        self.gearbox.ratio * self.rated_torque_output_nm
    }

    /// Rated motor torque for CiA 402 object 0x6076, mN*m (rounded).
    pub fn rated_torque_motor_mnm(&self) -> u32 {
        (self.rated_torque_motor_nm() * 1000.0).round() as u32
    }
}

/// The protocol as the file spells it.
/// The index of the axis called `axis_name`, or an error at `path` listing the axes.
pub fn axis_named(path: &str, axis_name: &str, axes: &[AxisSettings]) -> Result<usize> {
    axes.iter()
        .position(|a| a.name == axis_name)
        .ok_or_else(|| {
            let known: Vec<&str> = axes.iter().map(|a| a.name.as_str()).collect();
            ConfigError::new(
                path,
                format!("{axis_name:?} is not an axis; allowed: one of {known:?}"),
            )
        })
}

pub fn protocol_name(p: ProtocolKind) -> &'static str {
    match p {
        ProtocolKind::Cia402Cst => "cia402",
        ProtocolKind::MitCubeMars => "mit-cubemars",
        ProtocolKind::MitDamiao => "mit-damiao",
    }
}

/// Validate axis `index` of the file at loop period `period_s`.
pub fn axis(
    index: usize,
    raw: &RawAxis,
    period_s: f64,
    safety: &super::safety::SafetySettings,
    warnings: &mut Vec<String>,
) -> Result<AxisSettings> {
    let prefix = format!("axis[{index}]");
    let k = |key: &str| join(&prefix, key);
    let need = |key: &str, v: Option<f64>, what: &str| required(&k(key), v, what);
    let axis_name = name(
        &k("name"),
        required(
            &k("name"),
            raw.name.as_deref(),
            "a unique name such as \"master\"",
        )?,
        "give a unique, non-empty name",
    )?;
    let protocol = match required(
        &k("protocol"),
        raw.protocol,
        "protocol = \"cia402\", \"mit-cubemars\" or \"mit-damiao\"",
    )? {
        Protocol::Cia402 => ProtocolKind::Cia402Cst,
        Protocol::MitCubemars => ProtocolKind::MitCubeMars,
        Protocol::MitDamiao => ProtocolKind::MitDamiao,
    };
    let is_mit = protocol != ProtocolKind::Cia402Cst;
    let node_id = int(
        &k("node-id"),
        required(
            &k("node-id"),
            raw.node_id,
            "the drive's CANopen node id or MIT motor id, 1..=127",
        )?,
        1,
        127,
        "set it to the id configured in the drive",
    )? as u8;
    if !is_mit && (raw.mit_reply_id.is_some() || raw.mit_limits.is_some()) {
        let key = if raw.mit_reply_id.is_some() {
            "mit-reply-id"
        } else {
            "mit-limits"
        };
        return Err(ConfigError::new(
            k(key),
            "applies only to protocol = \"mit-cubemars\" or \"mit-damiao\", not \"cia402\"; remove it",
        ));
    }
    let mit_reply_id = raw.mit_reply_id.map_or(Ok(0), |v| {
        int(
            &k("mit-reply-id"),
            v,
            0,
            0x7FF,
            "give the motor's \"master id\" (an 11-bit CAN id)",
        )
    })? as u16;
    let mit_limits = mit_limits(&k("mit-limits"), protocol, raw.mit_limits.as_ref())?;
    if is_mit && raw.pdo_mapping.is_some() {
        return Err(ConfigError::new(
            k("pdo-mapping"),
            "applies only to protocol = \"cia402\" (MIT motors have no PDOs); remove it",
        ));
    }
    let pdo_mapping = match raw.pdo_mapping {
        None | Some(RawPdoMapping::Standard) => CstPdoMapping::Standard,
        Some(RawPdoMapping::Compact) => CstPdoMapping::Compact,
    };
    let increments_per_rev = int(
        &k("increments-per-rev"),
        required(
            &k("increments-per-rev"),
            raw.increments_per_rev,
            "the encoder increments per motor revolution",
        )?,
        1,
        i64::from(i32::MAX),
        "give the encoder resolution at the motor",
    )? as u32;
    let ratio = real(
        &k("gear-ratio"),
        need(
            "gear-ratio",
            raw.gear_ratio,
            "the reduction r = link speed / motor speed, e.g. 0.0125 for 1:80",
        )?,
        Excluded(0.0),
        Included(1.0),
        "",
        "give r = link speed / motor speed (1/80 for an 80:1 gearbox)",
    )?;
    let efficiency = real_or(&k("gear-efficiency"), raw.gear_efficiency, 1.0, |p, v| {
        real(
            p,
            v,
            Excluded(0.0),
            Included(1.0),
            "",
            "give the gearbox efficiency as a fraction",
        )
    })?;
    let rated_torque_output_nm = positive(
        &k("rated-torque-output-nm"),
        need(
            "rated-torque-output-nm",
            raw.rated_torque_output_nm,
            "the rated torque at the gearbox output in N*m",
        )?,
        "N*m",
        "give the rated output torque from the data sheet",
    )?;
    let limits = limits(&prefix, raw, safety)?;
    let nominal_raw = required(
        &k("nominal"),
        raw.nominal.as_ref(),
        "an [axis.nominal] section with inertia-kg-m2 and torque-constant-nm-per-a",
    )?;
    let nominal = NominalParams {
        inertia_kg_m2: inertia(&k("nominal.inertia-kg-m2"), nominal_raw.inertia_kg_m2)?,
        torque_constant_nm_per_a: torque_constant(
            &k("nominal.torque-constant-nm-per-a"),
            nominal_raw.torque_constant_nm_per_a,
        )?,
    };
    let gearbox = GearboxParams { ratio, efficiency };
    let identified = identified(&k("identified"), raw.identified.as_ref(), nominal, ratio)?;
    let observer = observer(&k("observer"), raw.observer.as_ref(), period_s, warnings)?;
    if observer.friction_feedforward && identified.friction.is_none() {
        return Err(ConfigError::new(
            k("observer.friction-feedforward"),
            "is true but the axis has no identified friction; add axis.identified.friction or set friction-feedforward = false",
        ));
    }
    let sim = sim(
        &k("sim"),
        raw.sim.as_ref(),
        index as u64 + 1,
        (limits.position_min_rad, limits.position_max_rad),
        protocol,
        safety.drive_watchdog_ms,
    )?;
    let settings = AxisSettings {
        name: axis_name,
        protocol,
        node_id,
        mit_reply_id,
        mit_limits,
        pdo_mapping,
        bus: 0,
        frame_kind: FrameKind::Classic,
        increments_per_rev,
        gearbox,
        rated_torque_output_nm,
        limits,
        nominal,
        identified,
        observer,
        sim,
        period_s,
    };
    drive_limits(&prefix, &settings)?;
    let reachable_nm = settings.limits.current_limit_a * nominal.torque_constant_nm_per_a;
    if settings.limits.torque_limit_nm > reachable_nm {
        warnings.push(format!(
            "{prefix}.torque-limit-nm = {} N*m is more than current-limit-a * K_tn = {} N*m: \
             the current limit is the effective torque limit",
            settings.limits.torque_limit_nm,
            num(reachable_nm)
        ));
    }
    Ok(settings)
}

fn limits(
    prefix: &str,
    raw: &RawAxis,
    safety: &super::safety::SafetySettings,
) -> Result<AxisLimits> {
    let k = |key: &str| join(prefix, key);
    let pos = |key: &str, v: Option<f64>, what: &str, fix: &str| {
        positive(&k(key), required(&k(key), v, what)?, "", fix)
    };
    let current_limit_a = pos(
        "current-limit-a",
        raw.current_limit_a,
        "the largest current command in A",
        "give the limit in A",
    )?;
    let torque_limit_nm = pos(
        "torque-limit-nm",
        raw.torque_limit_nm,
        "the largest torque command magnitude in N*m at the motor",
        "give the limit in N*m at the motor",
    )?;
    let velocity_limit_rad_s = pos(
        "velocity-limit-rad-s",
        raw.velocity_limit_rad_s,
        "the largest motor speed in rad/s",
        "give the limit in rad/s at the motor",
    )?;
    let position_min_rad = real(
        &k("position-min-rad"),
        required(
            &k("position-min-rad"),
            raw.position_min_rad,
            "the lowest motor angle in rad",
        )?,
        Excluded(f64::NEG_INFINITY),
        Excluded(f64::INFINITY),
        "rad",
        "give the lower travel limit at the motor",
    )?;
    let position_max_rad = real(
        &k("position-max-rad"),
        required(
            &k("position-max-rad"),
            raw.position_max_rad,
            "the highest motor angle in rad",
        )?,
        Excluded(f64::NEG_INFINITY),
        Excluded(f64::INFINITY),
        "rad",
        "give the upper travel limit at the motor",
    )?;
    if position_min_rad >= position_max_rad {
        return Err(ConfigError::new(
            k("position-max-rad"),
            format!("{position_max_rad} rad is not above position-min-rad = {position_min_rad} rad; allowed: position-min-rad < position-max-rad (motor side)"),
        ));
    }
    Ok(AxisLimits {
        current_limit_a,
        torque_limit_nm,
        position_min_rad,
        position_max_rad,
        velocity_max_rad_s: velocity_limit_rad_s,
        max_position_jump_rad: safety.max_position_jump_rad,
        feedback_missing_cycles: safety.feedback_missing_cycles,
    })
}
