//! The one test rig: simulated CiA 402 drives brought up and wrapped in the daemon's
//! real-time [`Cycle`], on the in-process simulated bus or any other [`CanBus`] (vcan).
//! Compiled with the `testing` feature (the crate's own tests enable it).
//!
//! ```text
//! let mut rig = RigBuilder::cia402(&[1, 2]).pair().build_sim(NoTelemetry);
//! rig.cycle.enable_drives();
//! rig.run(500);
//! ```

use crate::bus::{BusSet, SimBus, SimBusMode};
use crate::control::BilateralGains;
use crate::drive::cia402::startup::{CstPdoMapping, CstStartupConfig, HostLossReaction};
use crate::drive::cia402::{Cia402CstDrive, NodeId};
use crate::drive::mit::{MitDrive, MitFlavor, MitLimits};
use crate::drive::{AnyDrive, DriveClock, FrameKind};
use crate::filter::Discretization;
use crate::model::{JointParams, NominalParams, ParameterVariation};
use crate::observer::ObserverConfig;
use crate::rt::bringup::bring_up_cia402;
use crate::rt::{
    exact_axis_spec, AxisLimits, Command, CommandRequest, Controller, Cycle, CycleConfig, Event,
    PairSpec, StopSpec, Telemetry,
};
use crate::sim::drive::{SimCia402Config, SimDrive, SimDriveConfig, SimMitConfig};
use crate::sim::{Environment, PlantConfig};
use crossbeam_channel::{bounded, Receiver, Sender};

/// Node id the rig's host produces its heartbeat under.
pub const HOST_NODE: u8 = 100;

/// The paper's joint with its parameter variation (+10 % J, -5 % K_t): what every rig
/// simulates unless told otherwise.
pub fn varied_joint() -> JointParams {
    JointParams::paper_default().with_variation(ParameterVariation::paper_default())
}

/// The observers at `period_s`: velocity 1000 Hz, DOB and RTOB 30 Hz, exact (ZOH).
pub fn observer(period_s: f64) -> ObserverConfig {
    ObserverConfig {
        period_s,
        velocity_cutoff_rad_s: 6283.0,
        dob_cutoff_rad_s: 188.5,
        rtob_cutoff_rad_s: 188.5,
        discretization: Discretization::ZeroOrderHold,
    }
}

/// Which simulated drives a rig has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigDrives {
    /// CiA 402 CST drives (SDO start-up, SYNC/PDO exchange).
    Cia402,
    /// Damiao DM-J4310 motors in MIT mode (reply id 0x10 + motor id).
    MitDamiao,
}

/// What to build: drives, their joint and environments, the loop's timing and limits.
#[derive(Debug, Clone)]
pub struct RigBuilder {
    pub drives: RigDrives,
    /// CANopen node ids or MIT motor ids.
    pub nodes: Vec<u8>,
    pub joint: JointParams,
    /// Per drive, in `nodes` order (missing entries: free motion).
    pub environments: Vec<Environment>,
    /// Per drive, the joint's initial motor angle, rad (missing entries: 0).
    pub initial_theta_rad: Vec<f64>,
    pub period_us: u64,
    /// Receive window, fraction of the period.
    pub receive_fraction: f64,
    pub limits: AxisLimits,
    /// The drives' consumer heartbeat time for the host and their RPDO deadline, ms.
    pub drive_watchdog_ms: u16,
    /// The host's timeout for the drives' heartbeats, ms.
    pub drive_heartbeat_timeout_ms: u64,
    pub drive_clock: DriveClock,
    /// Axes 0 and 1 as a bilateral pair (the paper's Table I gains).
    pub pair: bool,
    /// SDO timeout of the bring-up, ns.
    pub sdo_timeout_ns: u64,
    pub overrun_storm: u32,
    /// The simulated CiA 402 drives' boot time (power-on or reset to boot-up), us.
    pub boot_time_us: u64,
    /// How long the bring-up waits for a boot-up message, ms.
    pub boot_timeout_ms: u32,
    /// The simulated CiA 402 drives have holding brakes (engaged outside Operation
    /// Enabled).
    pub holding_brake: bool,
    /// The simulated CiA 402 drives' SYNC watchdog, ms; `None`: three communication
    /// cycle periods (the drives' default).
    pub sync_watchdog_ms: Option<u32>,
    /// CiA 402: the PDOs the start-up plan installs and the codecs decode.
    pub pdo_mapping: CstPdoMapping,
    /// The clutch pedal's frame and bit, if any.
    pub clutch_pedal: Option<crate::control::PedalInput>,
    /// MIT: the format of the axes' frames (classic, or CAN FD with or without BRS).
    pub frame_kind: FrameKind,
}

