//! The shipped arm files on the daemon's own path, on the in-process simulation in lockstep: the configuration, `cycle_parts`, `sim_bus` (every joint's CiA
//! 402 drive over one coupled `SimArm`), the drives' bring-up and the real-time cycle, in
//! lockstep. The simulated arm is the URDF's chain, so what holds it here is the arm's
//! g(q) in the controller.

use crossbeam_channel::bounded;
use rtobd::config::Config;
use rtobd::daemon::lifecycle::bring_up;
use rtobd::daemon::setup::{cycle_parts, sim_bus};
use rtobd::rt::{Command, Cycle, Mode, NoTelemetry, Telemetry};
use rtobd::sim::SimBusMode;
use std::path::Path;

/// A shipped arm file in lockstep (`edit` changes its text further).
fn arm_in_lockstep(test: &str, stem: &str, edit: impl Fn(String) -> String) -> Config {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let urdf = format!("urdf = \"urdf/{stem}.urdf\"");
    let text = std::fs::read_to_string(root.join(format!("config/{stem}.toml"))).unwrap();
    assert_eq!(text.matches("sim-mode = \"paced\"").count(), 1);
    assert_eq!(text.matches(&urdf).count(), 1);
    let text = edit(
        text.replace("sim-mode = \"paced\"", "sim-mode = \"lockstep\"")
            .replace(
                &urdf,
                &format!("urdf = {:?}", root.join(format!("config/urdf/{stem}.urdf"))),
            ),
    );
    let file =
        std::env::temp_dir().join(format!("rtobd-arm-sim-{test}-{}.toml", std::process::id()));
    std::fs::write(&file, text).unwrap();
    let cfg = Config::load(&file).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_file(&file).unwrap();
    cfg
}

struct Run<T: Telemetry = NoTelemetry> {
    cycle: Cycle<rtobd::bus::SimBus, T>,
    commands: crossbeam_channel::Sender<rtobd::rt::CommandRequest>,
}

fn start(cfg: &Config) -> Run {
    start_with(cfg, NoTelemetry, |_| {})
}

/// The arm's cycle with `telemetry`, after `prepare` has set up the simulated bus.
fn start_with<T: Telemetry>(
    cfg: &Config,
    telemetry: T,
    prepare: impl FnOnce(&mut rtobd::bus::SimBus),
) -> Run<T> {
    let parts = cycle_parts(cfg).unwrap();
    assert_eq!(parts.arms.len(), 1);
    let mut bus = sim_bus(cfg, SimBusMode::Lockstep).unwrap();
    prepare(&mut bus);
    bring_up(&mut bus, &parts, cfg.bus.sdo_timeout_ns()).unwrap();
    let (commands, command_rx) = bounded(16);
    let (events, _event_rx) = bounded(100_000);
    let mut cycle = parts.build_cycle(bus, telemetry, command_rx, events);
    cycle.enable_drives();
    for _ in 0..500 {
        if cycle.all_enabled() {
            break;
        }
        cycle.run_once();
    }
    assert!(cycle.all_enabled(), "drives did not enable");
    Run { cycle, commands }
}

fn q(run: &Run) -> [f64; 3] {
    let q = run.cycle.bus.arm(0).unwrap().plant().q_rad();
    [q[0], q[1], q[2]]
}

#[test]
fn the_simulated_arm_holds_in_hold_and_falls_in_idle() {
    let cfg = arm_in_lockstep("hold", "master-3dof", |t| t);
    let hz = f64::from(cfg.daemon.loop_rate_hz);
    let mut run = start(&cfg);
    // The brakes held the arm while the drives came up.
    let at_enable = q(&run);
    assert!(
        at_enable.iter().all(|x| x.abs() < 1e-3),
        "moved before enable: {at_enable:?}"
    );
    run.commands
        .send(Command::SetMode(Mode::Hold).into())
        .unwrap();
    for _ in 0..(0.2 * hz) as usize {
        run.cycle.run_once();
    }
    let settled = q(&run);
    let mut worst_rtob = [0.0_f64; 3];
    for _ in 0..(3.0 * hz) as usize {
        run.cycle.run_once();
        for (w, o) in worst_rtob.iter_mut().zip(run.cycle.outputs()) {
            *w = w.max(o.estimate.rtob_nm.abs());
        }
    }
    assert_eq!(run.cycle.mode(), Mode::Hold, "{:?}", run.cycle.latch());
    let held = q(&run);
    let drift = (0..3)
        .map(|i| (held[i] - settled[i]).abs())
        .fold(0.0, f64::max);
    let gravity: Vec<f64> = (0..3)
        .map(|i| run.cycle.bus.truth(i).unwrap().plant.gravity_nm)
        .collect();
    eprintln!(
        "hold 3 s: drift {drift:.2e} rad (from {settled:?}); |RTOB| max {worst_rtob:?} N*m; gravity at the motors {gravity:?} N*m"
    );
    assert!(drift < 5e-4, "the arm drifted {drift} rad in hold");
    assert!(
        gravity[1].abs() > 0.03,
        "the shoulder carries the arm: {gravity:?}"
    );
    for (i, w) in worst_rtob.iter().enumerate() {
        assert!(
            *w < 0.02 * gravity[1].abs(),
            "axis {i}: RTOB read {w} N*m at rest"
        );
    }

    // Zero torque with the brakes released: the coupled arm falls.
    run.commands
        .send(Command::SetMode(Mode::Idle).into())
        .unwrap();
    for _ in 0..(0.3 * hz) as usize {
        run.cycle.run_once();
    }
    let fallen = q(&run);
    let fall = (0..3)
        .map(|i| (fallen[i] - held[i]).abs())
        .fold(0.0, f64::max);
    eprintln!("idle 0.3 s: moved {fall:.3} rad");
    assert!(fall > 0.05, "idle should let the arm fall: {fall} rad");
}

