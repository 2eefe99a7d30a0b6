//! vcan-sim configuration: TOML file, then command-line overrides; validated into drives.

use rtobd::drive::cia402::NodeId;
use rtobd::drive::mit::{MitFlavor, MitLimits};
use rtobd::model::{JointParams, NominalParams, ParameterVariation};
use rtobd::sim::drive::{SimCia402Config, SimCia402Drive, SimDrive, SimMitConfig, SimMitDrive};
use rtobd::sim::{ClockMode, Disturbance, Environment, Hand, PlantConfig, Wall};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct SimConfig {
    /// SocketCAN interface.
    pub interface: String,
    /// Physics / timer tick, us.
    pub step_us: u64,
    /// Largest RK4 integration substep of the plants, us (10 us resolves the current
    /// and stiction dynamics finely; a slow host, e.g. an emulated VM, that cannot
    /// simulate in real time needs coarser steps).
    pub substep_us: f64,
    /// iceoryx2 service for ground truth; empty disables it.
    pub truth_service: String,
    /// Whose time the plants follow: the host's, or the master's SYNC.
    pub clock: ClockKind,
    /// sync-locked: simulated time per SYNC, us; unset: the cycle period the master
    /// wrote to object 0x1006 of the drives (1000 us while it has written none).
    pub sync_period_us: Option<u64>,
    /// sync-locked: host time without a SYNC after which simulated time runs with the
    /// host's clock (so watchdogs and heartbeats see a silent master), ms.
    pub free_run_after_ms: u64,
    /// SCHED_FIFO priority of the simulator (1..=99); unset: the normal scheduler. A
    /// simulated drive answers late when it is descheduled, as a real one never does.
    pub realtime_priority: Option<u8>,
    /// CPUs the simulator may run on, applied with `realtime_priority` (empty: any).
    pub cpu_affinity: Vec<usize>,
    pub drive: Vec<DriveConfig>,
}

