//! `vcan-sim`: simulated motor drives on a SocketCAN interface, indistinguishable on the
//! bus from real ones. The drives and plants are rtobd's own (`rtobd::sim`); this binary
//! only adds the socket, the clock and the command line.

mod config;

use config::{DriveName, SimConfig, Simulation};
use rtobd::bus::{
    monotonic_now_ns, wait_any_readable, BusEvent, CanBus, SocketCanBus, SocketCanConfig,
};
use rtobd::drive::cia402::nmt::decode_sync;
use rtobd::ipc::truth::{DriveTruthSample, TruthPublisher, TruthSample, MAX_TRUTH_DRIVES};
use rtobd::sim::drive::FrameQueue;
use rtobd::sim::SimClock;
use std::sync::atomic::{AtomicBool, Ordering};

/// Simulated CAN motor drives on a SocketCAN interface: CiA 402 drives in cyclic
/// synchronous torque mode (SDO server, NMT, SYNC, PDOs, heartbeat, EMCY, power state
/// machine, holding brake, supervision as the master configures it) and MIT-mode motors
/// (CubeMars AK, Damiao DM; over CAN FD when the robot's `bus.fd = true`: a Damiao motor
/// answers an FD frame with an FD frame, BRS as the command's), each with its own plant: DC motor, 1/80 gearbox, gravity
/// link, friction, parameter variation, encoder quantisation, disturbances, wall and
/// operator hand.
///
/// The drives are those of an rtobd configuration (`--robot`, or `robot` in the file):
/// one per `[[axis]]`, with its protocol, ids and scaling, its joint and `[axis.sim]`
/// (true parameters, environment, the drive's brake, boot time, heartbeat, watchdog), built
/// as the daemon's in-process simulated bus builds them. Without one: the shipped
/// simulation configuration (CiA 402 nodes 1, hand-driven, and 2).
///
/// A robot on several buses (`[[bus]]`) is simulated on all of them at once, one socket
/// per bus polled together: its SocketCAN interfaces, or vcan0, vcan1, ... for simulated
/// buses; each drive on its axis's bus.
///
/// Simulator keys of the `--config` file: robot, interface (one-bus robots; default: the
/// robot's `bus.interface` for a SocketCAN robot, else vcan0), step-us, substep-us (plant
/// RK4 step of every joint, default each axis's `[axis.sim] substep-us`), truth-service,
/// truth-dir (its shared-memory directory, default /dev/shm/vcan-sim/iceoryx2), clock =
/// wall | sync-locked (one SYNC period of physics per SYNC received, whatever the host's
/// speed), sync-period-us (default: the master's
/// 0x1006), free-run-after-ms (sync-locked: host time without SYNC after which time follows
/// the host, default 500), realtime-priority (SCHED_FIFO 1..=99), cpu-affinity.
///
/// Ground truth (angle, velocity, current, applied torque, external torque = the RTOB's
/// target, eq. 33 disturbance = the DOB's target, gravity, friction) of every drive is
/// published each millisecond on the iceoryx2 service `truth-service` (default
/// vcan-sim/truth, layout rtobd::ipc::truth::TruthSample).
///
/// Try it with can-utils: `candump vcan0`, and move drive 1 through its state machine:
/// `cansend vcan0 000#0101` (NMT start node 1), `cansend vcan0 601#2B40600006000000`
/// (controlword = shutdown, SDO write 0x6040), `cansend vcan0 601#4041600000000000`
/// (read the statusword, answer on 0x581). Or load the EDS in python-canopen.
#[derive(Debug, clap::Parser)]
#[command(name = "vcan-sim", version)]
struct Cli {
    /// SocketCAN interface (any canX works too) [default: vcan0, or the file's].
    #[arg(long, value_name = "IF")]
    interface: Option<String>,
    /// The simulator's TOML file (keys above).
    #[arg(long, value_name = "FILE")]
    config: Option<std::path::PathBuf>,
    /// The rtobd configuration whose axes to simulate [default: the file's `robot`, or
    /// the shipped simulation].
    #[arg(long, value_name = "FILE")]
    robot: Option<std::path::PathBuf>,
    /// Physics and timer tick, microseconds [default: 100, or the file's].
    #[arg(long, value_name = "N")]
    step_us: Option<u64>,
    /// Stop after S seconds (default: run until SIGINT/SIGTERM).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Print each drive's ground truth ten times a second.
    #[arg(long)]
    print: bool,
    /// Print the EDS (CiA 306) of the simulated CiA 402 drive and exit (shipped as
    /// vcan-sim/rtobd-sim-cia402.eds).
    #[arg(long)]
    eds: bool,
}

/// SYNC period under `clock = "sync-locked"` while the master has configured none.
const DEFAULT_SYNC_PERIOD_US: u64 = 1000;

