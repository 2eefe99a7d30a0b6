//! The steady-state cycle allocates nothing: a counting global allocator around N cycles
//! of the full per-axis pipeline (estimation, bilateral control, limits).

use rtobd::control::BilateralGains;
use rtobd::filter::Discretization;
use rtobd::model::{JointParams, ParameterVariation};
use rtobd::observer::ObserverConfig;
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
    let observer = ObserverConfig {
        period_s: 1e-3,
        velocity_cutoff_rad_s: 6283.0,
        dob_cutoff_rad_s: 188.5,
        rtob_cutoff_rad_s: 188.5,
        discretization: Discretization::ZeroOrderHold,
    };
    let spec = exact_axis_spec(&joint, observer);
    let pair = PairSpec {
        master: 0,
        slave: 1,
        gains: BilateralGains::paper_table1(2e-5),
        align_rate_rad_s: 20.0,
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
/// bilateral control, supervision, commands out — over the in-process bus with two
/// simulated CiA 402 drives, after start-up: no allocation in 5000 cycles.
#[test]
fn full_cycle_over_sim_bus_does_not_allocate() {
    use crossbeam_channel::bounded;
    use rtobd::bus::{SimBus, SimBusMode};
    use rtobd::drive::cia402::startup::{CstStartupConfig, HostLossReaction};
    use rtobd::drive::cia402::{Cia402CstDrive, NodeId};
    use rtobd::drive::AnyDrive;
    use rtobd::model::NominalParams;
    use rtobd::rt::bringup::bring_up_cia402;
    use rtobd::rt::{AxisLimits, Command, Cycle, CycleConfig, NoTelemetry};
    use rtobd::sim::drive::{SimCia402Config, SimCia402Drive, SimDrive};
    use rtobd::sim::PlantConfig;

    let j = JointParams::paper_default().with_variation(ParameterVariation::paper_default());
    let drives: Vec<Box<dyn SimDrive + Send>> = (1..=2u8)
        .map(|n| {
            let mut c = SimCia402Config::new(NodeId::new(n).unwrap(), PlantConfig::new(j));
            c.nominal = NominalParams::paper_default();
            Box::new(SimCia402Drive::new(c).unwrap()) as Box<dyn SimDrive + Send>
        })
        .collect();
    let mut bus = SimBus::new(SimBusMode::Lockstep, drives);
    for n in 1..=2u8 {
        let s = CstStartupConfig {
            node: NodeId::new(n).unwrap(),
            producer_heartbeat_ms: 50,
            host_node: NodeId::new(100).unwrap(),
            host_heartbeat_timeout_ms: 200,
            host_loss_reaction: HostLossReaction::FaultSignal,
            cycle_period_us: 1000,
            rpdo_timeout_ms: 100,
            disable_unused_pdos: true,
        };
        bring_up_cia402(&mut bus, &s, 50_000_000).unwrap();
    }
    let observer = ObserverConfig {
        period_s: 1e-3,
        velocity_cutoff_rad_s: 6283.0,
        dob_cutoff_rad_s: 188.5,
        rtob_cutoff_rad_s: 188.5,
        discretization: Discretization::ZeroOrderHold,
    };
    let spec = exact_axis_spec(&j, observer);
    let pair = PairSpec {
        master: 0,
        slave: 1,
        gains: BilateralGains::paper_table1(2e-5),
        align_rate_rad_s: 20.0,
    };
    let ctl = Controller::new(
        &[spec, spec],
        &[pair],
        StopSpec {
            damping_nm_s_per_rad: 1e-3,
            stop_cycles: 50,
        },
        50,
    );
    let incr = f64::from(j.encoder_pulses_per_rev) / std::f64::consts::TAU;
    let limits = AxisLimits {
        position_min_rad: -1e4,
        position_max_rad: 1e4,
        velocity_max_rad_s: 1e4,
        max_position_jump_rad: 10.0,
        feedback_missing_cycles: 3,
    };
    let host = |n: u8| {
        (
            AnyDrive::Cia402(Cia402CstDrive::new(NodeId::new(n).unwrap(), incr, 316, 0.6).unwrap()),
            limits,
        )
    };
    let (ctx, crx) = bounded(16);
    let (etx, _erx) = bounded(1024);
    let config = CycleConfig {
        period_ns: 1_000_000,
        receive_window_ns: 500_000,
        host_node: 100,
        host_heartbeat_period_ns: 50_000_000,
        drive_heartbeat_timeout_ns: 150_000_000,
        status_every: 100,
        overrun_storm: 50,
        drive_clock: rtobd::drive::DriveClock::Wall,
    };
    let mut cycle = Cycle::new(
        bus,
        NoTelemetry,
        config,
        vec![host(1), host(2)],
        ctl,
        crx,
        etx,
    );
    cycle.enable_drives();
    ctx.send(Command::SetMode(Mode::Bilateral)).unwrap();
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
}
