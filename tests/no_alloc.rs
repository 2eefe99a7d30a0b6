//! The steady-state cycle allocates nothing: a counting global allocator around N cycles
//! of the full per-axis pipeline (estimation, bilateral control, limits).

use rtobd::control::BilateralGains;
use rtobd::model::{JointParams, ParameterVariation};
use rtobd::rt::{exact_axis_spec, AxisOutput, Controller, Mode, PairSpec, StopSpec};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations made by this thread (tests run on their own threads in parallel).
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static TRACE: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    if TRACE.try_with(|t| t.replace(false)).unwrap_or(false) {
        eprintln!(
            "first allocation:\n{}",
            std::backtrace::Backtrace::force_capture()
        );
    }
}

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn controller_cycles_do_not_allocate() {
    let joint = JointParams::paper_default().with_variation(ParameterVariation::paper_default());
    let spec = exact_axis_spec(&joint, rtobd::testing::observer(1e-3));
    let pair = PairSpec {
        master: 0,
        slave: 1,
        gains: BilateralGains::paper_table1(2e-5),
        align_rate_rad_s: 20.0,
        hand_off: None,
    };
    let stop = StopSpec {
        damping_nm_s_per_rad: 1e-3,
        stop_cycles: 100,
    };
    let mut ctl = Controller::new(&[spec, spec], &[pair], stop, 50);
    let mut out = [AxisOutput::default(); 2];
    let mut theta = [Some(0.0), Some(0.1)];
    // Warm up, then count.
    ctl.step(&theta, &mut out);
    let before = allocations();
    for k in 0..20_000u32 {
        if k == 1000 {
            ctl.set_mode(Mode::Bilateral);
        }
        if k == 15_000 {
            ctl.set_mode(Mode::FaultStop);
        }
        let t = f64::from(k) * 1e-3;
        theta = [
            Some(t.sin()),
            if k % 7 == 0 {
                None
            } else {
                Some(t.sin() + 0.01)
            },
        ];
        ctl.step(&theta, &mut out);
    }
    let after = allocations();
    assert_eq!(after - before, 0, "allocations in 20000 cycles");
    assert!(out.iter().all(|o| o.torque_nm.is_finite()));
}

/// The whole cycle — SYNC out, feedback in through the drive codecs, estimation,
/// bilateral control, supervision, commands out, and the daemon's own telemetry sink
/// (estimate and status samples handed to the shared-memory publisher thread) — over
/// the in-process bus with two simulated CiA 402 drives, after start-up: no allocation
/// on the cycle's thread in 5000 cycles.
#[test]
fn full_cycle_over_sim_bus_does_not_allocate() {
    use rtobd::rt::Command;
    use rtobd::testing::{shm_telemetry, RigBuilder};

    let ipc = rtobd::testing::TestIpcDir::new();
    let (telemetry, publisher, _) = shm_telemetry(&ipc, "rtobd-noalloc", 2, 1000);
    let mut rig = RigBuilder::cia402(&[1, 2]).pair().build_sim(telemetry);
    let (cycle, ctx) = (&mut rig.cycle, &rig.commands);
    cycle.enable_drives();
    ctx.send(Command::SetMode(Mode::Bilateral).into()).unwrap();
    for _ in 0..300 {
        cycle.run_once();
    }
    let before = allocations();
    if std::env::var_os("RTOBD_TRACE_ALLOC").is_some() {
        TRACE.with(|t| t.set(true));
    }
    for _ in 0..5000 {
        cycle.run_once();
    }
    let after = allocations();
    assert!(
        !cycle.latch().is_faulted(),
        "{}",
        rtobd::rt::describe_faults(cycle.latch().flags())
    );
    assert_eq!(after - before, 0, "allocations in 5000 full cycles");
    drop(rig);
    publisher
        .join()
        .expect("publisher thread ends when the cycle's channels close");
}

/// The shipped 7-DOF slave arm on the daemon's path (configuration, coupled simulated arm
/// in lockstep, bring-up, cycle, the daemon's telemetry sink): the arm's RNEA/CRBA terms
/// in the RTOB and its tip wrench every cycle allocate nothing in 2000 cycles of hold.
#[test]
fn arm_cycles_with_the_tip_wrench_do_not_allocate() {
    use rtobd::config::Config;
    use rtobd::daemon::lifecycle::bring_up;
    use rtobd::daemon::setup::{cycle_parts, sim_bus};
    use rtobd::rt::Command;
    use rtobd::sim::SimBusMode;
    use rtobd::testing::shm_telemetry;

    let cfg = Config::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/slave-7dof.toml"
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let parts = cycle_parts(&cfg).unwrap();
    assert_eq!(parts.arms.len(), 1);
    let mut bus = sim_bus(&cfg, SimBusMode::Lockstep).unwrap();
    bring_up(&mut bus, &parts, cfg.bus.sdo_timeout_ns()).unwrap();
    let ipc = rtobd::testing::TestIpcDir::new();
    let (telemetry, publisher, _) = shm_telemetry(
        &ipc,
        "rtobd-noalloc-arm",
        parts.axes.len(),
        cfg.daemon.loop_rate_hz,
    );
    let (commands, command_rx) = crossbeam_channel::bounded(16);
    let (events, _event_rx) = crossbeam_channel::bounded(100_000);
    let mut cycle = parts.build_cycle(bus, telemetry, command_rx, events);
    cycle.enable_drives();
    commands.send(Command::SetMode(Mode::Hold).into()).unwrap();
    for _ in 0..500 {
        cycle.run_once();
    }
    assert!(cycle.all_enabled(), "drives did not enable");
    let before = allocations();
    for _ in 0..2000 {
        cycle.run_once();
    }
    let after = allocations();
    assert_eq!(cycle.mode(), Mode::Hold, "{:?}", cycle.latch());
    assert_eq!(after - before, 0, "allocations in 2000 arm cycles");
    drop(cycle);
    publisher.join().unwrap();
}