static STOP: AtomicBool = AtomicBool::new(false);

fn main() -> anyhow::Result<()> {
    let cli = <Cli as clap::Parser>::parse();
    if cli.eds {
        print!("{}", rtobd::sim::drive::cia402::eds::eds());
        return Ok(());
    }
    let mut cfg = match &cli.config {
        Some(path) => SimConfig::from_toml(
            &rtobd::config::read_small_file(path)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
            path.parent().unwrap_or(std::path::Path::new(".")),
        )?,
        None => SimConfig::default(),
    };
    if let Some(ifname) = cli.interface {
        cfg.interface = Some(ifname);
    }
    if let Some(robot) = cli.robot {
        cfg.robot = Some(robot);
    }
    if let Some(step) = cli.step_us {
        cfg.step_us = step;
    }
    let duration_ns = match cli.duration {
        Some(s) if s.is_finite() && s > 0.0 => Some((s * 1e9) as u64),
        Some(s) => anyhow::bail!("--duration: `{s}` is not a positive number of seconds"),
        None => None,
    };
    let print = cli.print;
    let Simulation {
        buses: interfaces,
        drive_bus,
        sync_bus,
        mut drives,
        names,
        mut arms,
    } = cfg.build()?;
    let mut buses = interfaces
        .iter()
        .map(|i| {
            SocketCanBus::open(&SocketCanConfig {
                interface: i.interface.clone(),
                fd: i.fd,
                receive_ids: Vec::new(),
                kernel_timestamps: true,
            })
            .map_err(|e| anyhow::anyhow!("{}: {e}", i.interface))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // SAFETY: the action only stores to an atomic, which is async-signal-safe.
        unsafe { signal_hook::low_level::register(sig, || STOP.store(true, Ordering::SeqCst)) }?;
    }
    let origin = monotonic_now_ns();
    let mut clock = SimClock::new(cfg.clock_mode(), origin / 1000);
    let step_ns = cfg.step_us * 1000;
    let mut next = origin + step_ns;
    let mut truth = if cfg.truth_service.is_empty() {
        None
    } else {
        let dir = rtobd::ipc::IpcDir::at(&cfg.truth_dir);
        rtobd::daemon::instance::prepare_ipc_dir(dir.path(), None)
            .map_err(|e| anyhow::anyhow!("truth-dir: {e}"))?;
        let p = TruthPublisher::new(&dir, &cfg.truth_service).map_err(|e| {
            anyhow::anyhow!(
                "truth service `{}`: {e} (set truth-service = \"\" to run without)",
                cfg.truth_service
            )
        })?;
        Some((
            p,
            TruthSample {
                drive_count: drives.len().min(MAX_TRUTH_DRIVES) as u32,
                ..Default::default()
            },
        ))
    };
    let mut last_truth = 0u64;
    let mut q = FrameQueue::default();
    // Frames read in one pass over the buses (reused: no allocation once it has grown).
    let mut pending: Vec<(u64, usize, rtobd::drive::CanFrame)> = Vec::with_capacity(256);
    // Real-time scheduling (and memory locking, which can take a while) before saying
    // ready: from the ready line on, the drives answer at once.
    let mut sched_refusals = Vec::new();
    if let Some(priority) = cfg.realtime_priority {
        let report = rtobd::rt::sched::make_current_thread_realtime(priority, &cfg.cpu_affinity);
        sched_refusals = report.refusals;
    }
    // Ready (tests wait for this line): socket open, truth service up, scheduling set.
    eprintln!(
        "vcan-sim: {} drive(s) on {} ({}), tick {} us, clock {:?}",
        drives.len(),
        interfaces
            .iter()
            .map(|i| format!("{}{}", i.interface, if i.fd { " (CAN FD)" } else { "" }))
            .collect::<Vec<_>>()
            .join(", "),
        names
            .iter()
            .zip(&drive_bus)
            .map(|(d, &b)| {
                if interfaces.len() > 1 {
                    format!(
                        "{} = node {} on {}",
                        d.name, d.node_id, interfaces[b].interface
                    )
                } else {
                    format!("{} = node {}", d.name, d.node_id)
                }
            })
            .collect::<Vec<_>>()
            .join(", "),
        cfg.step_us,
        cfg.clock
    );
    for r in &sched_refusals {
        eprintln!("vcan-sim: warning: {r}");
    }
    let mut last_print = 0u64;
    let (mut behind_ticks, mut last_behind_note) = (0u64, 0u64);
    let mut send_errors = 0u64;
    while !STOP.load(Ordering::Relaxed) {
        let now = monotonic_now_ns();
        if duration_ns.is_some_and(|d| now - origin >= d) {
            break;
        }
        // Frames until the next tick, from every bus: each drive sees every frame of its
        // bus, and its replies go out on it at once. What is queued is always read, also
        // when the tick is already due (a simulator behind real time must still answer).
        // The queued frames of all buses are handled in the order they were sent (their
        // kernel timestamps): a simulator that fell behind must not take the next cycle's
        // SYNC on one bus before this cycle's commands on another.
        loop {
            pending.clear();
            for (k, bus) in buses.iter_mut().enumerate() {
                while let Ok(Some(ev)) = bus.receive(0) {
                    if let BusEvent::Frame(rx) = ev {
                        pending.push((rx.timestamp_ns, k, rx.frame));
                    }
                }
            }
            pending.sort_by_key(|&(t, k, _)| (t, k));
            for &(timestamp_ns, k, frame) in &pending {
                let host_us = timestamp_ns / 1000;
                // The master sends a SYNC on every CiA 402 bus per cycle: one of them is
                // the period.
                let t_us = if decode_sync(&frame).is_ok() && sync_bus == Some(k) {
                    let period_us = cfg.sync_period_us.unwrap_or_else(|| {
                        match drives.iter().map(|d| d.sync_period_us()).find(|&p| p > 0) {
                            Some(p) => p,
                            None => DEFAULT_SYNC_PERIOD_US,
                        }
                    });
                    clock.on_sync(host_us, period_us)
                } else {
                    clock.at(host_us)
                };
                for arm in &mut arms {
                    arm.sync(t_us, &mut drives);
                }
                for (d, _) in drives.iter_mut().zip(&drive_bus).filter(|(_, &b)| b == k) {
                    q.clear();
                    d.receive(t_us, &frame, &mut q);
                    send_errors += u64::from(buses[k].send(q.as_slice()).1.is_err());
                }
            }
            if monotonic_now_ns() >= next || !matches!(wait_any_readable(&buses, next), Ok(true)) {
                break;
            }
        }
        let t_us = clock.at(monotonic_now_ns() / 1000);
        for arm in &mut arms {
            arm.sync(t_us, &mut drives);
        }
        for (d, &k) in drives.iter_mut().zip(&drive_bus) {
            q.clear();
            d.advance(t_us, &mut q);
            send_errors += u64::from(buses[k].send(q.as_slice()).1.is_err());
        }
        if let Some((publisher, sample)) = truth.as_mut() {
            if t_us >= last_truth + 1000 {
                last_truth = t_us;
                sample.monotonic_ns = monotonic_now_ns();
                for ((d, n), slot) in drives.iter().zip(&names).zip(sample.drives.iter_mut()) {
                    let t = d.truth();
                    *slot = DriveTruthSample {
                        node_id: u32::from(n.node_id),
                        flags: u32::from(t.enabled)
                            | u32::from(t.fault) << 1
                            | u32::from(t.watchdog_tripped) << 2,
                        theta_rad: t.plant.theta_rad,
                        omega_rad_s: t.plant.omega_rad_s,
                        current_a: t.plant.current_a,
                        applied_torque_nm: t.applied_torque_nm,
                        external_nm: t.plant.external_nm,
                        disturbance_nm: t.plant.disturbance_nm,
                        gravity_nm: t.plant.gravity_nm,
                        friction_nm: t.plant.friction_nm,
                        t_s: t.plant.t_s,
                    };
                }
                let _ = publisher.publish(sample);
            }
        }
        if print && t_us >= last_print + 100_000 {
            last_print = t_us;
            for (drive, DriveName { name, .. }) in drives.iter().zip(&names) {
                let t = drive.truth();
                println!(
                    "{:9.3} {name:>8} theta={:+10.4} rad omega={:+9.3} rad/s torque={:+8.5} N*m external={:+8.5} N*m enabled={} fault={} watchdog={}",
                    t_us as f64 * 1e-6,
                    t.plant.theta_rad,
                    t.plant.omega_rad_s,
                    t.applied_torque_nm,
                    t.plant.external_nm,
                    t.enabled,
                    t.fault,
                    t.watchdog_tripped
                );
            }
        }
        next += step_ns;
        let now = monotonic_now_ns();
        if now > next + 100 * step_ns {
            next = now + step_ns; // far behind: skip, do not catch up in a burst
        }
        if now > next {
            // Behind real time: the simulation costs more than the CPU has. At a real-time
            // priority the loop would then never sleep and starve everything else on its
            // CPU (kernel threads included: it froze the emulated VM once), so it gives
            // up the CPU for one tick before going on, and says so once a second.
            behind_ticks += 1;
            if now >= last_behind_note + 1_000_000_000 {
                last_behind_note = now;
                eprintln!(
                    "vcan-sim: warning: behind real time ({behind_ticks} late ticks so far); yielding one tick each"
                );
            }
            std::thread::sleep(std::time::Duration::from_nanos(step_ns));
        }
    }
    eprintln!("vcan-sim: stopped ({send_errors} send errors)");
    Ok(())
}
