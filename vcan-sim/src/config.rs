//! vcan-sim configuration: the simulator's own keys (socket, tick, clock, scheduling,
//! ground truth) in its TOML file or on the command line; the drives and joints come from
//! an rtobd configuration (`robot`), one simulated drive per `[[axis]]`, built from the
//! axis's protocol, ids, scaling and `[axis.sim]` exactly as the daemon's in-process
//! simulated bus builds them (`rtobd::daemon::setup::simulated_axes`).

use rtobd::config::{BusKind, Config};
use rtobd::drive::ProtocolKind;
use rtobd::sim::drive::SimDrive;
use rtobd::sim::{ClockMode, SimArm};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The robot simulated when the file names none: the shipped simulation configuration
/// (two CiA 402 axes, nodes 1 and 2, an operator's hand on the master).
const SHIPPED_SIMULATION: &str = include_str!("../../config/sim.toml");

/// `truth-dir` when unset: on a RAM file system, writable by any user.
pub const DEFAULT_TRUTH_DIR: &str = "/dev/shm/vcan-sim/iceoryx2";

#[derive(Debug, Clone, Deserialize)]
#[serde(default, rename_all = "kebab-case", deny_unknown_fields)]
pub struct SimConfig {
    /// The rtobd configuration whose axes are simulated (relative to this file's
    /// directory); unset: the shipped simulation configuration.
    pub robot: Option<PathBuf>,
    /// SocketCAN interface of a one-bus robot; unset: the robot's `bus.interface` when
    /// its bus is SocketCAN, else vcan0. A robot with several buses is simulated on its
    /// own interfaces (SocketCAN), or on vcan0, vcan1, ... (simulated buses).
    pub interface: Option<String>,
    /// Physics / timer tick, us.
    pub step_us: u64,
    /// Largest RK4 integration substep of every plant, us; unset: each axis's own
    /// `[axis.sim] substep-us` (a slow host, e.g. an emulated VM, that cannot simulate
    /// in real time needs coarser steps).
    pub substep_us: Option<f64>,
    /// iceoryx2 service for ground truth; empty disables it.
    pub truth_service: String,
    /// The shared-memory directory the truth service lives in (created 0700 if missing,
    /// with its parent): readers open the same one (`rtobd::ipc::IpcDir::at`).
    pub truth_dir: PathBuf,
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
            robot: None,
            interface: None,
            step_us: 100,
            substep_us: None,
            truth_service: "vcan-sim/truth".into(),
            truth_dir: PathBuf::from(DEFAULT_TRUTH_DIR),
            clock: ClockKind::Wall,
            sync_period_us: None,
            free_run_after_ms: 500,
            realtime_priority: None,
            cpu_affinity: Vec::new(),
        }
    }
}

/// What names a simulated drive.
pub struct DriveName {
    /// The axis's name.
    pub name: String,
    /// CANopen node id or MIT motor id.
    pub node_id: u8,
}

/// One simulated bus: the interface and whether it is CAN FD (the robot's `fd`: open a
/// CAN FD socket, so that the simulated Damiao motors receive the master's FD frames and
/// answer them in FD).
pub struct SimInterface {
    pub interface: String,
    pub fd: bool,
}

/// What [`SimConfig::build`] produces.
pub struct Simulation {
    /// The robot's buses, in its order.
    pub buses: Vec<SimInterface>,
    /// The bus of each drive.
    pub drive_bus: Vec<usize>,
    /// The bus whose SYNC advances a sync-locked clock (the lowest-numbered one with a
    /// CiA 402 axis, whose SYNC the master sends first: it sends one SYNC per such bus
    /// per cycle, and one of them is the period).
    pub sync_bus: Option<usize>,
    /// One per axis, in the robot's order; `names[i]` names `drives[i]`.
    pub drives: Vec<Box<dyn SimDrive + Send>>,
    pub names: Vec<DriveName>,
    /// The robot's `[[arm]]`s over those drives (synced before the drives see a new time).
    pub arms: Vec<SimArm>,
}

