//! Typed daemon configuration: TOML -> [`RawConfig`] (serde, what the file says) ->
//! [`Config`] (validated, SI units, cut-offs in rad/s, ready for the daemon).
//!
//! Validation refuses anything the daemon could only discover on the robot: an unknown
//! key (a misspelt safety limit must not be silently ignored), NaN or infinity, values
//! outside their range, cut-offs above the loop's Nyquist frequency, a bus that cannot
//! carry a cycle's frames. Each refusal is one [`ConfigError`] naming the key path, the
//! value, what is allowed and the fix. What is legal but doubtful becomes a line in
//! [`Config::warnings`]. [`report`] prints the derived numbers (`rtobd check-config`).
//!
//! Conversions to the library's types live on [`AxisSettings`] (`observer_config`,
//! `nominal`, `rtob_model`, `drive_config`, `plant_config`, `environment`, ...) and
//! [`PairSettings::bilateral_gains`].

mod arm;
mod axis;
mod bus;
mod bus_load;
mod calibration;
mod check;
mod clutch;
mod convert;
mod daemon;
mod drive_check;
mod error;
mod lookup;
mod model;
mod observer;
mod pair;
mod parse;
pub mod raw;
mod report;
mod safety;
mod sim;

#[cfg(test)]
mod schema_probe;
#[cfg(test)]
mod tests_arm;
#[cfg(test)]
mod tests_axis;
#[cfg(test)]
mod tests_buses;
#[cfg(test)]
mod tests_sections;
#[cfg(test)]
mod tests_shipped;
#[cfg(test)]
mod tests_support;

pub use arm::{ArmJointSettings, ArmSettings, LoadedArm, DEFAULT_ARM_GRAVITY_M_S2};
pub use axis::{AxisLimits, AxisSettings, MAX_AXES};
pub use bus::{BusInterface, BusSettings};
pub use bus_load::cycle_frames;
pub use clutch::ClutchSettings;
pub use daemon::{DaemonSettings, ALLOWED_LOOP_RATES_HZ, DEFAULT_COMMAND_SOCKET};
pub use error::ConfigError;
pub use lookup::{default_search_paths, find_config};
pub use model::IdentifiedModel;
pub use observer::ObserverSettings;
pub use pair::{GainsSource, PairSettings};
pub use raw::{BusKind, RawConfig, StartMode, StopMode};
pub use report::report;
pub use rtobd_core::wire::MAX_ARMS;
pub use safety::{IpcSettings, SafetySettings};
pub use sim::SimSettings;

use crate::bus::BusLoad;

/// Largest configuration or calibration file read, bytes (the shipped ones are < 20 kB).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// A regular file of at most [`MAX_FILE_BYTES`], as text: a device such as `/dev/zero`,
/// a FIFO or a huge file is refused instead of being read until memory runs out.
pub fn read_small_file(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    let file = std::fs::File::open(path)?;
    if !file.metadata()?.is_file() {
        return Err(std::io::Error::other(
            "not a regular file (a device, FIFO or directory?)",
        ));
    }
    let mut text = String::new();
    file.take(MAX_FILE_BYTES + 1).read_to_string(&mut text)?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(std::io::Error::other(format!(
            "larger than {MAX_FILE_BYTES} bytes; not a configuration or calibration file"
        )));
    }
    Ok(text)
}
use std::path::{Path, PathBuf};

/// A validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub daemon: DaemonSettings,
    pub bus: BusSettings,
    pub safety: SafetySettings,
    pub ipc: IpcSettings,
    pub axes: Vec<AxisSettings>,
    pub pairs: Vec<PairSettings>,
    /// `[[arm]]`s: URDF arms whose joints are axes (their URDFs are read by [`Config::load`]).
    pub arms: Vec<ArmSettings>,
    /// `[clutch]`: the clutch pedal, if any.
    pub clutch: ClutchSettings,
    /// Worst-case load of one cycle's frames at the nominal bitrate, per bus.
    pub bus_load: Vec<BusLoad>,
    /// Legal but doubtful settings, one sentence each (printed at start-up).
    pub warnings: Vec<String>,
}

