//! `rtobd [--config FILE]`: the real-time daemon's run.
//!
//! Lifecycle: configure (validate, open the bus, allocate) -> bring the drives up -> run
//! the cycle on a SCHED_FIFO thread -> safe stop on SIGINT/SIGTERM, `rtobctl`, a fault
//! or `--duration`. The main thread never touches the bus: it turns events into log
//! lines, serves the control socket and watches for signals.

use super::control::AxisCommandLimits;
use super::lifecycle::{bring_up, take_down, with_configured_bus, OnBus};
use super::notify::Notifier;
use super::server::{ControlServer, ServerSetup, SharedStatus};
use super::setup::{cycle_parts, CycleParts};
use super::telemetry::{start_telemetry, DropLog, StatusSnapshot, TelemetryCounters};
use crate::bus::BusSet;
use crate::config::{BusKind, Config};
use crate::drive::AxisStatus;
use crate::rt::sched::make_current_thread_realtime;
use crate::rt::Histogram;
use crate::rt::{describe_faults, Command, CommandRefusal, CommandRequest, EStopLine, Event};
use anyhow::Context as _;
use crossbeam_channel::{bounded, Receiver};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tracing::{error, info, warn};

/// Signals that stop the daemon safely (damping, then drives disabled, then exit 0).
pub const STOP_SIGNALS: [i32; 4] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
    signal_hook::consts::SIGQUIT,
];

/// Options of a daemon run.
pub struct RunOptions {
    pub config: Option<PathBuf>,
    pub duration_s: Option<f64>,
    /// Print a line of estimates twice a second.
    pub print: bool,
    /// Where to write the loop's latency histograms at the stop.
    pub latency_histogram: Option<PathBuf>,
}

pub fn run(opts: RunOptions) -> anyhow::Result<()> {
    let (cfg, path) = Config::lookup(opts.config.as_deref()).map_err(|e| anyhow::anyhow!("{e}"))?;
    info!(config = %path.display(), axes = cfg.axes.len(), pairs = cfg.pairs.len(), rate_hz = cfg.daemon.loop_rate_hz, "configuration loaded");
    for w in &cfg.warnings {
        warn!("config: {w}");
    }
    for a in &cfg.axes {
        if let Some(c) = &a.identified.calibration {
            info!(axis = %a.name, file = %c.path.display(), date = %c.date, parts = %c.parts.join(","), "calibration loaded");
        }
    }
    let parts = cycle_parts(&cfg)?;
    // One daemon per configuration and per CAN interface, decided before anything is
    // touched; held until the run ends (the kernel releases it however we exit).
    for w in host_checks(&cfg)? {
        warn!("host: {w}");
    }
    let _instance = take_instance_lock(&cfg)?;
    let bus_cfg = cfg.clone();
    with_configured_bus(&bus_cfg, cfg.bus.sim_mode, DaemonJob { cfg, parts, opts })
}