impl RigBuilder {
    /// CiA 402 drives with these node ids, 1 kHz, generous limits.
    pub fn cia402(nodes: &[u8]) -> Self {
        Self {
            drives: RigDrives::Cia402,
            nodes: nodes.to_vec(),
            joint: varied_joint(),
            environments: Vec::new(),
            initial_theta_rad: Vec::new(),
            period_us: 1000,
            receive_fraction: 0.5,
            limits: AxisLimits {
                current_limit_a: 5.0,
                torque_limit_nm: 1.2,
                position_min_rad: -1e4,
                position_max_rad: 1e4,
                velocity_max_rad_s: 1e4,
                max_position_jump_rad: 10.0,
                feedback_missing_cycles: 3,
            },
            drive_watchdog_ms: 200,
            drive_heartbeat_timeout_ms: 150,
            drive_clock: DriveClock::Wall,
            pair: false,
            sdo_timeout_ns: 50_000_000,
            boot_time_us: 0,
            boot_timeout_ms: 2000,
            holding_brake: false,
            sync_watchdog_ms: None,
            overrun_storm: 50,
            pdo_mapping: CstPdoMapping::Standard,
            clutch_pedal: None,
            frame_kind: FrameKind::Classic,
        }
    }

    /// Damiao MIT-mode motors with these ids, 1 kHz, otherwise as [`Self::cia402`].
    pub fn mit_damiao(ids: &[u8]) -> Self {
        Self {
            drives: RigDrives::MitDamiao,
            ..Self::cia402(ids)
        }
    }

    /// Axes 0 and 1 as a bilateral pair.
    pub fn pair(mut self) -> Self {
        self.pair = true;
        self
    }

    /// The environment of drive `i` (hand, wall, disturbance).
    pub fn environment(mut self, i: usize, env: Environment) -> Self {
        if self.environments.len() <= i {
            self.environments.resize(i + 1, Environment::default());
        }
        self.environments[i] = env;
        self
    }

    /// The start-up plan of `node` as the rig configures it.
    pub fn startup(&self, node: u8) -> CstStartupConfig {
        CstStartupConfig {
            node: NodeId::new(node).expect("rig node ids are 1..=127"),
            producer_heartbeat_ms: 50,
            host_node: NodeId::new(HOST_NODE).expect("constant"),
            host_heartbeat_timeout_ms: self.drive_watchdog_ms,
            host_loss_reaction: HostLossReaction::FaultSignal,
            cycle_period_us: self.period_us as u32,
            rpdo_timeout_ms: self.drive_watchdog_ms,
            disable_unused_pdos: true,
            boot_timeout_ms: self.boot_timeout_ms,
            pdo_mapping: self.pdo_mapping,
        }
    }

