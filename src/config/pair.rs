//! `[[pair]]`: a master and a slave axis under bilateral control.

use super::arm::ArmSettings;
use super::axis::{axis_named, AxisSettings};
use super::check::{finite, join, name, num, positive, real_or, required, Result};
use super::raw::{GainsPreset, RawGains, RawHandOff, RawPair, RawSideGains};
use super::ConfigError;
use crate::control::{BilateralGains, SideGains};

/// Where a pair's gains came from (for the report).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainsSource {
    PaperTable1,
    FourChannel,
    Explicit,
}

/// One `[[pair]]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSettings {
    pub name: String,
    /// Index of the master axis in `Config::axes`.
    pub master: usize,
    /// Index of the slave axis in `Config::axes`.
    pub slave: usize,
    pub gains_source: GainsSource,
    gains: BilateralGains,
    /// Hand-off detection (`hand-off = { ... }`), if configured.
    pub hand_off: Option<HandOffSettings>,
}

/// `hand-off = { ... }`, validated: the master's RTOB below `torque-nm` for `after-s`
/// and the pair holds; above `grip-torque-nm` it resumes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandOffSettings {
    pub torque_nm: f64,
    pub after_s: f64,
    pub grip_torque_nm: f64,
}

fn hand_off(path: &str, raw: &RawHandOff) -> Result<HandOffSettings> {
    let k = |key: &str| join(path, key);
    let value = |key: &str, v: Option<f64>, unit: &str, what: &str| {
        positive(&k(key), required(&k(key), v, what)?, unit, what)
    };
    let torque_nm = value(
        "torque-nm",
        raw.torque_nm,
        "N*m",
        "the master's RTOB below which no hand holds it, N*m at the motor, e.g. 0.004",
    )?;
    let after_s = value(
        "after-s",
        raw.after_s,
        "s",
        "how long the master must be quiet before the pair holds, e.g. 0.5",
    )?;
    let grip_torque_nm = value(
        "grip-torque-nm",
        raw.grip_torque_nm,
        "N*m",
        "the master's RTOB above which a hand grips it again, e.g. 0.008",
    )?;
    if grip_torque_nm <= torque_nm {
        return Err(ConfigError::new(
            k("grip-torque-nm"),
            format!(
                "= {} N*m is not above torque-nm = {} N*m: a grip must read more than no hand (hysteresis); raise grip-torque-nm",
                num(grip_torque_nm),
                num(torque_nm)
            ),
        ));
    }
    Ok(HandOffSettings {
        torque_nm,
        after_s,
        grip_torque_nm,
    })
}

impl PairSettings {
    /// Gains with each side's nominal inertia and the pair's scaling.
    pub fn bilateral_gains(&self) -> BilateralGains {
        self.gains
    }
}

fn side(path: &str, raw: Option<&RawSideGains>, inertia_kg_m2: f64) -> Result<SideGains> {
    let raw = required(path, raw, "{ kp-per-s2 = ..., kd-per-s = ..., kf = ... }")?;
    let g = |key: &str, v: Option<f64>, unit: &str| {
        let p = join(path, key);
        finite(
            &p,
            required(&p, v, &format!("the gain in {unit}"))?,
            unit,
            "give a finite gain",
        )
    };
    Ok(SideGains {
        kp_per_s2: g("kp-per-s2", raw.kp_per_s2, "1/s^2")?,
        kd_per_s: g("kd-per-s", raw.kd_per_s, "1/s")?,
        kf: g("kf", raw.kf, "(dimensionless)")?,
        inertia_kg_m2,
    })
}