/// `clock`: see [`rtobd::sim::clock`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ClockKind {
    /// The host's monotonic clock (a real drive's time).
    #[default]
    Wall,
    /// Exactly one period per SYNC received: a slow host changes nothing the master's
    /// estimators see.
    SyncLocked,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            interface: "vcan0".into(),
            step_us: 100,
            substep_us: 10.0,
            truth_service: "vcan-sim/truth".into(),
            clock: ClockKind::Wall,
            sync_period_us: None,
            free_run_after_ms: 500,
            realtime_priority: None,
            cpu_affinity: Vec::new(),
            drive: vec![
                DriveConfig {
                    name: "master".into(),
                    node_id: 1,
                    hand: Some(HandConfig::default()),
                    ..Default::default()
                },
                DriveConfig {
                    name: "slave".into(),
                    node_id: 2,
                    ..Default::default()
                },
            ],
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    #[default]
    Cia402,
    MitCubemars,
    MitDamiao,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct DriveConfig {
    pub name: String,
    pub protocol: Protocol,
    /// CANopen node id, or MIT motor id.
    pub node_id: u8,
    /// MIT: reply CAN id (default 0 for CubeMars, 0x10 + id for Damiao).
    pub reply_id: Option<u16>,
    /// CiA 402: SYNC/RPDO watchdog, ms (default: 3 communication cycles).
    pub watchdog_ms: Option<f64>,
    /// CiA 402: heartbeat producer before the host configures one, ms (0: none).
    pub heartbeat_ms: u16,
    /// MIT: command timeout, ms.
    pub command_timeout_ms: f64,
    /// True inertia relative to nominal, percent.
    pub inertia_variation_pct: f64,
    /// True torque constant relative to nominal, percent.
    pub torque_constant_variation_pct: f64,
    pub link_mass_kg: Option<f64>,
    pub link_com_m: Option<f64>,
    pub link_offset_rad: f64,
    pub quantise_encoder: bool,
    pub current_lag_ms: f64,
    pub initial_angle_rad: f64,
    pub seed: u64,
    /// CiA 402: a holding brake, engaged outside Operation enabled (default: fitted).
    /// MIT motors have none.
    pub holding_brake: Option<bool>,
    pub disturbance: DisturbanceConfig,
    pub wall: Option<WallConfig>,
    pub hand: Option<HandConfig>,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            name: String::new(),
            protocol: Protocol::Cia402,
            node_id: 1,
            reply_id: None,
            watchdog_ms: None,
            heartbeat_ms: 0,
            command_timeout_ms: 50.0,
            inertia_variation_pct: 10.0,
            torque_constant_variation_pct: -5.0,
            link_mass_kg: None,
            link_com_m: None,
            link_offset_rad: 0.0,
            quantise_encoder: true,
            current_lag_ms: 0.0,
            initial_angle_rad: 0.0,
            seed: 1,
            holding_brake: None,
            disturbance: DisturbanceConfig::default(),
            wall: None,
            hand: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    #[default]
    None,
    Periodic,
    Supporting,
    Opposing,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct DisturbanceConfig {
    pub kind: DisturbanceKind,
    pub amplitude_nm: f64,
    pub frequency_hz: f64,
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::None,
            amplitude_nm: 0.02,
            frequency_hz: 3.0,
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct WallConfig {
    pub angle_rad: f64,
    pub stiffness_nm_per_rad: f64,
    pub damping_nm_s_per_rad: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct HandConfig {
    pub amplitude_rad: f64,
    pub frequency_hz: f64,
    pub offset_rad: f64,
    pub stiffness_nm_per_rad: f64,
    pub damping_nm_s_per_rad: f64,
}

impl Default for HandConfig {
    fn default() -> Self {
        Self {
            amplitude_rad: 0.2,
            frequency_hz: 0.5,
            offset_rad: 0.0,
            stiffness_nm_per_rad: 20.0,
            damping_nm_s_per_rad: 0.5,
        }
    }
}

fn check(ok: bool, path: &str, msg: &str) -> anyhow::Result<()> {
    anyhow::ensure!(ok, "{path}: {msg}");
    Ok(())
}

impl SimConfig {
    pub fn from_toml(text: &str) -> anyhow::Result<Self> {
        toml::from_str(text).map_err(|e| anyhow::anyhow!("vcan-sim config: {e}"))
    }

    /// The clock the drives follow (validated by [`Self::build`]).
    pub fn clock_mode(&self) -> ClockMode {
        match self.clock {
            ClockKind::Wall => ClockMode::Wall,
            ClockKind::SyncLocked => ClockMode::SyncLocked {
                free_run_after_us: self.free_run_after_ms.saturating_mul(1000),
            },
        }
    }

    /// Validate and build the drives.
    pub fn build(&self) -> anyhow::Result<Vec<(String, Box<dyn SimDrive + Send>)>> {
        check(
            self.step_us >= 10 && self.step_us <= 10_000,
            "step-us",
            "must be within 10..=10000 us",
        )?;
        check(
            self.substep_us.is_finite() && (1.0..=200.0).contains(&self.substep_us),
            "substep-us",
            "must be within 1..=200 us",
        )?;
        check(
            !self.drive.is_empty(),
            "drive",
            "configure at least one [[drive]]",
        )?;
        check(
            self.realtime_priority.is_none_or(|p| (1..=99).contains(&p)),
            "realtime-priority",
            "must be within 1..=99",
        )?;
        if self.clock == ClockKind::SyncLocked {
            check(
                self.drive.iter().any(|d| d.protocol == Protocol::Cia402),
                "clock",
                "sync-locked needs a SYNC: configure a CiA 402 drive, or use clock = \"wall\"",
            )?;
            check(
                self.sync_period_us
                    .is_none_or(|p| (100..=100_000).contains(&p)),
                "sync-period-us",
                "must be within 100..=100000 us",
            )?;
            check(
                (10..=60_000).contains(&self.free_run_after_ms),
                "free-run-after-ms",
                "must be within 10..=60000 ms",
            )?;
        }
        let mut ids = std::collections::HashSet::new();
        let mut out = Vec::new();
        for (i, d) in self.drive.iter().enumerate() {
            let p = format!("drive[{i}]");
            check(
                (1..=127).contains(&d.node_id),
                &format!("{p}.node-id"),
                &format!("{} is outside 1..=127", d.node_id),
            )?;
            check(
                ids.insert(d.node_id),
                &format!("{p}.node-id"),
                &format!("{} is used twice on one bus", d.node_id),
            )?;
            for (name, v) in [
                ("inertia-variation-pct", d.inertia_variation_pct),
                (
                    "torque-constant-variation-pct",
                    d.torque_constant_variation_pct,
                ),
            ] {
                check(
                    v.is_finite() && v > -90.0 && v < 900.0,
                    &format!("{p}.{name}"),
                    "must be within -90..900 %",
                )?;
            }
            check(
                d.current_lag_ms.is_finite() && d.current_lag_ms >= 0.0,
                &format!("{p}.current-lag-ms"),
                "must be >= 0",
            )?;
            let mut joint = JointParams::paper_default();
            if let Some(m) = d.link_mass_kg {
                check(
                    m.is_finite() && m >= 0.0,
                    &format!("{p}.link-mass-kg"),
                    "must be >= 0",
                )?;
                joint.link.mass_shaft_kg = 0.0;
                joint.link.mass_load_kg = m;
            }
            if let Some(l) = d.link_com_m {
                check(
                    l.is_finite() && l >= 0.0,
                    &format!("{p}.link-com-m"),
                    "must be >= 0",
                )?;
                joint.link.com_distance_m = l;
            }
            joint.link.angle_offset_rad = d.link_offset_rad;
            let nominal_motor = joint.motor;
            let joint = joint.with_variation(ParameterVariation {
                delta_inertia_kg_m2: d.inertia_variation_pct / 100.0 * nominal_motor.inertia_kg_m2,
                delta_torque_constant_nm_per_a: d.torque_constant_variation_pct / 100.0
                    * nominal_motor.torque_constant_nm_per_a,
            });
            let mut plant = PlantConfig::new(joint);
            plant.quantise_encoder = d.quantise_encoder;
            plant.current_lag_s = d.current_lag_ms * 1e-3;
            plant.initial_theta_rad = d.initial_angle_rad;
            plant.seed = d.seed;
            plant.max_substep_s = self.substep_us * 1e-6;
            let environment = Environment {
                disturbance: match d.disturbance.kind {
                    DisturbanceKind::None => Disturbance::None,
                    DisturbanceKind::Periodic => Disturbance::Periodic {
                        amplitude_nm: d.disturbance.amplitude_nm,
                        frequency_hz: d.disturbance.frequency_hz,
                        phase_rad: 0.0,
                    },
                    DisturbanceKind::Supporting => Disturbance::Supporting {
                        magnitude_nm: d.disturbance.amplitude_nm,
                        sign_smoothing_rad_s: 0.5,
                    },
                    DisturbanceKind::Opposing => Disturbance::Opposing {
                        magnitude_nm: d.disturbance.amplitude_nm,
                        sign_smoothing_rad_s: 0.5,
                    },
                },
                wall: d.wall.map(|w| Wall {
                    angle_rad: w.angle_rad,
                    stiffness_nm_per_rad: w.stiffness_nm_per_rad,
                    damping_nm_s_per_rad: w.damping_nm_s_per_rad,
                }),
                hand: d.hand.map(|h| Hand {
                    amplitude_rad: h.amplitude_rad,
                    frequency_hz: h.frequency_hz,
                    offset_rad: h.offset_rad,
                    stiffness_nm_per_rad: h.stiffness_nm_per_rad,
                    damping_nm_s_per_rad: h.damping_nm_s_per_rad,
                }),
            };
            let nominal = NominalParams::paper_default();
            let drive: Box<dyn SimDrive + Send> = match d.protocol {
                Protocol::Cia402 => {
                    let node = NodeId::new(d.node_id)
                        .map_err(|e| anyhow::anyhow!("{p}.node-id: {e:?}"))?;
                    let mut c = SimCia402Config::new(node, plant);
                    c.environment = environment;
                    c.nominal = nominal;
                    c.producer_heartbeat_ms = d.heartbeat_ms;
                    c.watchdog_timeout_us = d.watchdog_ms.map(|ms| (ms * 1000.0) as u64);
                    c.holding_brake = d.holding_brake.unwrap_or(true);
                    Box::new(SimCia402Drive::new(c).map_err(|e| anyhow::anyhow!("{p}: {e:?}"))?)
                }
                Protocol::MitCubemars | Protocol::MitDamiao => {
                    check(
                        d.holding_brake != Some(true),
                        &format!("{p}.holding-brake"),
                        "the simulated MIT motors have no brake",
                    )?;
                    let (flavor, limits, default_reply) = if d.protocol == Protocol::MitCubemars {
                        (MitFlavor::CubeMars, MitLimits::AK80_9, 0)
                    } else {
                        (
                            MitFlavor::Damiao,
                            MitLimits::DM_J4310,
                            0x10 + u16::from(d.node_id),
                        )
                    };
                    let mut c = SimMitConfig::new(
                        flavor,
                        d.node_id,
                        d.reply_id.unwrap_or(default_reply),
                        limits,
                        plant,
                    );
                    c.environment = environment;
                    c.nominal = nominal;
                    c.command_timeout_us = (d.command_timeout_ms * 1000.0) as u64;
                    Box::new(SimMitDrive::new(c).map_err(|e| anyhow::anyhow!("{p}: {e:?}"))?)
                }
            };
            let name = if d.name.is_empty() {
                format!("drive{}", d.node_id)
            } else {
                d.name.clone()
            };
            out.push((name, drive));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_build_two_cia402_drives() {
        let c = SimConfig::default();
        assert_eq!(c.build().unwrap().len(), 2);
    }

    #[test]
    fn toml_with_mit_and_errors_name_the_field() {
        let c = SimConfig::from_toml(
            "interface = \"vcan1\"\n[[drive]]\nprotocol = \"mit-cubemars\"\nnode-id = 5\n[drive.disturbance]\nkind = \"opposing\"\namplitude-nm = 0.01\n",
        )
        .unwrap();
        assert_eq!(c.interface, "vcan1");
        assert_eq!(c.build().unwrap().len(), 1);
        let e = SimConfig::from_toml("[[drive]]\nnode-id = 0\n")
            .unwrap()
            .build()
            .err()
            .unwrap();
        assert_eq!(e.to_string(), "drive[0].node-id: 0 is outside 1..=127");
        let e = SimConfig::from_toml("[[drive]]\nnode-idd = 3\n").unwrap_err();
        assert!(e.to_string().contains("node-idd"), "{e}");
        let e = SimConfig::from_toml("[[drive]]\nnode-id = 3\n[[drive]]\nnode-id = 3\n")
            .unwrap()
            .build()
            .err()
            .unwrap();
        assert!(e.to_string().contains("used twice"), "{e}");
    }

    #[test]
    fn sync_locked_clock_needs_a_sync_producer_s_drive_and_sane_times() {
        let c = SimConfig::from_toml("clock = \"sync-locked\"\n[[drive]]\nnode-id = 3\n").unwrap();
        assert_eq!(c.build().unwrap().len(), 1);
        assert_eq!(
            c.clock_mode(),
            ClockMode::SyncLocked {
                free_run_after_us: 500_000
            }
        );
        let e = SimConfig::from_toml(
            "clock = \"sync-locked\"\n[[drive]]\nprotocol = \"mit-damiao\"\nnode-id = 3\n",
        )
        .unwrap()
        .build()
        .err()
        .unwrap();
        assert!(
            e.to_string().starts_with("clock: sync-locked needs a SYNC"),
            "{e}"
        );
        let e = SimConfig::from_toml(
            "clock = \"sync-locked\"\nsync-period-us = 5\n[[drive]]\nnode-id = 3\n",
        )
        .unwrap()
        .build()
        .err()
        .unwrap();
        assert_eq!(
            e.to_string(),
            "sync-period-us: must be within 100..=100000 us"
        );
        let e = SimConfig::from_toml(
            "[[drive]]\nprotocol = \"mit-cubemars\"\nnode-id = 3\nholding-brake = true\n",
        )
        .unwrap()
        .build()
        .err()
        .unwrap();
        assert_eq!(
            e.to_string(),
            "drive[0].holding-brake: the simulated MIT motors have no brake"
        );
    }

    #[test]
    fn substep_is_bounded() {
        let e = SimConfig::from_toml("substep-us = 500.0\n[[drive]]\nnode-id = 3\n")
            .unwrap()
            .build()
            .err()
            .unwrap();
        assert_eq!(e.to_string(), "substep-us: must be within 1..=200 us");
        let c = SimConfig::from_toml("substep-us = 100.0\n[[drive]]\nnode-id = 3\n").unwrap();
        assert_eq!(c.build().unwrap().len(), 1);
    }
}