    /// The simulated drives, one per node.
    pub fn sim_drives(&self) -> Vec<Box<dyn SimDrive + Send>> {
        self.nodes
            .iter()
            .enumerate()
            .map(|(i, &node)| {
                let mut plant = PlantConfig::new(self.joint);
                plant.initial_theta_rad = self.initial_theta_rad.get(i).copied().unwrap_or(0.0);
                let environment = self.environments.get(i).copied().unwrap_or_default();
                let nominal = NominalParams::paper_default();
                let config = match self.drives {
                    RigDrives::Cia402 => {
                        let mut c = SimCia402Config::new(
                            NodeId::new(node).expect("rig node ids are 1..=127"),
                            plant,
                        );
                        (c.nominal, c.environment) = (nominal, environment);
                        c.boot_time_us = self.boot_time_us;
                        c.holding_brake = self.holding_brake;
                        c.watchdog_timeout_us =
                            self.sync_watchdog_ms.map(|ms| u64::from(ms) * 1000);
                        SimDriveConfig::Cia402(c)
                    }
                    RigDrives::MitDamiao => {
                        let mut c = SimMitConfig::new(
                            MitFlavor::Damiao,
                            node,
                            0x10 + u16::from(node),
                            MitLimits::DM_J4310,
                            plant,
                        );
                        (c.nominal, c.environment) = (nominal, environment);
                        SimDriveConfig::Mit(c)
                    }
                };
                config.build().expect("valid simulated drive")
            })
            .collect()
    }

    /// The drives brought up on `bus` (SDO start-up plan, NMT start), then the cycle
    /// around them, drives not yet enabled.
    pub fn build<B: BusSet, T: Telemetry>(&self, mut bus: B, telemetry: T) -> Rig<B, T> {
        if self.drives == RigDrives::Cia402 {
            for &node in &self.nodes {
                let mut result = Ok(());
                bus.with_bus(0, &mut |b| {
                    result = bring_up_cia402(b, &self.startup(node), self.sdo_timeout_ns)
                });
                result.unwrap_or_else(|e| panic!("node {node} refused the start-up plan: {e}"));
            }
        }
        let period_s = self.period_us as f64 * 1e-6;
        let spec = exact_axis_spec(&self.joint, observer(period_s));
        let specs = vec![spec; self.nodes.len()];
        let pairs: Vec<PairSpec> = if self.pair {
            vec![PairSpec {
                master: 0,
                slave: 1,
                gains: BilateralGains::paper_table1(spec.nominal.inertia_kg_m2),
                align_rate_rad_s: 20.0,
                hand_off: None,
            }]
        } else {
            Vec::new()
        };
        let stop = StopSpec {
            damping_nm_s_per_rad: 1e-3,
            stop_cycles: 50,
        };
        let controller = Controller::new(&specs, &pairs, stop, 50);
        let incr = f64::from(self.joint.encoder_pulses_per_rev) / std::f64::consts::TAU;
        let rated_mnm = (self.joint.rated_torque_motor_nm() * 1000.0).round() as u32;
        let drives = self
            .nodes
            .iter()
            .map(|&node| {
                let drive = match self.drives {
                    RigDrives::Cia402 => AnyDrive::Cia402(
                        Cia402CstDrive::new(
                            NodeId::new(node).expect("rig node ids are 1..=127"),
                            incr,
                            rated_mnm,
                            0.6,
                        )
                        .expect("valid drive codec")
                        .with_pdo_mapping(self.pdo_mapping),
                    ),
                    RigDrives::MitDamiao => AnyDrive::Mit(
                        MitDrive::new(
                            MitFlavor::Damiao,
                            node,
                            0x10 + u16::from(node),
                            MitLimits::DM_J4310,
                            0.6,
                        )
                        .expect("valid drive codec")
                        .with_frame_kind(self.frame_kind),
                    ),
                };
                (drive, self.limits)
            })
            .collect();
        let period_ns = self.period_us * 1000;
        let config = CycleConfig {
            period_ns,
            receive_window_ns: (period_ns as f64 * self.receive_fraction) as u64,
            host_node: HOST_NODE,
            host_heartbeat_period_ns: 50_000_000,
            drive_heartbeat_timeout_ns: self.drive_heartbeat_timeout_ms * 1_000_000,
            status_every: 100,
            overrun_storm: self.overrun_storm,
            drive_clock: self.drive_clock,
            clutch_pedal: self.clutch_pedal,
        };
        let (commands, command_rx) = bounded(16);
        let (event_tx, events) = bounded(100_000);
        let cycle = Cycle::new(
            bus, telemetry, config, drives, controller, command_rx, event_tx,
        );
        Rig {
            cycle,
            commands,
            events,
        }
    }