/// The locks of a bus master with this configuration (the daemon's, and calibration's).
pub fn take_instance_lock(cfg: &Config) -> anyhow::Result<super::instance::InstanceLock> {
    let group_id = command_group_id(cfg)?;
    let interfaces: Vec<&str> = match cfg.bus.kind {
        BusKind::Socketcan => cfg
            .bus
            .interfaces
            .iter()
            .map(|b| b.interface.as_str())
            .collect(),
        BusKind::Sim => Vec::new(),
    };
    super::instance::acquire(&cfg.daemon.command_socket, &interfaces, group_id)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// What the daemon checks on this host before it touches anything, short of taking its
/// locks: the command group exists, and the control socket's directory is trusted (or
/// can be created). `check-config` runs the same. Returns the warnings: the shared
/// memory beside the socket not on a RAM file system.
pub fn host_checks(cfg: &Config) -> anyhow::Result<Vec<String>> {
    let group = command_group_id(cfg)?;
    let socket = &cfg.daemon.command_socket;
    super::instance::check_private_dir(socket.parent().unwrap_or(std::path::Path::new("/")))
        .map_err(|e| anyhow::anyhow!("[daemon] command-socket: {e}"))?;
    let ipc = crate::ipc::IpcDir::beside_socket(socket);
    let mut warnings = Vec::new();
    // SAFETY: plain getter.
    if group.is_some() && unsafe { libc::geteuid() } == 0 {
        warnings.push(
            "[daemon] command-group with the daemon running as root: the group's members \
             can create files in the shared-memory directory, which iceoryx2 then opens (and \
             maps writable) as root; run the daemon as its own user (the packaged service \
             runs as rtobd)"
                .into(),
        );
    }
    let socket_dir = socket.parent().unwrap_or(std::path::Path::new("/"));
    if let (Some(g), Ok(m)) = (group, std::fs::metadata(socket_dir)) {
        use std::os::unix::fs::MetadataExt;
        let group_enters = m.gid() == g && m.mode() & 0o050 == 0o050;
        let others_enter = m.mode() & 0o005 == 0o005;
        if !group_enters && !others_enter {
            warnings.push(format!(
                "[daemon] command-socket: its directory {} exists with gid {} and mode {:o}, \
                 so members of command-group (gid {g}) can neither command nor read the \
                 telemetry: chgrp and chmod g+rx it, or remove it for the daemon to create",
                socket_dir.display(),
                m.gid(),
                m.mode() & 0o7777
            ));
        }
    }
    if crate::ipc::domain::ram_backed(ipc.path()) == Some(false) {
        warnings.push(format!(
            "[daemon] command-socket: the shared memory beside it ({}) is not on a RAM file \
             system: the kernel writes its pages back to disk, and the real-time thread's \
             next write to such a page faults; put the socket under /run, /dev/shm or \
             $XDG_RUNTIME_DIR",
            ipc.path().display()
        ));
    }
    Ok(warnings)
}

/// `[daemon] command-group`'s id; an error if the group does not exist.
pub fn command_group_id(cfg: &Config) -> anyhow::Result<Option<u32>> {
    cfg.daemon
        .command_group
        .as_deref()
        .map(|g| {
            super::server::group_id(g).ok_or_else(|| {
                anyhow::anyhow!(
                    "[daemon] command-group: group `{g}` does not exist on this system; \
                     create it (groupadd {g}) or remove the key"
                )
            })
        })
        .transpose()
}

struct DaemonJob {
    cfg: Config,
    parts: CycleParts,
    opts: RunOptions,
}

impl OnBus for DaemonJob {
    type Output = ();
    fn run<B: BusSet + Send + 'static>(self, bus: B) -> anyhow::Result<()> {
        run_on(bus, self.cfg, self.parts, self.opts)
    }
}

