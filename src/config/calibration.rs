//! `[axis.identified] calibration-file`: the result of `rtobd calibrate`, loaded over the
//! identified values when the configuration is read from a file (I/O, configuration time).
//!
//! The file's torques and inertia are in the DOB's units (true value * K_tn/K_t). Values
//! the file does not contain are taken from `[axis.identified]`, rescaled to those units,
//! and the RTOB's torque constant becomes K_tn, so the model stays in one unit system.

use super::{AxisSettings, Config, ConfigError};
use crate::calib::file::CalibrationFile;
use crate::model::{FrictionParams, GravityModel};
use std::path::{Path, PathBuf};

/// Where a loaded calibration came from.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedCalibration {
    pub path: PathBuf,
    pub date: String,
    /// Which parts the file provided: "friction", "gravity", "inertia".
    pub parts: Vec<&'static str>,
}

/// Load every axis's calibration file (relative paths are relative to `base_dir`, the
/// configuration file's directory). A missing file is a warning (the configured values
/// apply); an unreadable, malformed or failed one is an error naming the key and the fix.
pub fn apply_calibrations(cfg: &mut Config, base_dir: &Path) -> Result<(), ConfigError> {
    for i in 0..cfg.axes.len() {
        let Some(file) = cfg.axes[i].identified.calibration_file.clone() else {
            continue;
        };
        let key = format!("axis[{i}].identified.calibration-file");
        let path = if file.is_absolute() {
            file
        } else {
            base_dir.join(file)
        };
        let name = cfg.axes[i].name.clone();
        if !path.exists() {
            cfg.warnings.push(format!(
                "{key}: {} does not exist, so axis {name:?} runs on its [axis.identified] \
                 values; calibrate it with `rtobd calibrate all --axis {name}`",
                path.display()
            ));
            continue;
        }
        let text = super::read_small_file(&path).map_err(|e| {
            ConfigError::new(
                key.clone(),
                format!("cannot read {}: {e}; check its permissions", path.display()),
            )
        })?;
        let cal = CalibrationFile::from_toml_str(&text).map_err(|e| {
            ConfigError::new(
                key.clone(),
                format!(
                    "{} is not a calibration file: {}; write it with `rtobd calibrate` or \
                     remove the key",
                    path.display(),
                    e.message()
                ),
            )
        })?;
        let loaded =
            apply(&mut cfg.axes[i], &cal, &path).map_err(|m| ConfigError::new(key.clone(), m))?;
        cfg.axes[i].identified.calibration = Some(loaded);
    }
    Ok(())
}