impl Config {
    /// Parse and validate TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let (raw, index) = parse::parse(text)?;
        Self::from_raw(&raw).map_err(|mut e| {
            e.line = index.line_of(&e.path);
            e
        })
    }

    /// Read, parse and validate a file, then load the axes' calibration files (relative
    /// to its directory); errors name the file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = read_small_file(path).map_err(|e| {
            ConfigError::new("", format!("cannot read the configuration: {e}")).in_file(path)
        })?;
        let mut cfg = Self::from_toml_str(&text).map_err(|e| e.in_file(path))?;
        let base = path.parent().unwrap_or(Path::new("."));
        calibration::apply_calibrations(&mut cfg, base).map_err(|mut e| {
            e.line = parse::parse(&text)
                .ok()
                .and_then(|(_, index)| index.line_of(&e.path));
            e.in_file(path)
        })?;
        arm::apply_arms(&mut cfg, base).map_err(|mut e| {
            e.line = parse::parse(&text)
                .ok()
                .and_then(|(_, index)| index.line_of(&e.path));
            e.in_file(path)
        })?;
        Ok(cfg)
    }

    /// Load `explicit` if given, else the first file that exists of
    /// [`default_search_paths`]; returns the configuration and the file used.
    pub fn lookup(explicit: Option<&Path>) -> Result<(Self, PathBuf), ConfigError> {
        let home = std::env::var_os("HOME");
        let path = find_config(explicit, home.as_deref().map(Path::new), |p| p.is_file())?;
        Ok((Self::load(&path)?, path))
    }

    /// Validate the serde layer.
    pub fn from_raw(raw: &RawConfig) -> Result<Self, ConfigError> {
        let mut warnings = Vec::new();
        let daemon = daemon::daemon(&raw.daemon)?;
        let bus = bus::bus(&raw.bus)?;
        if bus.kind == BusKind::Socketcan && bus.drive_clock == crate::drive::DriveClock::SyncLocked
        {
            warnings.push(
                "bus.drive-clock = \"sync-locked\" counts one period per SYNC between samples: \
                 right only for simulated drives whose time follows SYNC (vcan-sim clock = \
                 \"sync-locked\"); real drives sample in real time, set \"wall\" for them"
                    .to_owned(),
            );
        }
        let safety = safety::safety(&raw.safety, &mut warnings)?;
        let ipc = safety::ipc(&raw.ipc, daemon.loop_rate_hz)?;
        let period_s = daemon.period_s();
        if raw.axis.is_empty() || raw.axis.len() > MAX_AXES {
            return Err(ConfigError::new(
                "axis",
                format!(
                    "{} [[axis]] sections given; allowed: 1 to {MAX_AXES}; describe each driven joint in its own [[axis]]",
                    raw.axis.len()
                ),
            ));
        }
        let mut axes: Vec<AxisSettings> = Vec::with_capacity(raw.axis.len());
        for (i, a) in raw.axis.iter().enumerate() {
            let bus_index = bus.resolve(&format!("axis[{i}].bus"), a.bus.as_deref())?;
            let mut a = axis::axis(i, a, period_s, &safety, &mut warnings)?;
            a.bus = bus_index;
            a.frame_kind = bus.interfaces[bus_index].frame_kind_of(a.protocol);
            if let Some(j) = axes.iter().position(|b| b.name == a.name) {
                return Err(ConfigError::new(
                    format!("axis[{i}].name"),
                    format!(
                        "{:?} is also the name of axis[{j}]; axis names must be unique",
                        a.name
                    ),
                ));
            }
            let jump_rad = a.limits.velocity_max_rad_s * period_s;
            if jump_rad > safety.max_position_jump_rad {
                warnings.push(format!(
                    "axis[{i}]: at velocity-limit-rad-s the motor moves {} rad per cycle, more than \
                     safety.max-position-jump-rad = {} rad: fast legal motion would read as a position jump",
                    check::num(jump_rad),
                    safety.max_position_jump_rad
                ));
            }
            axes.push(a);
        }
        bus_load::check_ids(&axes)?;
        let bus_load = (0..bus.interfaces.len())
            .map(|k| {
                bus_load::bus_load(
                    &bus,
                    k,
                    &axes,
                    period_s,
                    daemon.loop_rate_hz,
                    daemon.receive_deadline_fraction,
                    &mut warnings,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        if raw.arm.len() > MAX_ARMS {
            return Err(ConfigError::new(
                "arm",
                format!(
                    "{} [[arm]] sections given; allowed: at most {MAX_ARMS} (the tip wrenches \
                     one estimate sample carries); describe the remaining joints as plain \
                     [[axis]] sections",
                    raw.arm.len()
                ),
            ));
        }
        let mut in_arm = vec![None; axes.len()];
        let mut arms: Vec<ArmSettings> = Vec::with_capacity(raw.arm.len());
        for (i, a) in raw.arm.iter().enumerate() {
            let a = arm::arm(i, a, &axes, &mut in_arm)?;
            if let Some(j) = arms.iter().position(|b| b.name == a.name) {
                return Err(ConfigError::new(
                    format!("arm[{i}].name"),
                    format!(
                        "{:?} is also the name of arm[{j}]; arm names must be unique",
                        a.name
                    ),
                ));
            }
            arms.push(a);
        }
        // `[[pair]]`s, then each `[[arm-pair]]`'s pairs; `origin[k]` is pair k's section.
        let mut taken: Vec<Option<String>> = vec![None; axes.len()];
        let mut pairs: Vec<PairSettings> = Vec::with_capacity(raw.pair.len());
        let mut origin: Vec<String> = Vec::with_capacity(raw.pair.len());
        let mut add = |p: PairSettings, section: String| {
            if let Some(j) = pairs.iter().position(|q| q.name == p.name) {
                return Err(ConfigError::new(
                    format!("{section}.name"),
                    format!(
                        "{:?} is also the name of {}; pair names must be unique",
                        p.name, origin[j]
                    ),
                ));
            }
            pairs.push(p);
            origin.push(section);
            Ok(())
        };
        for (i, p) in raw.pair.iter().enumerate() {
            add(pair::pair(i, p, &axes, &mut taken)?, format!("pair[{i}]"))?;
        }
        for (i, p) in raw.arm_pair.iter().enumerate() {
            for p in pair::arm_pair(i, p, &arms, &axes, &mut taken)? {
                add(p, format!("arm-pair[{i}]"))?;
            }
        }
        if daemon.mode_at_start == StartMode::Bilateral && pairs.is_empty() {
            return Err(ConfigError::new(
                "daemon.mode-at-start",
                "\"bilateral\" needs at least one [[pair]] or [[arm-pair]]; add a pair or start in \"idle\" or \"hold\"",
            ));
        }
        let clutch = clutch::clutch(&raw.clutch, &bus, &axes)?;
        for (k, b) in bus.interfaces.iter().enumerate() {
            let pedal_here = clutch.pedal.is_some() && clutch.pedal_bus == k;
            if !pedal_here && !axes.iter().any(|a| a.bus == k) {
                warnings.push(format!(
                    "{} ({:?}) has no axes and no clutch pedal: nothing the daemon reads comes on \
                     it (its socket would take every frame and drop it); remove it",
                    b.key, b.name
                ));
            }
        }
        if clutch.pedal.is_some() && pairs.is_empty() {
            warnings.push(
                "[clutch] pedal is set but there is no [[pair]]: the clutch only acts on pairs"
                    .to_owned(),
            );
        }
        Ok(Self {
            daemon,
            bus,
            safety,
            ipc,
            axes,
            pairs,
            arms,
            clutch,
            bus_load,
            warnings,
        })
    }

    /// The axis called `name`.
    pub fn axis(&self, name: &str) -> Option<&AxisSettings> {
        self.axes.iter().find(|a| a.name == name)
    }

    /// Stop braking of axis `index` under `stop-mode = "damping"` (the safety value, or
    /// the axis's hold damping); None under "zero-torque".
    pub fn stop_damping_nm_s_per_rad(&self, index: usize) -> Option<f64> {
        match self.safety.stop_mode {
            StopMode::ZeroTorque => None,
            StopMode::Damping => Some(
                self.safety
                    .stop_damping_nm_s_per_rad
                    .unwrap_or(self.axes[index].observer.hold_damping_nm_s_per_rad),
            ),
        }
    }
}