fn run_on<B: BusSet + Send + 'static>(
    mut bus: B,
    cfg: Config,
    parts: CycleParts,
    opts: RunOptions,
) -> anyhow::Result<()> {
    let (status_tx, status_rx) = bounded::<StatusSnapshot>(16);
    let counters = Arc::new(TelemetryCounters::default());
    // Shared memory first: its ports are created (and checked: another daemon with the
    // same service names is refused here) before the bus is touched.
    let (telemetry, publisher) = start_telemetry(&cfg, status_tx, counters.clone())?;
    let ipc = &cfg.ipc;
    info!(estimates = %ipc.estimate_service, status = %ipc.status_service, "shared-memory services up");
    bring_up(&mut bus, &parts, cfg.bus.sdo_timeout_ns())?;
    for (k, s) in &parts.cia402_startup {
        info!(
            node = s.node.get(),
            bus = %cfg.bus.interfaces[*k].name,
            "CiA 402 drive configured (CST, PDOs, heartbeats, watchdog)"
        );
    }
    let (cmd_tx, cmd_rx) = bounded::<CommandRequest>(64);
    let (ev_tx, ev_rx) = bounded::<Event>(4096);
    let names: Vec<String> = cfg.axes.iter().map(|a| a.name.clone()).collect();
    let shared = Arc::new(
        SharedStatus::new(
            names.clone(),
            cfg.pairs.iter().map(|p| p.name.clone()).collect(),
            cfg.arms.iter().map(|a| a.name.clone()).collect(),
            counters.clone(),
        )
        .with_bus_names(cfg.bus.interfaces.iter().map(|b| b.name.clone()).collect()),
    );
    let estop = Arc::new(EStopLine::default());
    let server = ControlServer::start(ServerSetup {
        path: cfg.daemon.command_socket.clone(),
        group_id: command_group_id(&cfg)?,
        axes: cfg
            .axes
            .iter()
            .map(|a| AxisCommandLimits {
                name: a.name.clone(),
                velocity_limit_rad_s: a.limits.velocity_max_rad_s,
            })
            .collect(),
        commands: cmd_tx.clone(),
        estop: estop.clone(),
        status: shared.clone(),
        debug_commands: std::env::var_os("RTOBD_DEBUG_COMMANDS").is_some(),
    })?;
    // SIGINT, SIGTERM, SIGHUP (the terminal went away) and SIGQUIT all mean the same
    // safe stop: they set a flag the main loop polls (signal-hook: async-signal-safe).
    // SIGPIPE is ignored by the Rust runtime: a vanished client is an EPIPE error.
    let signalled = Arc::new(AtomicBool::new(false));
    for sig in STOP_SIGNALS {
        signal_hook::flag::register(sig, Arc::clone(&signalled))?;
    }
    let (ready_tx, ready_rx) = bounded::<Result<Vec<String>, String>>(1);
    let prio = cfg.daemon.realtime_priority.clamp(1, 99) as u8;
    let cpus = cfg.daemon.cpu_affinity.clone();
    let require_rt = cfg.daemon.require_realtime;
    let start_mode = parts.start_mode;
    let keep_histograms = opts.latency_histogram.is_some();
    let rt_cmd_tx = cmd_tx.clone();
    let rt = std::thread::Builder::new()
        .name("rtobd-rt".into())
        .spawn(move || {
            let report = make_current_thread_realtime(prio, &cpus);
            if require_rt && !report.all_granted(&cpus) {
                let _ = ready_tx.send(Err(report.refusals.join("; ")));
                return None;
            }
            let _ = ready_tx.send(Ok(report.refusals));
            let mut cycle = parts.build_cycle(bus, telemetry, cmd_rx, ev_tx);
            cycle.use_estop_line(estop);
            cycle.enable_drives();
            let n = parts.axes.len();
            let mut start_mode_sent = false;
            // Taken when the loop leaves, so the safe stop's cycles are not in it.
            let mut histograms = keep_histograms.then(|| Box::new(LoopHistograms::default()));
            while !cycle.stop_requested() {
                cycle.run_once();
                if !start_mode_sent
                    && (0..n).all(|i| {
                        cycle
                            .feedback(i)
                            .is_some_and(|f| f.status == AxisStatus::Enabled)
                    })
                {
                    start_mode_sent = rt_cmd_tx
                        .try_send(Command::SetMode(start_mode).into())
                        .is_ok();
                }
            }
            if let Some(h) = histograms.as_mut() {
                h.wakeup.clone_from(&cycle.stats().wakeup_latency);
                h.compute.clone_from(&cycle.stats().compute);
            }
            cycle.safe_shutdown((parts.stop.stop_cycles + 1000).max(2000));
            let mut bus = cycle.bus;
            take_down(&mut bus, &parts);
            Some(histograms)
        })?;
    match ready_rx.recv() {
        Ok(Err(why)) => {
            server.stop();
            anyhow::bail!(
                "real-time scheduling refused and [daemon] require-realtime = true: {why}"
            )
        }
        // Said once at start; the loop runs anyway ([daemon] require-realtime = false).
        Ok(Ok(refusals)) => refusals.iter().for_each(|r| warn!("real-time: {r}")),
        Err(_) => anyhow::bail!("real-time thread ended before it started"),
    }
    info!(socket = %cfg.daemon.command_socket.display(), "running; stop with SIGTERM or `rtobctl estop`");
    let started = Instant::now();
    let mut last_print = Instant::now();
    let mut shutdown_sent = false;
    // systemd: READY once cycles run; WATCHDOG only while they keep advancing and the
    // loop is not in an overrun storm, so a stalled loop gets restarted.
    let notifier = Notifier::from_env();
    let keepalive = notifier.watchdog_usec.map(|u| Duration::from_micros(u / 2));
    let (mut ready_sent, mut last_keepalive, mut cycle_at_keepalive, mut latest_cycle) =
        (false, Instant::now(), 0u64, 0u64);
    let mut storm = false;
    let mut overrun_log = OverrunLog::default();
    let can_interfaces: Vec<&str> = cfg
        .bus
        .interfaces
        .iter()
        .map(|b| b.interface.as_str())
        .collect();
    let can_interfaces = BusNames {
        names: &can_interfaces,
        real: cfg.bus.kind == BusKind::Socketcan,
    };
    let mut last_status = None;
    let mut drop_log = DropLog::new(Duration::from_secs(5));
    loop {
        let stop_now = signalled.load(Ordering::Relaxed)
            || opts
                .duration_s
                .is_some_and(|d| started.elapsed().as_secs_f64() >= d);
        if stop_now && !shutdown_sent {
            info!("stopping: safe stop, then drives disabled");
            notifier.stopping();
            shutdown_sent = cmd_tx.send(Command::Shutdown.into()).is_ok();
        }
        drain_events(&ev_rx, &server, &mut overrun_log, &can_interfaces);
        while let Ok(s) = status_rx.try_recv() {
            if opts.print && last_print.elapsed() >= Duration::from_millis(500) {
                last_print = Instant::now();
                println!("{}", s.line(&names));
            }
            latest_cycle = s.cycle;
            storm = s.fault_flags & crate::rt::fault::OVERRUN_STORM != 0;
            shared.update(s);
            last_status = Some(s);
        }
        if let Some(line) = drop_log.poll(counters.read(), Instant::now()) {
            warn!("{line}");
        }
        if !ready_sent && latest_cycle > 0 {
            notifier.ready("real-time loop running");
            ready_sent = true;
        }
        if let Some(period) = keepalive {
            if ready_sent && last_keepalive.elapsed() >= period {
                if latest_cycle > cycle_at_keepalive && !storm && !shutdown_sent {
                    notifier.watchdog();
                }
                cycle_at_keepalive = latest_cycle;
                last_keepalive = Instant::now();
            }
        }
        if rt.is_finished() {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    drain_events(&ev_rx, &server, &mut overrun_log, &can_interfaces);
    if let Some(s) = last_status {
        info!(
            cycles = s.cycle,
            overruns = s.overruns,
            skipped_periods = s.skipped_periods,
            cycles_without_feedback = s.missed_feedback,
            send_failures = s.send_failures,
            wakeup_p50_us = s.wakeup_ns[0] / 1000,
            wakeup_p99_us = s.wakeup_ns[2] / 1000,
            wakeup_max_us = s.wakeup_ns[3] / 1000,
            "loop summary (at the last status)"
        );
    }
    match rt.join() {
        Ok(Some(histograms)) => {
            info!("stopped: drives disabled");
            if let (Some(path), Some(h)) = (&opts.latency_histogram, histograms) {
                h.write(path)
                    .with_context(|| format!("writing --latency-histogram {}", path.display()))?;
                info!(file = %path.display(), "latency histograms written");
            }
        }
        Ok(None) => {}
        Err(_) => error!("real-time thread panicked"),
    }
    server.stop();
    let _ = publisher.join();
    Ok(())
}

/// The loop's wake-up latency and compute-time histograms as the loop left them.
#[derive(Default)]
struct LoopHistograms {
    wakeup: Histogram,
    compute: Histogram,
}

impl LoopHistograms {
    /// One `wake|compute LOWER_US UPPER_US COUNT` line per non-empty bucket.
    fn write(&self, path: &Path) -> std::io::Result<()> {
        use std::fmt::Write as _;
        let mut text = String::from("# rtobd loop histograms: kind lower_us upper_us count\n");
        for (kind, h) in [("wake", &self.wakeup), ("compute", &self.compute)] {
            for (lo, hi, n) in h.buckets() {
                let _ = writeln!(text, "{kind} {} {} {n}", lo / 1000, hi / 1000);
            }
        }
        std::fs::write(path, text)
    }
}

/// Overrun warnings at most once a second, with how many were folded in.
#[derive(Default)]
struct OverrunLog {
    last: Option<Instant>,
    folded: u64,
}

/// The buses' names in the cycle's order, for the events that name a bus by number.
struct BusNames<'a> {
    names: &'a [&'a str],
    /// SocketCAN interfaces (restartable), not simulated buses.
    real: bool,
}