/// `[axis.sim] initial-theta-rad` of each joint: URDF angle `q_rad[k]` at gear ratio
/// `ratios[k]` (URDF angle per motor angle).
fn with_initial_posture(text: String, q_rad: &[f64], ratios: &[f64]) -> String {
    let parts: Vec<&str> = text.split("[axis.sim]\n").collect();
    assert_eq!(parts.len(), q_rad.len() + 1);
    let mut out = parts[0].to_owned();
    for (k, part) in parts[1..].iter().enumerate() {
        out += &format!(
            "[axis.sim]\ninitial-theta-rad = {}\n{part}",
            q_rad[k] / ratios[k]
        );
    }
    out
}

/// The tip force reaches a shared-memory reader, through the daemon's own telemetry sink
/// and publisher thread: the 3-DOF master, held at a bent posture, starts with its tip
/// 5 mm inside a wall (500 N/m: 2.5 N, pushing up and out). The reader's sample of the
/// last cycle carries the arm's tip force, which matches the simulated wall's force.
#[test]
fn the_tip_force_reaches_a_shared_memory_reader() {
    use rtobd::daemon::telemetry::{TelemetryCounters, TelemetrySetup};
    use rtobd::ipc::{EstimateSubscriber, TIP_FORCE_VALID, TIP_TORQUE_VALID};
    let ratios = [0.0125; 3];
    let cfg = arm_in_lockstep("tip-shm", "master-3dof", |t| {
        with_initial_posture(t, &[0.3, 0.5, 1.2], &ratios)
    });
    let hz = f64::from(cfg.daemon.loop_rate_hz);
    let prefix = format!("rtobd-arm-tip-{}", std::process::id());
    let ipc = rtobd::testing::TestIpcDir::new();
    let mut setup = TelemetrySetup::of(&cfg).unwrap();
    setup.ipc_dir = (*ipc).clone();
    setup.estimate_service = format!("{prefix}/estimate");
    setup.status_service = format!("{prefix}/status");
    assert_eq!((setup.axis_count, setup.arm_count), (3, 1));
    let (status_tx, _status_rx) = bounded(16);
    let (telemetry, publisher) = setup
        .start(status_tx, std::sync::Arc::new(TelemetryCounters::default()))
        .unwrap();
    let mut reader = EstimateSubscriber::new(&ipc, &format!("{prefix}/estimate")).unwrap();
    let normal: nalgebra::Vector3<f64> = nalgebra::Vector3::new(0.3, 0.0, 1.0).normalize();
    let mut run = start_with(&cfg, telemetry, |bus| {
        let arm = bus.arm_mut(0).unwrap();
        let plant = arm.plant();
        let tip = plant.config().model.tool_pose(plant.q_rad()).origin_m;
        let point: nalgebra::Vector3<f64> = tip + 0.005 * normal;
        let wall = rtobd::sim::TipWall::new(point.into(), normal.into(), 500.0, 25.0);
        arm.set_tip_wall(wall);
    });
    run.commands
        .send(Command::SetMode(Mode::Hold).into())
        .unwrap();
    // Lockstep outruns the publisher thread: run in steps of 100 cycles (fewer than its
    // queue holds) and let the reader see each step's last cycle before the next.
    let end = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let mut latest: Option<rtobd::ipc::EstimateSample> = None;
    for _ in 0..(2.0 * hz) as usize / 100 {
        for _ in 0..100 {
            run.cycle.run_once();
        }
        let cycles = run.cycle.stats().cycles;
        while latest.is_none_or(|s| s.cycle + 1 < cycles) {
            assert!(std::time::Instant::now() < end, "the reader fell behind");
            reader.wait(std::time::Duration::from_millis(100));
            while let Some(s) = reader.receive_latest() {
                latest = Some(s);
            }
        }
    }
    assert_eq!(run.cycle.mode(), Mode::Hold, "{:?}", run.cycle.latch());
    let truth = run.cycle.bus.arm(0).unwrap().plant().tip_force_base_n();
    let s = latest.unwrap();
    assert_eq!(
        s.cycle + 1,
        run.cycle.stats().cycles,
        "the sample of the last cycle"
    );
    assert_eq!(s.arm_count, 1);
    let arm = s.arms[0];
    // Three joints: the force is recoverable, the torque is not (and is zero).
    assert_eq!(arm.valid, TIP_FORCE_VALID, "{arm:?}");
    assert_eq!(arm.valid & TIP_TORQUE_VALID, 0);
    assert_eq!(arm.torque_base_nm, [0.0; 3]);
    // The sample's wrench is the arm's, from this very sample's joint angles and RTOBs:
    // recomputed here from what the reader received, through the configuration's arm
    // coupling (which joint is which axis, gear ratios, efficiencies).
    let coupling = &rtobd::daemon::setup::arm_couplings(&cfg).unwrap()[0];
    let expected = coupling.tip_wrench(|a| s.axes[a].position_rad, |a| s.axes[a].rtob_nm);
    assert_eq!(arm.force_base_n, expected.force_base_n);
    assert_eq!(arm.force_tool_n, expected.force_tool_n);
    assert!(expected.force_valid);
    // Against the simulated truth only loosely: at rest the joints' static friction
    // (0.011 N*m at each motor, about 0.9 N*m at the link through 80:1) takes an unknown
    // part of the wall's load, which at these levers is of the same size (2 N at 0.2-0.3
    // m), and no observer can tell the two apart. Accuracy against truth with the arm moving is in tests/arm_hold.rs
    // and the arm experiments.
    let truth_v = nalgebra::Vector3::from(truth);
    let error_n = (nalgebra::Vector3::from(arm.force_base_n) - truth_v).norm();
    eprintln!(
        "held against a wall: true tip force {truth:?} N ({:.3} N), estimated {:?} N, error {error_n:.3} N",
        truth_v.norm(),
        arm.force_base_n
    );
    // The wall pushes along its normal with about k * 5 mm (less what the hold yields).
    assert!(
        (truth_v.normalize() - normal).norm() < 1e-9 && truth_v.norm() > 1.5,
        "{truth:?}"
    );
    assert!(
        nalgebra::Vector3::from(arm.force_base_n).dot(&normal) > 0.0,
        "the estimate pushes out of the wall: {:?} N",
        arm.force_base_n
    );
    drop(run);
    publisher.join().unwrap();
}

