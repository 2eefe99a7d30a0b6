//! `[[arm]]`: a serial arm described by a URDF, whose revolute joints are axes.
//!
//! The section is checked with the rest of the file (names, axes, offsets, gravity); the
//! URDF itself is read when the configuration is loaded from a file ([`apply_arms`],
//! relative to the file's directory, as calibration files are), and every joint of its
//! chain must then be mapped to exactly one axis.
//!
//! Joint `i`'s URDF angle is `q = r*theta + zero-offset-rad` (`r` the axis's gear ratio,
//! `theta` the motor angle), and a URDF joint torque `tau` is `(r/eta)*tau` at the motor,
//! as for the single-joint model (eq. 12).

use super::axis::{axis_named, AxisSettings};
use super::check::{finite, join, name, num, positive, required, Result};
use super::raw::RawArm;
use super::{Config, ConfigError};
use crate::urdf::{arm_from_urdf, UrdfArm};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

/// Gravity in the URDF base frame unless `gravity-m-s2` says otherwise, m/s^2.
pub const DEFAULT_ARM_GRAVITY_M_S2: [f64; 3] = [0.0, 0.0, -crate::units::STANDARD_GRAVITY_M_S2];

/// One URDF joint and its axis.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmJointSettings {
    pub urdf_joint: String,
    /// Index in `Config::axes`.
    pub axis: usize,
    /// URDF angle at motor angle 0, rad (link side).
    pub zero_offset_rad: f64,
    /// Rotor inertia, motor side, kg*m^2 (required with `rtob-dynamics`).
    pub rotor_inertia_kg_m2: Option<f64>,
}

/// One `[[arm]]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSettings {
    pub name: String,
    /// As written (relative to the configuration file's directory unless absolute).
    pub urdf: PathBuf,
    pub gravity_base_m_s2: [f64; 3],
    /// The RTOB subtracts the arm's `M(q)q_ddot + C q_dot` too, and its own inertia is
    /// each joint's rotor inertia.
    pub rtob_dynamics: bool,
    /// The DOB's and the acceleration controller's nominal inertia follows the posture,
    /// `J_m + (r^2/eta) M_ii(q)`.
    pub dob_inertia_follows_posture: bool,
    /// In the file's order until the URDF is loaded, then in the chain's order.
    pub joints: Vec<ArmJointSettings>,
    /// The URDF's arm, once loaded.
    pub loaded: Option<LoadedArm>,
}

/// The URDF behind an arm.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedArm {
    pub path: PathBuf,
    pub urdf: UrdfArm,
}