fn check(ok: bool, path: &str, msg: &str) -> anyhow::Result<()> {
    anyhow::ensure!(ok, "{path}: {msg}");
    Ok(())
}

impl SimConfig {
    /// Parse the simulator's file; a relative `robot` is taken relative to `base`.
    pub fn from_toml(text: &str, base: &Path) -> anyhow::Result<Self> {
        let mut c: Self =
            toml::from_str(text).map_err(|e| anyhow::anyhow!("vcan-sim config: {e}"))?;
        if let Some(robot) = c.robot.as_mut() {
            if robot.is_relative() {
                *robot = base.join(&*robot);
            }
        }
        Ok(c)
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

    /// The robot's configuration, validated as the daemon validates it.
    pub fn robot(&self) -> anyhow::Result<Config> {
        match &self.robot {
            Some(path) => Config::load(path).map_err(|e| anyhow::anyhow!("robot: {e}")),
            None => Config::from_toml_str(SHIPPED_SIMULATION)
                .map_err(|e| anyhow::anyhow!("the shipped simulation configuration: {e}")),
        }
    }

    /// Validate the simulator's keys and build one drive per axis of the robot.
    pub fn build(&self) -> anyhow::Result<Simulation> {
        check(
            self.step_us >= 10 && self.step_us <= 10_000,
            "step-us",
            "must be within 10..=10000 us",
        )?;
        check(
            self.substep_us
                .is_none_or(|s| s.is_finite() && (1.0..=1000.0).contains(&s)),
            "substep-us",
            "must be within 1..=1000 us",
        )?;
        check(
            self.realtime_priority.is_none_or(|p| (1..=99).contains(&p)),
            "realtime-priority",
            "must be within 1..=99",
        )?;
        let robot = self.robot()?;
        if self.clock == ClockKind::SyncLocked {
            check(
                robot
                    .axes
                    .iter()
                    .any(|a| a.protocol == ProtocolKind::Cia402Cst),
                "clock",
                "sync-locked needs a SYNC: the robot needs a CiA 402 axis, or use clock = \"wall\"",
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
        let configs = rtobd::daemon::setup::simulated_axes(&robot)?;
        let mut drives = Vec::with_capacity(configs.len());
        let mut names = Vec::with_capacity(configs.len());
        for (mut config, axis) in configs.into_iter().zip(&robot.axes) {
            if let Some(s) = self.substep_us {
                config.plant_mut().max_substep_s = s / 1e6;
            }
            names.push(DriveName {
                name: axis.name.clone(),
                node_id: config.node_id(),
            });
            drives.push(
                config
                    .build()
                    .map_err(|e| anyhow::anyhow!("axis `{}` simulation: {e}", axis.name))?,
            );
        }
        let arms = rtobd::daemon::setup::simulated_arms(&robot, &mut drives)?;
        let several = robot.bus.interfaces.len() > 1;
        check(
            !several || self.interface.is_none(),
            "interface",
            "the robot has several buses, each simulated on its own interface: give them in \
             the robot's [[bus]] entries (kind = \"socketcan\"), not here",
        )?;
        let buses = robot
            .bus
            .interfaces
            .iter()
            .enumerate()
            .map(|(k, b)| SimInterface {
                interface: match (&self.interface, robot.bus.kind) {
                    (Some(i), _) => i.clone(),
                    (None, BusKind::Socketcan) => b.interface.clone(),
                    (None, _) => format!("vcan{k}"),
                },
                fd: b.fd,
            })
            .collect();
        let sync_bus = robot
            .axes
            .iter()
            .filter(|a| a.protocol == ProtocolKind::Cia402Cst)
            .map(|a| a.bus)
            .min();
        Ok(Simulation {
            buses,
            drive_bus: robot.axes.iter().map(|a| a.bus).collect(),
            sync_bus,
            drives,
            names,
            arms,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtobd::sim::drive::SimDriveConfig;

    fn parse(text: &str) -> SimConfig {
        SimConfig::from_toml(text, Path::new("/nonexistent")).unwrap()
    }

    fn error(text: &str) -> String {
        parse(text).build().err().unwrap().to_string()
    }

    #[test]
    fn without_a_robot_the_shipped_simulation_is_simulated_on_vcan0() {
        let sim = SimConfig::default().build().unwrap();
        assert_eq!(sim.buses.len(), 1);
        assert_eq!(
            (sim.buses[0].interface.as_str(), sim.sync_bus),
            ("vcan0", Some(0))
        );
        let ids: Vec<(&str, u8)> = sim
            .names
            .iter()
            .map(|d| (d.name.as_str(), d.node_id))
            .collect();
        assert_eq!(ids, [("master", 1), ("slave", 2)]);
    }

    /// The drives are the daemon's own: the same axis gives vcan-sim and the in-process
    /// simulated bus the same joint, environment and drive settings, whatever the
    /// simulator's integration step.
    #[test]
    fn drives_are_built_from_the_robot_s_axes_as_the_daemon_builds_them() {
        let robot = Config::from_toml_str(SHIPPED_SIMULATION).unwrap();
        let master = robot.axis("master").unwrap();
        let SimDriveConfig::Cia402(c) = master.sim_drive_config().unwrap() else {
            panic!("the shipped master is CiA 402");
        };
        assert_eq!(c.node.get(), 1);
        assert!(c.environment.hand.is_some(), "the master has the hand");
        assert!(c.holding_brake);
        assert_eq!(
            c.watchdog_timeout_us,
            Some(u64::from(robot.safety.drive_watchdog_ms) * 1000)
        );
        assert_eq!(c.plant.joint, master.joint_params());
        assert_eq!(c.rated_torque_mnm, master.rated_torque_motor_mnm());
    }

    #[test]
    fn a_robot_file_is_read_relative_to_the_simulator_s_file_and_errors_name_it() {
        let dir = std::env::temp_dir().join(format!("vcan-sim-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let robot = SHIPPED_SIMULATION
            .replace(
                "kind = \"sim\"",
                "kind = \"socketcan\"\ninterface = \"vcan3\"",
            )
            .replace("sim-mode = \"paced\"\n", "");
        std::fs::write(dir.join("robot.toml"), &robot).unwrap();
        let sim = SimConfig::from_toml("robot = \"robot.toml\"\n", &dir)
            .unwrap()
            .build()
            .unwrap();
        assert_eq!(sim.buses[0].interface, "vcan3", "the robot's interface");
        assert!(!sim.buses[0].fd, "the robot's bus.fd");
        assert_eq!(sim.drives.len(), 2);
        let sim = SimConfig::from_toml("robot = \"robot.toml\"\ninterface = \"vcan1\"\n", &dir)
            .unwrap()
            .build()
            .unwrap();
        assert_eq!(
            sim.buses[0].interface, "vcan1",
            "the simulator's own key wins"
        );
        std::fs::write(
            dir.join("bad.toml"),
            robot.replace("node-id = 2", "node-id = 200"),
        )
        .unwrap();
        let e = SimConfig::from_toml("robot = \"bad.toml\"\n", &dir)
            .unwrap()
            .build()
            .err()
            .unwrap()
            .to_string();
        assert!(e.starts_with("robot: "), "{e}");
        assert!(e.contains("bad.toml") && e.contains("node-id"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
        let e = SimConfig::from_toml("robot = \"missing.toml\"\n", Path::new("/nonexistent"))
            .unwrap()
            .build()
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/nonexistent/missing.toml"), "{e}");
    }

    #[test]
    fn a_sync_locked_clock_needs_a_cia402_axis_to_send_sync() {
        let dir = std::env::temp_dir().join(format!("vcan-sim-mit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mit = SHIPPED_SIMULATION.replace("protocol = \"cia402\"", "protocol = \"mit-damiao\"");
        std::fs::write(dir.join("mit.toml"), mit).unwrap();
        let sim = |keys: &str| {
            SimConfig::from_toml(&format!("robot = \"mit.toml\"\n{keys}"), &dir)
                .unwrap()
                .build()
        };
        let e = sim("clock = \"sync-locked\"\n").err().unwrap().to_string();
        assert!(e.starts_with("clock: sync-locked needs a SYNC"), "{e}");
        let drives = sim("").unwrap().drives;
        assert_eq!(drives.len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// An `[[arm]]` robot: its joints' drives are coupled through one simulated arm, as
    /// on the daemon's in-process simulated bus (`rtobd::daemon::setup::simulated_arms`).
    #[test]
    fn an_arm_robot_simulates_the_coupled_arm() {
        let robot = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/master-3dof.toml");
        let sim = SimConfig::from_toml(&format!("robot = {robot:?}\n"), Path::new("."))
            .unwrap()
            .build()
            .unwrap();
        assert_eq!(
            sim.buses[0].interface, "vcan0",
            "a sim robot: the default interface"
        );
        assert_eq!((sim.drives.len(), sim.arms.len()), (3, 1));
        assert!(sim
            .drives
            .iter()
            .all(|d| d.sim_plant().is_some_and(|p| p.is_coupled())));
        assert_eq!(sim.arms[0].plant().config().model.joint_count(), 3);
    }

    #[test]
    fn the_simulator_s_own_keys_are_checked() {
        let e = SimConfig::from_toml("node-id = 3\n", Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("node-id"), "{e}");
        assert_eq!(
            error("substep-us = 5000.0\n"),
            "substep-us: must be within 1..=1000 us"
        );
        assert_eq!(
            parse("substep-us = 100.0\n").build().unwrap().drives.len(),
            2
        );
        assert_eq!(
            error("clock = \"sync-locked\"\nsync-period-us = 5\n"),
            "sync-period-us: must be within 100..=100000 us"
        );
        let c = parse("clock = \"sync-locked\"\n");
        assert_eq!(c.build().unwrap().drives.len(), 2);
        assert_eq!(
            c.clock_mode(),
            ClockMode::SyncLocked {
                free_run_after_us: 500_000
            }
        );
    }

    /// A robot on several buses: each simulated on its own interface, every drive on its
    /// axis's bus, SYNC counted on the first bus with a CiA 402 axis.
    #[test]
    fn a_console_is_simulated_on_its_four_buses() {
        let dir = std::env::temp_dir().join(format!("vcan-sim-console-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let console = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/console.toml"),
        )
        .unwrap();
        std::fs::write(dir.join("console.toml"), &console).unwrap();
        let sim = SimConfig::from_toml("robot = \"console.toml\"\n", &dir)
            .unwrap()
            .build()
            .unwrap();
        let buses: Vec<(&str, bool)> = sim
            .buses
            .iter()
            .map(|b| (b.interface.as_str(), b.fd))
            .collect();
        assert_eq!(
            buses,
            [
                ("vcan0", false),
                ("vcan1", true),
                ("vcan2", true),
                ("vcan3", true)
            ]
        );
        assert_eq!(sim.drives.len(), 28);
        assert_eq!(sim.sync_bus, Some(0), "the CiA 402 axes are on bus 0");
        assert_eq!(&sim.drive_bus[..8], &[1, 1, 1, 1, 1, 1, 1, 2]);
        let socketcan = console.replace(
            "kind = \"sim\"\nsim-mode = \"paced\"",
            "kind = \"socketcan\"",
        );
        std::fs::write(dir.join("hw.toml"), socketcan).unwrap();
        let sim = SimConfig::from_toml("robot = \"hw.toml\"\n", &dir)
            .unwrap()
            .build()
            .unwrap();
        assert_eq!(sim.buses[3].interface, "can3", "the robot's own interfaces");
        let e = SimConfig::from_toml("robot = \"hw.toml\"\ninterface = \"vcan0\"\n", &dir)
            .unwrap()
            .build()
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.starts_with("interface: the robot has several buses"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