    /// [`Self::build`] on the in-process simulated bus in lockstep.
    pub fn build_sim<T: Telemetry>(&self, telemetry: T) -> Rig<SimBus, T> {
        self.build(
            SimBus::new(SimBusMode::Lockstep, self.sim_drives()),
            telemetry,
        )
    }
}

/// A cycle with its command sender and event receiver.
pub struct Rig<B: BusSet, T: Telemetry> {
    pub cycle: Cycle<B, T>,
    pub commands: Sender<CommandRequest>,
    pub events: Receiver<Event>,
}

/// The commands that move axis `axis` at `omega_rad_s` in identify mode, in order.
pub fn identify_commands(axis: usize, omega_rad_s: f64) -> [Command; 2] {
    [
        Command::SetMode(crate::rt::Mode::Identify),
        Command::IdentifyVelocity {
            axis,
            omega_rad_s: Some(omega_rad_s),
        },
    ]
}

impl<B: BusSet, T: Telemetry> Rig<B, T> {
    /// Run `cycles` cycles.
    pub fn run(&mut self, cycles: usize) {
        for _ in 0..cycles {
            self.cycle.run_once();
        }
    }

    /// The events so far.
    pub fn events(&self) -> Vec<Event> {
        self.events.try_iter().collect()
    }

    /// Send a command to the loop (taken at the next cycle).
    pub fn send(&self, c: Command) {
        self.commands
            .send(c.into())
            .expect("the rig's cycle is alive");
    }

    /// Identify mode, axis `axis` at `omega_rad_s` (taken at the next cycle).
    pub fn identify(&self, axis: usize, omega_rad_s: f64) {
        for c in identify_commands(axis, omega_rad_s) {
            self.send(c);
        }
    }
}

/// The daemon (or any program of ours) as a child process, its stderr collected line by
/// line: the harness of the process tests and the vcan suite. Killed when dropped.
pub struct ChildProcess {
    pub child: std::process::Child,
    /// The control socket the daemon serves (for [`Self::ctl`]).
    pub socket: String,
    log: std::sync::mpsc::Receiver<String>,
    lines: Vec<String>,
}

impl ChildProcess {
    /// Start `cmd` (stderr piped, stdout discarded) whose control socket is `socket`.
    pub fn spawn(mut cmd: std::process::Command, socket: String) -> Self {
        use std::io::BufRead;
        let mut child = cmd
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
        let (tx, log) = std::sync::mpsc::channel();
        let stderr = child.stderr.take().expect("stderr is piped");
        std::thread::spawn(move || {
            std::io::BufReader::new(stderr)
                .lines()
                .map_while(Result::ok)
                .for_each(|l| drop(tx.send(l)))
        });
        Self {
            child,
            socket,
            log,
            lines: Vec::new(),
        }
    }

    /// Wait (bounded) for a log line containing `needle`; the line. Panics with the log
    /// so far when it does not come.
    pub fn wait_for(&mut self, needle: &str, timeout: std::time::Duration) -> String {
        let end = std::time::Instant::now() + timeout;
        loop {
            if let Some(l) = self.lines.iter().find(|l| l.contains(needle)) {
                return l.clone();
            }
            let left = end.saturating_duration_since(std::time::Instant::now());
            match self.log.recv_timeout(left) {
                Ok(l) => self.lines.push(l),
                Err(_) => panic!(
                    "no `{needle}` in the log within {timeout:?}:\n{}",
                    self.lines.join("\n")
                ),
            }
        }
    }

    /// The whole log so far.
    pub fn drain(&mut self) -> String {
        while let Ok(l) = self.log.try_recv() {
            self.lines.push(l);
        }
        self.lines.join("\n")
    }