/// The 7-DOF slave at 20 random postures within 80 % of its URDF limits (a fixed
/// pseudo-random sequence): from each, hold keeps every joint within 1 mrad for 5 s.
#[test]
fn hold_keeps_the_7dof_arm_still_at_20_postures() {
    let ratios = [1.0 / 160.0, 1.0 / 160.0, 0.01, 0.01, 0.02, 0.02, 0.02];
    let limits = [2.9, 1.8, 2.9, 2.0, 2.9, 1.7, 2.9];
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut worst = 0.0_f64;
    for posture in 0..20 {
        let q0: Vec<f64> = limits
            .iter()
            .map(|l| 0.8 * l * (2.0 * uniform() - 1.0))
            .collect();
        let cfg = arm_in_lockstep(&format!("posture{posture}"), "slave-7dof", |text| {
            with_initial_posture(text, &q0, &ratios)
        });
        let hz = f64::from(cfg.daemon.loop_rate_hz);
        let mut run = start(&cfg);
        run.commands
            .send(Command::SetMode(Mode::Hold).into())
            .unwrap();
        for _ in 0..(0.3 * hz) as usize {
            run.cycle.run_once();
        }
        let settled = *run.cycle.bus.arm(0).unwrap().plant().q_rad();
        for _ in 0..(5.0 * hz) as usize {
            run.cycle.run_once();
        }
        assert_eq!(run.cycle.mode(), Mode::Hold, "{:?}", run.cycle.latch());
        let held = run.cycle.bus.arm(0).unwrap().plant().q_rad();
        let drift = (0..7)
            .map(|i| (held[i] - settled[i]).abs())
            .fold(0.0, f64::max);
        let start_error = (0..7)
            .map(|i| (settled[i] - q0[i]).abs())
            .fold(0.0, f64::max);
        assert!(
            drift < 1e-3,
            "posture {posture} {q0:?}: drift {drift} rad in 5 s"
        );
        assert!(
            start_error < 0.05,
            "posture {posture}: the arm sagged {start_error} rad before hold"
        );
        worst = worst.max(drift);
    }
    eprintln!("7-DOF hold, 20 postures, 5 s each: worst joint drift {worst:.2e} rad");
}