fn gains(
    path: &str,
    raw: &RawGains,
    master_j: f64,
    slave_j: f64,
) -> Result<(BilateralGains, GainsSource)> {
    let flat = [
        ("kp-per-s2", raw.kp_per_s2),
        ("kd-per-s", raw.kd_per_s),
        ("kf", raw.kf),
    ];
    let refuse = |key: &str, why: &str| Err(ConfigError::new(join(path, key), why.to_owned()));
    let explicit_given = raw.master.is_some() || raw.slave.is_some();
    match raw.preset {
        Some(preset) if explicit_given => {
            let key = if raw.master.is_some() { "master" } else { "slave" };
            let p = if preset == GainsPreset::PaperTable1 { "paper-table1" } else { "four-channel" };
            refuse(key, &format!("cannot be combined with preset = \"{p}\"; give either a preset or explicit master/slave gains"))
        }
        Some(GainsPreset::PaperTable1) => {
            if let Some((key, _)) = flat.iter().find(|(_, v)| v.is_some()) {
                return refuse(key, "does not apply to preset = \"paper-table1\" (its gains are fixed); use preset = \"four-channel\" to set kp, kd and kf");
            }
            let mut g = BilateralGains::paper_table1(master_j);
            g.slave.inertia_kg_m2 = slave_j;
            Ok((g, GainsSource::PaperTable1))
        }
        Some(GainsPreset::FourChannel) => {
            let mut v = [0.0; 3];
            for (i, (key, x)) in flat.iter().enumerate() {
                let p = join(path, key);
                v[i] = finite(&p, required(&p, *x, "the four-channel gain (kp-per-s2 in 1/s^2, kd-per-s in 1/s, kf dimensionless)")?, "", "give a finite gain")?;
            }
            let mut g = BilateralGains::four_channel(v[0], v[1], v[2], master_j);
            g.slave.inertia_kg_m2 = slave_j;
            Ok((g, GainsSource::FourChannel))
        }
        None if explicit_given => {
            if let Some((key, _)) = flat.iter().find(|(_, v)| v.is_some()) {
                return refuse(key, "explicit gains go inside master = { ... } and slave = { ... }, or set preset = \"four-channel\"");
            }
            let g = BilateralGains {
                master: side(&join(path, "master"), raw.master.as_ref(), master_j)?,
                slave: side(&join(path, "slave"), raw.slave.as_ref(), slave_j)?,
                position_scale: 1.0,
                force_scale: 1.0,
            };
            Ok((g, GainsSource::Explicit))
        }
        None => refuse("preset", "missing; give preset = \"paper-table1\", preset = \"four-channel\" with kp-per-s2, kd-per-s and kf, or master = { ... } and slave = { ... }"),
    }
}

fn scale(path: &str, v: Option<f64>) -> Result<f64> {
    real_or(path, v, 1.0, |p, v| {
        let v = finite(p, v, "", "give a non-zero scale (1 = no scaling)")?;
        if v == 0.0 {
            Err(ConfigError::new(
                p,
                "0 is not allowed: the scale must be non-zero and finite (1 = no scaling)",
            ))
        } else {
            Ok(v)
        }
    })
}

/// Mark axis `i` as `owner`'s; `taken[i]` names the section that already has it.
fn claim(
    taken: &mut [Option<String>],
    i: usize,
    axes: &[AxisSettings],
    owner: &str,
    path: &str,
) -> Result<()> {
    if let Some(other) = &taken[i] {
        return Err(ConfigError::new(
            path,
            format!(
                "axis {:?} is already in {other}; an axis belongs to at most one pair",
                axes[i].name
            ),
        ));
    }
    taken[i] = Some(owner.to_owned());
    Ok(())
}

/// `master` and `slave` must name different things.
fn distinct(prefix: &str, raw: &RawPair) -> Result<()> {
    if raw.slave.is_some() && raw.slave.as_deref() == raw.master.as_deref() {
        return Err(ConfigError::new(
            join(prefix, "slave"),
            format!(
                "{:?} is also the master; master and slave must be different",
                raw.master.as_deref().unwrap_or_default()
            ),
        ));
    }
    Ok(())
}

/// The bilateral law of one master axis and one slave axis from a `[[pair]]` or
/// `[[arm-pair]]` section at `prefix`: gains for their nominal inertias, the scaling and
/// hand-off.
fn law(
    prefix: &str,
    raw: &RawPair,
    master_inertia_kg_m2: f64,
    slave_inertia_kg_m2: f64,
) -> Result<(BilateralGains, GainsSource, Option<HandOffSettings>)> {
    let k = |key: &str| join(prefix, key);
    let raw_gains = required(
        &k("gains"),
        raw.gains.as_ref(),
        "gains = { preset = \"paper-table1\" } or another gains table",
    )?;
    let (mut g, source) = gains(
        &k("gains"),
        raw_gains,
        master_inertia_kg_m2,
        slave_inertia_kg_m2,
    )?;
    g.position_scale = scale(&k("position-scale"), raw.position_scale)?;
    g.force_scale = scale(&k("force-scale"), raw.force_scale)?;
    let hand_off = raw
        .hand_off
        .as_ref()
        .map(|h| hand_off(&k("hand-off"), h))
        .transpose()?;
    Ok((g, source, hand_off))
}