impl BusNames<'_> {
    fn name(&self, bus: u8) -> &str {
        self.names.get(usize::from(bus)).copied().unwrap_or("?")
    }

    /// The SocketCAN interface of bus `bus`; None on the simulated bus.
    fn interface(&self, bus: u8) -> Option<&str> {
        self.real.then(|| self.name(bus))
    }
}

/// The loop's events, on the main thread: replies to the control socket, logs, and the
/// bus-off recovery the loop asks for (on SocketCAN interfaces; a simulated bus is only
/// logged).
fn drain_events(
    rx: &Receiver<Event>,
    server: &ControlServer,
    overruns: &mut OverrunLog,
    buses: &BusNames<'_>,
) {
    while let Ok(e) = rx.try_recv() {
        match e {
            Event::CommandDone {
                id,
                command,
                result,
            } => {
                server.reply(id, result);
                if let Err(r) = result {
                    warn!(?command, "command refused: {}", refusal_text(r));
                }
            }
            Event::ModeChanged { from, to, cycle } => {
                info!(cycle, "mode {} -> {}", from.name(), to.name())
            }
            Event::FaultLatched {
                flags,
                axis_mask,
                cycle,
            } => {
                error!(
                    cycle,
                    axis_mask,
                    "FAULT: {} -> safe stop, drives will be disabled",
                    describe_faults(flags)
                )
            }
            Event::FaultCleared { cycle } => {
                info!(cycle, "fault cleared, drives re-enabling in hold")
            }
            Event::DrivesDisabled { cycle } => warn!(cycle, "drives disabled"),
            Event::ClutchPedal { pressed, cycle } => {
                let clutch = if pressed { "engaged" } else { "released" };
                info!(cycle, "clutch pedal: clutch {clutch}")
            }
            Event::ClutchPedalSilent { cycle } => warn!(
                cycle,
                "clutch pedal silent for its timeout: clutch engaged (every pair holds) \
                 until it reports again; check the pedal module and its wiring"
            ),
            Event::Overrun {
                late_ns,
                skipped,
                cycle,
            } => {
                if overruns
                    .last
                    .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
                {
                    overruns.folded += 1;
                } else {
                    let also = std::mem::take(&mut overruns.folded);
                    warn!(
                        cycle,
                        late_us = late_ns / 1000,
                        skipped,
                        also_in_last_second = also,
                        "cycle overrun: periods skipped"
                    );
                    overruns.last = Some(Instant::now());
                }
            }
            Event::BusError {
                bus,
                classes,
                cycle,
            } => warn!(cycle, classes, bus = buses.name(bus), "CAN error frame"),
            Event::BusOffRecoveryRequested { bus, cycle } => match buses.interface(bus) {
                Some(iface) => match crate::bus::restart_interface(iface) {
                    Ok(()) => warn!(cycle, iface, "CAN bus-off: controller restarted"),
                    Err(e) => error!(
                        cycle,
                        iface,
                        "CAN bus-off: controller restart failed ({e:?}); needs CAP_NET_ADMIN, or \
                         `ip link set {iface} type can restart-ms 100`"
                    ),
                },
                None => warn!(cycle, bus = buses.name(bus), "bus-off on the simulated bus"),
            },
            Event::Stopped { cycle } => info!(cycle, "cycle stopped"),
        }
    }
}

pub fn refusal_text(r: CommandRefusal) -> String {
    match r {
        CommandRefusal::Expired => {
            "expired: it reached the real-time loop after its deadline and did not run".into()
        }
        CommandRefusal::Faulted => {
            "faulted: only clear-fault, estop and shutdown are accepted".into()
        }
        CommandRefusal::FaultStillPresent(f) => {
            format!("fault still present: {}", describe_faults(f))
        }
        CommandRefusal::NotApplicable => {
            "not applicable (identify mode only, or no such axis)".into()
        }
    }
}