    /// `rtobctl --socket SOCKET <request>` with the binary `rtobctl`: success and the
    /// text it printed (stdout, then stderr).
    pub fn ctl(&self, rtobctl: &std::path::Path, request: &str) -> (bool, String) {
        let out = std::process::Command::new(rtobctl)
            .arg("--socket")
            .arg(&self.socket)
            .args(request.split_whitespace())
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", rtobctl.display()));
        let text = String::from_utf8_lossy(&out.stdout).to_string()
            + &String::from_utf8_lossy(&out.stderr);
        (out.status.success(), text)
    }

    /// Send a signal (SIGTERM, SIGKILL, ...).
    pub fn signal(&self, sig: libc::c_int) {
        // SAFETY: signalling our own child.
        unsafe { libc::kill(self.child.id() as i32, sig) };
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `rtob-log` as a reader process of the shared-memory services `PREFIX/estimate` and
/// `PREFIX/status`: the reader the process tests count samples and drops with.
pub struct LoggerProcess(ChildProcess);

/// What an `rtob-log` run reported in its closing line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoggerSummary {
    /// Estimate samples received.
    pub samples: u64,
    /// Cycles missing between received samples (by the cycle counter).
    pub drops: u64,
    /// Its whole log.
    pub log: String,
}

impl LoggerProcess {
    /// Start `rtob_log` (the binary) for `duration_s` seconds, as a monitor (no files), on
    /// the daemon with control socket `socket` and services `PREFIX/estimate` and
    /// `PREFIX/status`.
    pub fn spawn(
        rtob_log: &std::path::Path,
        socket: &std::path::Path,
        prefix: &str,
        duration_s: f64,
    ) -> Self {
        Self::start(rtob_log, socket, prefix, None, duration_s)
    }

    /// Start `rtob_log` as a monitor that stops after `samples` estimate samples, or after
    /// `timeout_s` seconds if they do not all come (then it reports fewer).
    pub fn spawn_samples(
        rtob_log: &std::path::Path,
        socket: &std::path::Path,
        prefix: &str,
        samples: u64,
        timeout_s: f64,
    ) -> Self {
        Self::start(rtob_log, socket, prefix, Some(samples), timeout_s)
    }

    fn start(
        rtob_log: &std::path::Path,
        socket: &std::path::Path,
        prefix: &str,
        samples: Option<u64>,
        duration_s: f64,
    ) -> Self {
        let mut cmd = std::process::Command::new(rtob_log);
        cmd.args(["--duration", &duration_s.to_string()])
            .arg("--socket")
            .arg(socket)
            .args(["--service", &format!("{prefix}/estimate")])
            .args(["--status-service", &format!("{prefix}/status")]);
        if let Some(n) = samples {
            cmd.args(["--samples", &n.to_string()]);
        }
        Self(ChildProcess::spawn(cmd, String::new()))
    }

    /// Waits (up to 60 s: a loaded host starts processes slowly) until it is subscribed:
    /// `rtob-log` prints "listening on" after it created its estimate and status
    /// subscribers, and a registered subscriber gets every sample published from then on
    /// (history 0). Panics with its log if the line does not come.
    pub fn wait_ready(&mut self) {
        self.0
            .wait_for("rtob-log: listening on", std::time::Duration::from_secs(60));
    }

    /// The drops its latest once-a-second live line reports (0 before the first one),
    /// without waiting. Drops show once it has received a sample after a gap in the cycle
    /// counter: what it lost in that gap is lost by then, and its summary counts it.
    pub fn reported_drops(&mut self) -> u64 {
        self.0
            .drain()
            .lines()
            .filter(|l| l.contains("samples/s"))
            .filter_map(|l| {
                l.split("| drops ")
                    .nth(1)?
                    .split_whitespace()
                    .next()?
                    .parse()
                    .ok()
            })
            .max()
            .unwrap_or(0)
    }

    /// Asks it to stop (SIGTERM: it ends its run as after `--duration`, with its summary).
    pub fn stop(&self) {
        self.0.signal(libc::SIGTERM);
    }