fn apply(
    axis: &mut AxisSettings,
    cal: &CalibrationFile,
    path: &Path,
) -> Result<LoadedCalibration, String> {
    let shown = path.display();
    if cal.axis != axis.name {
        return Err(format!(
            "{shown} calibrates axis {:?}, not {:?}; point the key at this axis's file",
            cal.axis, axis.name
        ));
    }
    if let Some(v) = &cal.verify {
        if !v.passed {
            return Err(format!(
                "{shown} failed its verification (RTOB RMS {} N*m > {} N*m); calibrate again",
                v.rms_nm, v.limit_nm
            ));
        }
    }
    let finite_positive = |what: &str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(format!(
                "{shown}: {what} = {x} is not a positive number; calibrate again"
            ))
        }
    };
    let id = &mut axis.identified;
    let k_tn = axis.nominal.torque_constant_nm_per_a;
    // Bring the configured values into the file's (DOB) units first.
    let to_dob = k_tn / id.torque_constant_nm_per_a;
    id.inertia_kg_m2 *= to_dob;
    if let Some(f) = &mut id.friction {
        f.coulomb_nm *= to_dob;
        f.static_nm *= to_dob;
        f.viscous_nm_s_per_rad *= to_dob;
    }
    if let Some(g) = &mut id.gravity {
        g.amplitude_motor_nm *= to_dob;
    }
    id.torque_constant_nm_per_a = k_tn;
    let mut parts = Vec::new();
    if let Some(f) = &cal.friction {
        let coulomb = finite_positive("friction.coulomb-nm", f.coulomb_nm)?;
        let viscous = f.viscous_nm_s_per_rad;
        if !(viscous.is_finite() && viscous >= 0.0) {
            return Err(format!(
                "{shown}: friction.viscous-nm-s-per-rad = {viscous} must be >= 0; calibrate again"
            ));
        }
        let (static_nm, ws) = if f.stribeck_velocity_rad_s > 0.0 {
            (f.static_nm, f.stribeck_velocity_rad_s)
        } else {
            (coulomb, 0.0)
        };
        id.friction = Some(FrictionParams {
            coulomb_nm: coulomb,
            static_nm,
            stribeck_velocity_rad_s: ws,
            viscous_nm_s_per_rad: viscous,
        });
        parts.push("friction");
    }
    if let Some(g) = &cal.gravity {
        if !(g.amplitude_motor_nm.is_finite() && g.offset_rad.is_finite()) {
            return Err(format!("{shown}: gravity is not finite; calibrate again"));
        }
        id.gravity = Some(GravityModel {
            amplitude_motor_nm: g.amplitude_motor_nm,
            ratio: axis.gearbox.ratio,
            offset_rad: g.offset_rad,
        });
        parts.push("gravity");
    }
    if let Some(j) = &cal.inertia {
        id.inertia_kg_m2 = finite_positive("inertia.inertia-kg-m2", j.inertia_kg_m2)?;
        parts.push("inertia");
    }
    Ok(LoadedCalibration {
        path: path.to_path_buf(),
        date: cal.date.clone(),
        parts,
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests_support::BASE;
    use super::*;
    use crate::calib::file::{FrictionSection, GravitySection, InertiaSection, VerifySection};

    /// The master axis of [`BASE`] with a configured model in K_t = 0.2 N*m/A units
    /// (K_tn = 0.24): values the file lacks must be rescaled by 0.24/0.2 = 1.2.
    const IDENTIFIED: &str = "[axis.identified]\ninertia-kg-m2 = 2.5e-5\n\
        torque-constant-nm-per-a = 0.2\n\
        friction = { coulomb-nm = 0.01, viscous-nm-s-per-rad = 1.0e-5 }\n\
        gravity = { amplitude-motor-nm = 0.02, offset-rad = 0.1 }\n";

    fn file(axis: &str) -> CalibrationFile {
        CalibrationFile {
            date: "2026-12-14".into(),
            axis: axis.into(),
            method: "test".into(),
            units: crate::calib::file::DOB_UNITS.into(),
            raw_data_csv: vec![],
            friction: Some(FrictionSection {
                coulomb_nm: 0.0084,
                coulomb_std_nm: 1e-6,
                static_nm: 0.0084,
                static_std_nm: 1e-6,
                stribeck_velocity_rad_s: 0.0,
                viscous_nm_s_per_rad: 2.1e-5,
                viscous_std_nm_s_per_rad: 1e-8,
                residual_rms_nm: 1e-5,
                condition_number: 5.0,
                samples: 500,
            }),
            gravity: None,
            inertia: Some(InertiaSection {
                inertia_kg_m2: 2.7e-5,
                inertia_std_kg_m2: 1e-8,
                deviation_from_nominal_percent: 35.0,
                residual_rms_rad_s: 0.05,
            }),
            verify: Some(VerifySection {
                rms_nm: 6e-4,
                peak_nm: 7e-3,
                rms_percent_of_rated: 0.19,
                limit_nm: 3.16e-3,
                passed: true,
            }),
        }
    }

    /// A temporary directory with `rtobd.toml` = BASE (+ the master's identified section
    /// pointing at `cal.toml`) and `cal.toml` = `contents`.
    fn setup(tag: &str, contents: Option<&str>) -> (PathBuf, Result<Config, ConfigError>) {
        let dir = std::env::temp_dir().join(format!("rtobd-cfg-cal-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = BASE.replacen(
            "[axis.observer]",
            &format!("{IDENTIFIED}calibration-file = \"cal.toml\"\n\n[axis.observer]"),
            1,
        );
        std::fs::write(dir.join("rtobd.toml"), text).unwrap();
        let _ = std::fs::remove_file(dir.join("cal.toml"));
        if let Some(c) = contents {
            std::fs::write(dir.join("cal.toml"), c).unwrap();
        }
        let r = Config::load(dir.join("rtobd.toml"));
        (dir, r)
    }

    #[test]
    fn file_values_replace_and_the_rest_is_rescaled_to_dob_units() {
        let text = file("master").to_toml_string().unwrap();
        let (dir, r) = setup("apply", Some(&text));
        let cfg = r.unwrap();
        let id = &cfg.axes[0].identified;
        assert_eq!(id.torque_constant_nm_per_a, 0.24);
        assert_eq!(id.inertia_kg_m2, 2.7e-5);
        let f = id.friction.unwrap();
        assert_eq!((f.coulomb_nm, f.static_nm), (0.0084, 0.0084));
        assert_eq!(f.viscous_nm_s_per_rad, 2.1e-5);
        assert_eq!(f.stribeck_velocity_rad_s, 0.0);
        // Gravity was not in the file: the configured 0.02 N*m at K_t = 0.2 is 0.024 in
        // K_tn = 0.24 units; the offset is unchanged.
        let g = id.gravity.unwrap();
        assert!((g.amplitude_motor_nm - 0.024).abs() < 1e-15);
        assert_eq!((g.offset_rad, g.ratio), (0.1, 0.0125));
        let c = id.calibration.as_ref().unwrap();
        assert_eq!(c.path, dir.join("cal.toml"));
        assert_eq!(c.parts, ["friction", "inertia"]);
        assert!(cfg.warnings.is_empty(), "{:?}", cfg.warnings);
        // The slave has no calibration and is untouched.
        assert!(cfg.axes[1].identified.calibration.is_none());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn stribeck_fit_is_kept() {
        let mut f = file("master");
        let fr = f.friction.as_mut().unwrap();
        fr.static_nm = 0.011;
        fr.stribeck_velocity_rad_s = 0.5;
        let (dir, r) = setup("stribeck", Some(&f.to_toml_string().unwrap()));
        let p = r.unwrap().axes[0].identified.friction.unwrap();
        assert_eq!((p.static_nm, p.stribeck_velocity_rad_s), (0.011, 0.5));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn missing_file_is_a_warning_and_the_configured_values_apply() {
        let (dir, r) = setup("missing", None);
        let cfg = r.unwrap();
        let id = &cfg.axes[0].identified;
        assert_eq!(
            (id.torque_constant_nm_per_a, id.inertia_kg_m2),
            (0.2, 2.5e-5)
        );
        assert!(id.calibration.is_none());
        assert_eq!(cfg.warnings.len(), 1);
        assert!(
            cfg.warnings[0].contains("does not exist")
                && cfg.warnings[0].contains("rtobd calibrate all --axis master"),
            "{}",
            cfg.warnings[0]
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    fn refused(tag: &str, contents: &str, fragments: &[&str]) {
        let (dir, r) = setup(tag, Some(contents));
        let e = r.unwrap_err();
        assert_eq!(e.path, "axis[0].identified.calibration-file", "{e}");
        assert!(e.line.is_some(), "{e}");
        for f in fragments {
            assert!(e.message.contains(f), "{f:?} not in {e}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_device_or_an_oversized_file_is_refused_without_reading_it_all() {
        let dir = std::env::temp_dir().join(format!("rtobd-cfg-cal-dev-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = BASE.replacen(
            "[axis.observer]",
            &format!("{IDENTIFIED}calibration-file = \"/dev/zero\"\n\n[axis.observer]"),
            1,
        );
        std::fs::write(dir.join("rtobd.toml"), text).unwrap();
        let e = Config::load(dir.join("rtobd.toml")).unwrap_err();
        assert_eq!(e.path, "axis[0].identified.calibration-file", "{e}");
        assert!(e.message.contains("not a regular file"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
        let big = format!("# {}\n", "x".repeat(super::super::MAX_FILE_BYTES as usize));
        refused("big", &big, &["larger than 1048576 bytes"]);
    }

    #[test]
    fn another_axis_file_is_refused() {
        let text = file("slave").to_toml_string().unwrap();
        refused(
            "axis",
            &text,
            &["calibrates axis \"slave\", not \"master\""],
        );
    }

    #[test]
    fn failed_verification_is_refused() {
        let mut f = file("master");
        f.verify.as_mut().unwrap().passed = false;
        refused(
            "verify",
            &f.to_toml_string().unwrap(),
            &["failed its verification", "calibrate again"],
        );
    }

    #[test]
    fn malformed_and_implausible_files_are_refused() {
        refused("garbage", "date = 3\n", &["is not a calibration file"]);
        let mut f = file("master");
        f.inertia.as_mut().unwrap().inertia_kg_m2 = -1e-5;
        refused(
            "negative",
            &f.to_toml_string().unwrap(),
            &["inertia.inertia-kg-m2 = -0.00001 is not a positive number"],
        );
        let mut f = file("master");
        f.gravity = Some(GravitySection {
            amplitude_motor_nm: f64::NAN,
            amplitude_std_nm: 0.0,
            offset_rad: 0.0,
            offset_std_rad: 0.0,
            residual_rms_nm: 0.0,
            samples: 0,
        });
        refused(
            "nan",
            &f.to_toml_string().unwrap(),
            &["gravity is not finite"],
        );
    }
}
