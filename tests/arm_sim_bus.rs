//! The shipped arm files on the daemon's own path, on the in-process simulation in lockstep: the configuration, `cycle_parts`, `sim_bus` (every joint's CiA
//! 402 drive over one coupled `SimArm`), the drives' bring-up and the real-time cycle, in
//! lockstep. The simulated arm is the URDF's chain, so what holds it here is the arm's
//! g(q) in the controller.

use crossbeam_channel::bounded;
use rtobd::config::Config;
use rtobd::daemon::lifecycle::bring_up;
use rtobd::daemon::setup::{cycle_parts, sim_bus};
use rtobd::rt::{Command, Cycle, Mode, NoTelemetry};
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

struct Run {
    cycle: Cycle<rtobd::bus::SimBus, NoTelemetry>,
    commands: crossbeam_channel::Sender<rtobd::rt::CommandRequest>,
}

fn start(cfg: &Config) -> Run {
    let parts = cycle_parts(cfg).unwrap();
    assert_eq!(parts.arms.len(), 1);
    let mut bus = sim_bus(cfg, SimBusMode::Lockstep).unwrap();
    bring_up(&mut bus, &parts, cfg.bus.sdo_timeout_ns()).unwrap();
    let (commands, command_rx) = bounded(16);
    let (events, _event_rx) = bounded(100_000);
    let mut cycle = parts.build_cycle(bus, NoTelemetry, command_rx, events);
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
            let parts: Vec<&str> = text.split("[axis.sim]\n").collect();
            assert_eq!(parts.len(), 8);
            let mut out = parts[0].to_owned();
            for (k, part) in parts[1..].iter().enumerate() {
                out += &format!(
                    "[axis.sim]\ninitial-theta-rad = {}\n{part}",
                    q0[k] / ratios[k]
                );
            }
            out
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