    /// The process id (to stop and continue it).
    pub fn pid(&self) -> i32 {
        self.0.child.id() as i32
    }

    /// Waits for it to end; its summary. Panics with its log if it failed or printed none.
    pub fn finish(mut self) -> LoggerSummary {
        let status = self.0.child.wait().expect("wait for rtob-log");
        // The stderr reader thread ends with the pipe; wait for the closing line.
        let last = self
            .0
            .wait_for("estimate samples (", std::time::Duration::from_secs(10));
        let log = self.0.drain();
        assert!(status.success(), "rtob-log failed ({status}):\n{log}");
        let number_after = |key: &str| -> u64 {
            last.split(key)
                .nth(1)
                .and_then(|r| r.trim_start().split(|c: char| !c.is_ascii_digit()).next())
                .and_then(|n| n.parse().ok())
                .unwrap_or_else(|| panic!("no number after `{key}` in {last:?}"))
        };
        LoggerSummary {
            samples: number_after("rtob-log:"),
            drops: number_after("drops"),
            log,
        }
    }
}

/// A shared-memory directory of its own for one test or benchmark,
/// `/dev/shm/rtobd-tPID-N/iceoryx2`: the `iceoryx2` directory beside a control socket
/// ([`socket`](Self::socket)) that no daemon serves, on a RAM file system as the daemon's
/// should be, private (0700). Removed, with everything in it, on drop.
pub struct TestIpcDir {
    root: std::path::PathBuf,
    ipc: crate::ipc::IpcDir,
}

impl TestIpcDir {
    pub fn new() -> Self {
        use std::os::unix::fs::DirBuilderExt;
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let root = std::path::PathBuf::from(format!("/dev/shm/rtobd-t{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let ipc = crate::ipc::IpcDir::beside_socket(&root.join("control.sock"));
        std::fs::DirBuilder::new()
            .mode(0o700)
            .recursive(true)
            .create(ipc.path())
            .expect("a test's shared-memory directory");
        Self { root, ipc }
    }

    /// The control socket this directory sits beside: what `rtob-log --socket` takes.
    pub fn socket(&self) -> std::path::PathBuf {
        self.root.join("control.sock")
    }
}

impl Default for TestIpcDir {
    fn default() -> Self {
        Self::new()
    }
}

impl std::ops::Deref for TestIpcDir {
    type Target = crate::ipc::IpcDir;
    fn deref(&self) -> &Self::Target {
        &self.ipc
    }
}

impl Drop for TestIpcDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

/// The daemon's own telemetry sink for `axes` axes (and no arms), publishing to the shared-memory
/// services `PREFIX/estimate` and `PREFIX/status` (with their event services) under `ipc`
/// from its publisher thread, as the daemon does; the thread ends when the sink is dropped.
pub fn shm_telemetry(
    ipc: &crate::ipc::IpcDir,
    prefix: &str,
    axes: usize,
    loop_rate_hz: u32,
) -> (
    crate::daemon::telemetry::DaemonTelemetry,
    std::thread::JoinHandle<()>,
    std::sync::Arc<crate::daemon::telemetry::TelemetryCounters>,
) {
    use crate::daemon::telemetry::{TelemetryCounters, TelemetrySetup};
    // Status snapshots for the daemon's main thread: none here, so each is counted as
    // dropped (without allocating), as when the main thread falls behind.
    let (status_tx, _) = bounded(16);
    let counters = std::sync::Arc::new(TelemetryCounters::default());
    let setup = TelemetrySetup {
        ipc_dir: ipc.clone(),
        group_id: None,
        estimate_service: format!("{prefix}/estimate"),
        status_service: format!("{prefix}/status"),
        loop_rate_hz,
        axis_count: axes,
        arm_count: 0,
        bus_load_pct: 0.0,
    };
    let (telemetry, publisher) = setup
        .start(status_tx, counters.clone())
        .expect("shared-memory services");
    (telemetry, publisher, counters)
}