/// Validate arm `index`; `taken[i]` is the arm that already uses axis i.
pub fn arm(
    index: usize,
    raw: &RawArm,
    axes: &[AxisSettings],
    taken: &mut [Option<usize>],
) -> Result<ArmSettings> {
    let prefix = format!("arm[{index}]");
    let k = |key: &str| join(&prefix, key);
    let arm_name = name(
        &k("name"),
        required(&k("name"), raw.name.as_deref(), "a unique arm name")?,
        "give a unique, non-empty name",
    )?;
    let urdf = required(
        &k("urdf"),
        raw.urdf.clone(),
        "the arm's URDF file (relative to this file)",
    )?;
    let gravity_base_m_s2 = match &raw.gravity_m_s2 {
        None => DEFAULT_ARM_GRAVITY_M_S2,
        Some(g) => {
            let [x, y, z] = g.as_slice() else {
                return Err(ConfigError::new(
                    k("gravity-m-s2"),
                    format!("{} values given; give gravity in the URDF's base frame as [x, y, z] m/s^2, e.g. [0.0, 0.0, -9.80665] for a base with z up", g.len()),
                ));
            };
            for v in [x, y, z] {
                finite(&k("gravity-m-s2"), *v, "m/s^2", "give finite components")?;
            }
            [*x, *y, *z]
        }
    };
    let rtob_dynamics = raw.rtob_dynamics.unwrap_or(false);
    let dob_inertia_follows_posture = raw.dob_inertia_follows_posture.unwrap_or(false);
    let needs_rotor = match (rtob_dynamics, dob_inertia_follows_posture) {
        (true, _) => Some("rtob-dynamics"),
        (false, true) => Some("dob-inertia-follows-posture"),
        (false, false) => None,
    };
    let raw_joints = required(
        &k("joints"),
        raw.joints.as_ref(),
        "[{ urdf-joint = \"...\", axis = \"...\" }, ...], one entry per revolute joint of the URDF",
    )?;
    if raw_joints.is_empty() {
        return Err(ConfigError::new(
            k("joints"),
            "is empty; map every revolute joint of the URDF to an axis",
        ));
    }
    let mut joints: Vec<ArmJointSettings> = Vec::with_capacity(raw_joints.len());
    for (j, raw_joint) in raw_joints.iter().enumerate() {
        let jk = |key: &str| format!("{prefix}.joints[{j}].{key}");
        let urdf_joint = name(
            &jk("urdf-joint"),
            required(
                &jk("urdf-joint"),
                raw_joint.urdf_joint.as_deref(),
                "the URDF joint's name",
            )?,
            "give the joint's name as the URDF spells it",
        )?;
        if let Some(other) = joints.iter().position(|o| o.urdf_joint == urdf_joint) {
            return Err(ConfigError::new(
                jk("urdf-joint"),
                format!("{urdf_joint:?} is also joints[{other}]; map each URDF joint once"),
            ));
        }
        let axis_name = required(
            &jk("axis"),
            raw_joint.axis.as_deref(),
            "the driving axis's name",
        )?;
        let axis = axis_named(&jk("axis"), axis_name, axes)?;
        if let Some(other) = taken[axis] {
            return Err(ConfigError::new(
                jk("axis"),
                format!("axis {axis_name:?} already drives a joint of arm[{other}]; an axis drives one joint of one arm"),
            ));
        }
        taken[axis] = Some(index);
        let zero_offset_rad = match raw_joint.zero_offset_rad {
            None => 0.0,
            Some(v) => finite(
                &jk("zero-offset-rad"),
                v,
                "rad",
                "give the URDF angle at motor angle 0",
            )?,
        };
        let rotor_inertia_kg_m2 = match raw_joint.rotor_inertia_kg_m2 {
            None if needs_rotor.is_some() => {
                let key = needs_rotor.unwrap_or_default();
                return Err(ConfigError::new(
                    jk("rotor-inertia-kg-m2"),
                    format!("is missing; {prefix}.{key} = true needs each joint's rotor inertia (motor side, from the motor's datasheet), e.g. rotor-inertia-kg-m2 = 2.0e-5, or set {key} = false"),
                ));
            }
            None => None,
            Some(v) => Some(positive(
                &jk("rotor-inertia-kg-m2"),
                v,
                "kg*m^2",
                "give the rotor inertia at the motor, e.g. 2.0e-5",
            )?),
        };
        if let Some(rotor) = rotor_inertia_kg_m2 {
            let effective = axes[axis].rtob_model().inertia_kg_m2;
            if needs_rotor.is_some() && rotor > effective {
                return Err(ConfigError::new(
                    jk("rotor-inertia-kg-m2"),
                    format!("= {} kg*m^2 is more than axis {axis_name:?}'s whole identified inertia {} kg*m^2 (rotor plus links); give the rotor's alone", num(rotor), num(effective)),
                ));
            }
        }
        joints.push(ArmJointSettings {
            urdf_joint,
            axis,
            zero_offset_rad,
            rotor_inertia_kg_m2,
        });
    }
    Ok(ArmSettings {
        name: arm_name,
        urdf,
        gravity_base_m_s2,
        rtob_dynamics,
        dob_inertia_follows_posture,
        joints,
        loaded: None,
    })
}