fn section_name(prefix: &str, raw: &RawPair, what: &str) -> Result<String> {
    let path = join(prefix, "name");
    name(
        &path,
        required(&path, raw.name.as_deref(), what)?,
        "give a unique, non-empty name",
    )
}

/// Validate pair `index`; `taken[i]` names the section that already uses axis i.
pub fn pair(
    index: usize,
    raw: &RawPair,
    axes: &[AxisSettings],
    taken: &mut [Option<String>],
) -> Result<PairSettings> {
    let prefix = format!("pair[{index}]");
    let k = |key: &str| join(&prefix, key);
    let pair_name = section_name(&prefix, raw, "a unique pair name")?;
    let find = |key: &str, v: Option<&str>| -> Result<usize> {
        let n = required(&k(key), v, &format!("the {key} axis's name"))?;
        axis_named(&k(key), n, axes)
    };
    let master = find("master", raw.master.as_deref())?;
    claim(taken, master, axes, &prefix, &k("master"))?;
    distinct(&prefix, raw)?;
    let slave = find("slave", raw.slave.as_deref())?;
    claim(taken, slave, axes, &prefix, &k("slave"))?;
    let (gains, gains_source, hand_off) = law(
        &prefix,
        raw,
        axes[master].nominal.inertia_kg_m2,
        axes[slave].nominal.inertia_kg_m2,
    )?;
    Ok(PairSettings {
        name: pair_name,
        master,
        slave,
        gains_source,
        gains,
        hand_off,
    })
}

/// Validate `[[arm-pair]]` `index`: a master arm and a slave arm joined joint for joint,
/// the k-th entry of the master's `joints` with the k-th of the slave's, each with the
/// section's gains (for its own nominal inertias), scaling and hand-off. The pairs are
/// named `NAME-JOINT` after the master's URDF joint.
pub fn arm_pair(
    index: usize,
    raw: &RawPair,
    arms: &[ArmSettings],
    axes: &[AxisSettings],
    taken: &mut [Option<String>],
) -> Result<Vec<PairSettings>> {
    let prefix = format!("arm-pair[{index}]");
    let k = |key: &str| join(&prefix, key);
    let pair_name = section_name(&prefix, raw, "a unique arm pair name")?;
    let find = |key: &str, v: Option<&str>| -> Result<&ArmSettings> {
        let n = required(&k(key), v, &format!("the {key} arm's name ([[arm]] name)"))?;
        arms.iter().find(|a| a.name == n).ok_or_else(|| {
            let known: Vec<&str> = arms.iter().map(|a| a.name.as_str()).collect();
            ConfigError::new(
                k(key),
                format!("{n:?} is not an [[arm]]; allowed: one of {known:?}"),
            )
        })
    };
    let master = find("master", raw.master.as_deref())?;
    distinct(&prefix, raw)?;
    let slave = find("slave", raw.slave.as_deref())?;
    if master.joints.len() != slave.joints.len() {
        return Err(ConfigError::new(
            k("slave"),
            format!(
                "arm {:?} has {} joints and the master arm {:?} has {}; an arm pair joins \
                 two arms joint for joint (pair some joints with [[pair]] sections instead)",
                slave.name,
                slave.joints.len(),
                master.name,
                master.joints.len()
            ),
        ));
    }
    let mut pairs = Vec::with_capacity(master.joints.len());
    for (m, s) in master.joints.iter().zip(&slave.joints) {
        claim(taken, m.axis, axes, &prefix, &k("master"))?;
        claim(taken, s.axis, axes, &prefix, &k("slave"))?;
        let (gains, gains_source, hand_off) = law(
            &prefix,
            raw,
            axes[m.axis].nominal.inertia_kg_m2,
            axes[s.axis].nominal.inertia_kg_m2,
        )?;
        pairs.push(PairSettings {
            name: format!("{pair_name}-{}", m.urdf_joint),
            master: m.axis,
            slave: s.axis,
            gains_source,
            gains,
            hand_off,
        });
    }
    Ok(pairs)
}
