//! `[axis.nominal]` and `[axis.identified]`: what the DOB and the RTOB believe.

use super::check::{finite, join, positive, real_or, required, Result};
use super::raw::RawIdentified;
use super::sim::friction;
use super::ConfigError;
use crate::model::{FrictionParams, GravityModel, NominalParams};
use std::path::PathBuf;

/// What the RTOB knows of the joint.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifiedModel {
    /// Effective inertia J_n + dJ at the motor, kg*m^2.
    pub inertia_kg_m2: f64,
    /// K_tn + dK_t, N*m/A.
    pub torque_constant_nm_per_a: f64,
    /// None: the RTOB leaves friction in its estimate.
    pub friction: Option<FrictionParams>,
    /// None: the RTOB leaves gravity in (and reads the gravity torque).
    pub gravity: Option<GravityModel>,
    /// Calibration to load over these values ([`Config::load`](super::Config::load) reads
    /// it; relative to the configuration file's directory).
    pub calibration_file: Option<PathBuf>,
    /// The calibration that was loaded over the configured values, if any.
    pub calibration: Option<super::calibration::LoadedCalibration>,
}

pub fn inertia(path: &str, v: Option<f64>) -> Result<f64> {
    positive(
        path,
        required(path, v, "the inertia at the motor in kg*m^2")?,
        "kg*m^2",
        "give J > 0 (kg*cm^2 / 10000)",
    )
}

pub fn torque_constant(path: &str, v: Option<f64>) -> Result<f64> {
    positive(
        path,
        required(path, v, "the torque constant in N*m/A")?,
        "N*m/A",
        "give K_t > 0 (N*cm/A / 100)",
    )
}
pub fn identified(
    path: &str,
    raw: Option<&RawIdentified>,
    nominal: NominalParams,
    ratio: f64,
) -> Result<IdentifiedModel> {
    let Some(raw) = raw else {
        return Ok(IdentifiedModel {
            inertia_kg_m2: nominal.inertia_kg_m2,
            torque_constant_nm_per_a: nominal.torque_constant_nm_per_a,
            friction: None,
            gravity: None,
            calibration_file: None,
            calibration: None,
        });
    };
    let k = |key: &str| join(path, key);
    let gravity = match &raw.gravity {
        None => None,
        Some(g) => {
            let gk = |key: &str| k(&format!("gravity.{key}"));
            let amplitude = required(
                &gk("amplitude-motor-nm"),
                g.amplitude_motor_nm,
                "the peak gravity torque at the motor in N*m",
            )?;
            Some(GravityModel {
                amplitude_motor_nm: finite(
                    &gk("amplitude-motor-nm"),
                    amplitude,
                    "N*m",
                    "give K = (r/eta)*m*g*l_c",
                )?,
                ratio,
                offset_rad: real_or(&gk("offset-rad"), g.offset_rad, 0.0, |p, v| {
                    finite(p, v, "rad", "give the link angle offset")
                })?,
            })
        }
    };
    let calibration_file = raw.calibration_file.clone();
    if calibration_file
        .as_ref()
        .is_some_and(|f| f.as_os_str().is_empty())
    {
        return Err(ConfigError::new(
            k("calibration-file"),
            "is empty; give the calibration file's path or remove the key",
        ));
    }
    Ok(IdentifiedModel {
        inertia_kg_m2: raw.inertia_kg_m2.map_or(Ok(nominal.inertia_kg_m2), |v| {
            inertia(&k("inertia-kg-m2"), Some(v))
        })?,
        torque_constant_nm_per_a: raw
            .torque_constant_nm_per_a
            .map_or(Ok(nominal.torque_constant_nm_per_a), |v| {
                torque_constant(&k("torque-constant-nm-per-a"), Some(v))
            })?,
        friction: raw
            .friction
            .as_ref()
            .map(|f| friction(&k("friction"), f))
            .transpose()?,
        gravity,
        calibration_file,
        calibration: None,
    })
}