/// Read every arm's URDF (relative paths against `base_dir`), check that the mapping
/// covers its chain exactly, and put the joints in chain order. Joint ranges that the
/// axis allows beyond the URDF's limits are warnings.
pub fn apply_arms(cfg: &mut Config, base_dir: &Path) -> Result<()> {
    for i in 0..cfg.arms.len() {
        let key = format!("arm[{i}].urdf");
        let arm = &cfg.arms[i];
        let path = if arm.urdf.is_absolute() {
            arm.urdf.clone()
        } else {
            base_dir.join(&arm.urdf)
        };
        let text = super::read_small_file(&path).map_err(|e| {
            ConfigError::new(
                key.clone(),
                format!(
                    "cannot read {}: {e}; give the arm's URDF file (relative to this file)",
                    path.display()
                ),
            )
        })?;
        let [x, y, z] = arm.gravity_base_m_s2;
        let urdf = arm_from_urdf(&text, Vector3::new(x, y, z)).map_err(|e| {
            ConfigError::new(
                key.clone(),
                format!("{} is not an arm this daemon can use: {e}", path.display()),
            )
        })?;
        let mut ordered = Vec::with_capacity(urdf.joint_names.len());
        for chain_joint in &urdf.joint_names {
            let Some(j) = arm.joints.iter().position(|j| &j.urdf_joint == chain_joint) else {
                return Err(ConfigError::new(
                    format!("arm[{i}].joints"),
                    format!(
                        "URDF joint {chain_joint:?} has no axis; add {{ urdf-joint = {chain_joint:?}, axis = \"...\" }} (the chain's joints: {:?})",
                        urdf.joint_names
                    ),
                ));
            };
            ordered.push(arm.joints[j].clone());
        }
        if let Some((j, extra)) = arm
            .joints
            .iter()
            .enumerate()
            .find(|(_, j)| !urdf.joint_names.contains(&j.urdf_joint))
        {
            return Err(ConfigError::new(
                format!("arm[{i}].joints[{j}].urdf-joint"),
                format!(
                    "{:?} is not a revolute joint of {}'s chain; allowed: one of {:?}",
                    extra.urdf_joint,
                    path.display(),
                    urdf.joint_names
                ),
            ));
        }
        for (joint, limit) in ordered.iter().zip(&urdf.limits) {
            let axis = &cfg.axes[joint.axis];
            let r = axis.gearbox.ratio;
            let lo = r * axis.limits.position_min_rad + joint.zero_offset_rad;
            let hi = r * axis.limits.position_max_rad + joint.zero_offset_rad;
            if lo < limit.lower_rad - 1e-9 || hi > limit.upper_rad + 1e-9 {
                cfg.warnings.push(format!(
                    "arm[{i}] {:?}: axis {:?} allows URDF joint {:?} the range [{}, {}] rad, beyond the URDF's limits [{}, {}] rad",
                    cfg.arms[i].name,
                    axis.name,
                    joint.urdf_joint,
                    num(lo),
                    num(hi),
                    num(limit.lower_rad),
                    num(limit.upper_rad)
                ));
            }
        }
        for joint in &ordered {
            let axis_index = joint.axis;
            let axis = &mut cfg.axes[axis_index];
            let sim = &axis.sim;
            if let Some((key, _)) = [
                ("link-shaft-mass-kg", sim.link_shaft_mass_kg),
                ("link-load-mass-kg", sim.link_load_mass_kg),
                ("link-com-distance-m", sim.link_com_distance_m),
                ("link-inertia-zz-kg-m2", sim.link_inertia_zz_kg_m2),
            ]
            .into_iter()
            .find(|(_, v)| *v != 0.0)
            {
                return Err(ConfigError::new(
                    format!("axis[{axis_index}].sim.{key}"),
                    format!(
                        "axis {:?} drives URDF joint {:?} of arm {:?}: its simulated link is the URDF's; remove the key",
                        axis.name, joint.urdf_joint, cfg.arms[i].name
                    ),
                ));
            }
            if axis.identified.gravity.is_none() {
                continue;
            }
            let from_file = axis
                .identified
                .calibration
                .as_ref()
                .is_some_and(|c| c.parts.contains(&"gravity"));
            if !from_file {
                return Err(ConfigError::new(
                    format!("axis[{axis_index}].identified.gravity"),
                    format!(
                        "axis {:?} drives URDF joint {:?} of arm {:?}, whose gravity is the arm's g(q); remove this per-joint model",
                        axis.name, joint.urdf_joint, cfg.arms[i].name
                    ),
                ));
            }
            axis.identified.gravity = None;
            cfg.warnings.push(format!(
                "axis {:?}: the calibration file's per-joint gravity is not used; the arm {:?}'s g(q) is",
                axis.name, cfg.arms[i].name
            ));
        }
        let arm = &mut cfg.arms[i];
        arm.joints = ordered;
        arm.loaded = Some(LoadedArm { path, urdf });
    }
    Ok(())
}
