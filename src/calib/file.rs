//! Calibration results as TOML, raw samples as CSV (I/O). A failed calibration never
//! replaces a good file: files are written to a temporary name and renamed on success.

use super::{CalibError, FrictionResult, GravityResult, InertiaResult, VerifyResult};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// One calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct CalibrationFile {
    /// Passed in by the caller (the library has no clock).
    pub date: String,
    pub axis: String,
    /// How the data were taken, e.g. "sim: constant-speed runs, sweep, torque steps".
    pub method: String,
    /// What the torque values are relative to.
    pub units: String,
    /// Raw-sample CSV files, relative to this file's directory.
    #[serde(default)]
    pub raw_data_csv: Vec<String>,
    pub friction: Option<FrictionSection>,
    pub gravity: Option<GravitySection>,
    pub inertia: Option<InertiaSection>,
    pub verify: Option<VerifySection>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct FrictionSection {
    pub coulomb_nm: f64,
    pub coulomb_std_nm: f64,
    /// Breakaway friction F_s (equals F_c without a Stribeck fit), N*m.
    #[serde(default)]
    pub static_nm: f64,
    #[serde(default)]
    pub static_std_nm: f64,
    /// The fixed Stribeck velocity of the fit, rad/s; 0: no Stribeck term.
    #[serde(default)]
    pub stribeck_velocity_rad_s: f64,
    pub viscous_nm_s_per_rad: f64,
    pub viscous_std_nm_s_per_rad: f64,
    pub residual_rms_nm: f64,
    pub condition_number: f64,
    pub samples: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct GravitySection {
    pub amplitude_motor_nm: f64,
    pub amplitude_std_nm: f64,
    pub offset_rad: f64,
    pub offset_std_rad: f64,
    pub residual_rms_nm: f64,
    pub samples: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct InertiaSection {
    pub inertia_kg_m2: f64,
    pub inertia_std_kg_m2: f64,
    pub deviation_from_nominal_percent: f64,
    /// Worst velocity-ramp residual of the runs, rad/s.
    pub residual_rms_rad_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct VerifySection {
    pub rms_nm: f64,
    pub peak_nm: f64,
    pub rms_percent_of_rated: f64,
    pub limit_nm: f64,
    pub passed: bool,
}

/// Units note for results from the DOB.
pub const DOB_UNITS: &str =
    "motor side, SI; torques and inertia in the DOB's units (true value * K_tn/K_t): use \
     them with the RTOB torque constant = nominal K_tn";

impl FrictionSection {
    pub fn from_result(r: &FrictionResult) -> Self {
        Self {
            coulomb_nm: r.fit.params.coulomb_nm,
            coulomb_std_nm: r.fit.coulomb_std_nm,
            static_nm: r.fit.params.static_nm,
            static_std_nm: r.fit.static_std_nm,
            stribeck_velocity_rad_s: r.fit.params.stribeck_velocity_rad_s,
            viscous_nm_s_per_rad: r.fit.params.viscous_nm_s_per_rad,
            viscous_std_nm_s_per_rad: r.fit.viscous_std_nm_s_per_rad,
            residual_rms_nm: r.fit.residual_rms_nm,
            condition_number: r.fit.condition_number,
            samples: r.fit.samples_used,
        }
    }
}

impl GravitySection {
    pub fn from_result(r: &GravityResult) -> Self {
        Self {
            amplitude_motor_nm: r.fit.amplitude_nm,
            amplitude_std_nm: r.fit.amplitude_std_nm,
            offset_rad: r.fit.offset_rad,
            offset_std_rad: r.fit.offset_std_rad,
            residual_rms_nm: r.fit.residual_rms_nm,
            samples: r.fit.samples_used,
        }
    }
}

impl InertiaSection {
    pub fn from_result(r: &InertiaResult) -> Self {
        Self {
            inertia_kg_m2: r.inertia_kg_m2,
            inertia_std_kg_m2: r.inertia_std_kg_m2,
            deviation_from_nominal_percent: r.deviation_from_nominal_percent,
            residual_rms_rad_s: r.runs.iter().fold(0.0, |m, x| m.max(x.residual_rms_rad_s)),
        }
    }
}

impl VerifySection {
    pub fn from_result(r: &VerifyResult) -> Self {
        Self {
            rms_nm: r.rms_nm,
            peak_nm: r.peak_nm,
            rms_percent_of_rated: r.rms_percent_of_rated,
            limit_nm: r.limit_nm,
            passed: r.passed,
        }
    }
}

impl CalibrationFile {
    pub fn to_toml_string(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    pub fn from_toml_str(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = crate::config::read_small_file(path)?;
        Ok(Self::from_toml_str(&text)?)
    }
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename,
/// so `path` is either the old or the complete new file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// CSV text: a header line (units in the column names) and one line per row.
pub fn csv_text(header: &[&str], rows: impl IntoIterator<Item = Vec<f64>>) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for row in rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        s += &cells.join(",");
        s.push('\n');
    }
    s
}

/// Store an outcome at `path`: on success the file (atomically, returns true); on failure
/// `path` stays untouched and the reason goes to `<path>.failed.txt` (returns false).
pub fn commit(path: &Path, outcome: &Result<CalibrationFile, CalibError>) -> anyhow::Result<bool> {
    match outcome {
        Ok(file) => {
            write_atomic(path, file.to_toml_string()?.as_bytes())?;
            Ok(true)
        }
        Err(e) => {
            let mut failed = path.as_os_str().to_owned();
            failed.push(".failed.txt");
            write_atomic(Path::new(&failed), format!("{e}\n").as_bytes())?;
            Ok(false)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> CalibrationFile {
        CalibrationFile {
            date: "2025-01-02".into(),
            axis: "master".into(),
            method: "sim".into(),
            units: DOB_UNITS.into(),
            raw_data_csv: vec!["master-friction.csv".into()],
            friction: Some(FrictionSection {
                coulomb_nm: 0.0084,
                coulomb_std_nm: 1e-5,
                static_nm: 0.0084,
                static_std_nm: 1e-5,
                stribeck_velocity_rad_s: 0.0,
                viscous_nm_s_per_rad: 2.1e-5,
                viscous_std_nm_s_per_rad: 1e-7,
                residual_rms_nm: 2e-4,
                condition_number: 3.5,
                samples: 560,
            }),
            gravity: Some(GravitySection {
                amplitude_motor_nm: 0.0258,
                amplitude_std_nm: 1e-5,
                offset_rad: 0.3,
                offset_std_rad: 1e-3,
                residual_rms_nm: 1e-4,
                samples: 900,
            }),
            inertia: None,
            verify: Some(VerifySection {
                rms_nm: 1e-3,
                peak_nm: 3e-3,
                rms_percent_of_rated: 0.3,
                limit_nm: 3.16e-3,
                passed: true,
            }),
        }
    }

    #[test]
    fn toml_round_trips() {
        let f = sample();
        let text = f.to_toml_string().unwrap();
        assert!(text.contains("coulomb-nm"), "{text}");
        assert_eq!(CalibrationFile::from_toml_str(&text).unwrap(), f);
    }

    #[test]
    fn failure_leaves_good_file_untouched() {
        let dir = std::env::temp_dir().join(format!("rtobd-calib-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("master.toml");
        assert!(commit(&path, &Ok(sample())).unwrap());
        let before = std::fs::read(&path).unwrap();
        let failed = Err(CalibError::Aborted);
        assert!(!commit(&path, &failed).unwrap());
        assert_eq!(std::fs::read(&path).unwrap(), before);
        assert!(dir.join("master.toml.failed.txt").is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
