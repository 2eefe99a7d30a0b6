//! The real-time cycle end to end over the in-process simulated bus, CiA 402 drives:
//! SDO start-up, enable, bilateral torque exchange at 1 kHz, drive fault (EMCY), latch,
//! clear, re-enable without a stale command, safe shutdown. Lockstep: deterministic.

use crossbeam_channel::{bounded, Receiver, Sender};
use rtobd::bus::{SimBus, SimBusMode};
use rtobd::control::BilateralGains;
use rtobd::drive::cia402::startup::{CstStartupConfig, HostLossReaction};
use rtobd::drive::cia402::{Cia402CstDrive, NodeId};
use rtobd::drive::AnyDrive;
use rtobd::filter::Discretization;
use rtobd::model::{JointParams, NominalParams, ParameterVariation};
use rtobd::observer::ObserverConfig;
use rtobd::rt::bringup::bring_up_cia402;
use rtobd::rt::{
    exact_axis_spec, fault, AxisLimits, Command, Controller, Cycle, CycleConfig, Event, Mode,
    NoTelemetry, PairSpec, StopSpec,
};
use rtobd::sim::drive::{SimCia402Config, SimCia402Drive};
use rtobd::sim::{Environment, Hand, PlantConfig};

const HOST_NODE: u8 = 100;

fn joint() -> JointParams {
    JointParams::paper_default().with_variation(ParameterVariation::paper_default())
}

fn startup(node: u8) -> CstStartupConfig {
    CstStartupConfig {
        node: NodeId::new(node).unwrap(),
        producer_heartbeat_ms: 50,
        host_node: NodeId::new(HOST_NODE).unwrap(),
        host_heartbeat_timeout_ms: 200,
        host_loss_reaction: HostLossReaction::FaultSignal,
        cycle_period_us: 1000,
        rpdo_timeout_ms: 100,
        disable_unused_pdos: true,
    }
}

struct Rig {
    cycle: Cycle<SimBus, NoTelemetry>,
    commands: Sender<Command>,
    events: Receiver<Event>,
}

fn rig() -> Rig {
    let j = joint();
    let hand = Hand {
        amplitude_rad: 0.2,
        frequency_hz: 0.5,
        offset_rad: 0.0,
        stiffness_nm_per_rad: 20.0,
        damping_nm_s_per_rad: 0.5,
    };
    let drives: Vec<Box<dyn rtobd::sim::drive::SimDrive + Send>> = [(1u8, Some(hand)), (2u8, None)]
        .into_iter()
        .map(|(node, hand)| {
            let mut c = SimCia402Config::new(NodeId::new(node).unwrap(), PlantConfig::new(j));
            c.nominal = NominalParams::paper_default();
            c.environment = Environment {
                hand,
                ..Default::default()
            };
            Box::new(SimCia402Drive::new(c).unwrap()) as Box<dyn rtobd::sim::drive::SimDrive + Send>
        })
        .collect();
    let mut bus = SimBus::new(SimBusMode::Lockstep, drives);
    for node in [1, 2] {
        bring_up_cia402(&mut bus, &startup(node), 50_000_000)
            .expect("drive accepts the start-up plan");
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
    let controller = Controller::new(
        &[spec, spec],
        &[pair],
        StopSpec {
            damping_nm_s_per_rad: 1e-3,
            stop_cycles: 50,
        },
        50,
    );
    let incr = f64::from(j.encoder_pulses_per_rev) / std::f64::consts::TAU;
    let rated_mnm = (j.rated_torque_motor_nm() * 1000.0).round() as u32;
    let limits = AxisLimits {
        position_min_rad: -1000.0,
        position_max_rad: 1000.0,
        velocity_max_rad_s: 400.0,
        max_position_jump_rad: 1.0,
        feedback_missing_cycles: 3,
    };
    let host = |node: u8| {
        AnyDrive::Cia402(
            Cia402CstDrive::new(NodeId::new(node).unwrap(), incr, rated_mnm, 0.6).unwrap(),
        )
    };
    let (ctx, crx) = bounded(16);
    let (etx, erx) = bounded(256);
    let config = CycleConfig {
        period_ns: 1_000_000,
        receive_window_ns: 500_000,
        host_node: HOST_NODE,
        host_heartbeat_period_ns: 50_000_000,
        drive_heartbeat_timeout_ns: 150_000_000,
        status_every: 100,
        overrun_storm: 50,
        drive_clock: rtobd::drive::DriveClock::Wall,
    };
    let cycle = Cycle::new(
        bus,
        NoTelemetry,
        config,
        vec![(host(1), limits), (host(2), limits)],
        controller,
        crx,
        etx,
    );
    Rig {
        cycle,
        commands: ctx,
        events: erx,
    }
}

impl Rig {
    fn run(&mut self, cycles: usize) {
        for _ in 0..cycles {
            self.cycle.run_once();
        }
    }
    fn events(&self) -> Vec<Event> {
        self.events.try_iter().collect()
    }
}

#[test]
fn cia402_pair_enables_tracks_faults_clears_and_shuts_down() {
    let mut r = rig();
    r.cycle.enable_drives();
    r.run(100);
    for i in 0..2 {
        let t = r.cycle.bus.truth(i).unwrap();
        assert!(t.enabled && !t.fault, "drive {i} enabled: {t:?}");
    }
    assert!(
        !r.cycle.latch().is_faulted(),
        "no fault at start: {}",
        rtobd::rt::describe_faults(r.cycle.latch().flags())
    );

    // Bilateral for 2 s: the slave follows the hand-driven master through the bus.
    r.commands.send(Command::SetMode(Mode::Bilateral)).unwrap();
    let mut worst = 0.0f64;
    for k in 0..2000 {
        r.cycle.run_once();
        if k > 500 {
            let (m, s) = (
                r.cycle.bus.truth(0).unwrap().plant,
                r.cycle.bus.truth(1).unwrap().plant,
            );
            worst = worst.max((m.theta_rad - s.theta_rad).abs());
        }
    }
    let m = r.cycle.bus.truth(0).unwrap().plant;
    assert!(
        m.theta_rad.abs() > 1.0,
        "the hand moved the master: {}",
        m.theta_rad
    );
    assert!(
        worst / 80.0 < 2e-3,
        "tracking over CAN: worst {} rad at the link",
        worst / 80.0
    );
    assert_eq!(r.cycle.mode(), Mode::Bilateral);
    assert!(
        r.cycle.stats().missed_feedback < 5,
        "missed {}",
        r.cycle.stats().missed_feedback
    );

    // Drive 2 faults (over-current EMCY): latched, safe stop, drives disabled.
    r.cycle.bus.inject_drive_fault(1, 0x2310);
    r.run(200);
    let l = *r.cycle.latch();
    assert!(
        l.flags() & fault::DRIVE_FAULT != 0,
        "{}",
        rtobd::rt::describe_faults(l.flags())
    );
    assert_eq!(l.axis_mask() & 0b10, 0b10);
    assert!(
        !r.cycle.bus.truth(0).unwrap().enabled,
        "healthy drive disabled too"
    );
    assert!(r
        .events()
        .iter()
        .any(|e| matches!(e, Event::DrivesDisabled { .. })));
    // Commands other than clear are refused while faulted.
    r.commands.send(Command::SetMode(Mode::Hold)).unwrap();
    r.run(1);
    assert!(r
        .events()
        .iter()
        .any(|e| matches!(e, Event::CommandDone { result: Err(_), .. })));

    // Clear: drives re-enable in idle with zero torque (no stale command).
    r.commands.send(Command::ClearFault).unwrap();
    r.run(100);
    let ev = r.events();
    assert!(
        !r.cycle.latch().is_faulted(),
        "{} {ev:?} {:?}",
        rtobd::rt::describe_faults(r.cycle.latch().flags()),
        r.cycle.bus.truth(1)
    );
    assert_eq!(r.cycle.mode(), Mode::Idle);
    for i in 0..2 {
        let t = r.cycle.bus.truth(i).unwrap();
        assert!(t.enabled && !t.fault, "drive {i} re-enabled: {t:?}");
        assert_eq!(
            t.applied_torque_nm, 0.0,
            "idle after clear applies no torque"
        );
    }

    // Shutdown: safe stop, then every drive disabled.
    r.cycle.safe_shutdown(500);
    for i in 0..2 {
        assert!(
            !r.cycle.bus.truth(i).unwrap().enabled,
            "drive {i} disabled after shutdown"
        );
    }
}

#[test]
fn host_injected_fault_latches_and_clears() {
    let mut r = rig();
    r.cycle.enable_drives();
    r.commands.send(Command::SetMode(Mode::Hold)).unwrap();
    r.run(200);
    r.commands.send(Command::InjectFault(fault::ESTOP)).unwrap();
    r.run(100);
    let ev = r.events();
    assert_eq!(r.cycle.latch().flags(), fault::ESTOP, "{ev:?}");
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
    assert!(!r.cycle.bus.truth(0).unwrap().enabled);
    r.commands.send(Command::ClearFault).unwrap();
    r.run(50);
    assert!(!r.cycle.latch().is_faulted() && r.cycle.mode() == Mode::Idle);
}

/// The same cycle with Damiao MIT-mode motors: enable (enter motor mode), hold, motor
/// fault in the status nibble -> latch, clear (clear-error + re-enter), zero torque.
#[test]
fn mit_pair_enables_holds_faults_and_clears() {
    use rtobd::drive::mit::{MitDrive, MitFlavor, MitLimits};
    use rtobd::sim::drive::{SimMitConfig, SimMitDrive};
    // Link mounted vertical (offset pi/2): at rest it does not fall in idle, and motion
    // stays inside the MIT position range (+-12.5 rad).
    let mut j = joint();
    j.link.angle_offset_rad = std::f64::consts::FRAC_PI_2;
    let drives: Vec<Box<dyn rtobd::sim::drive::SimDrive + Send>> = [1u8, 2]
        .into_iter()
        .map(|id| {
            let plant = PlantConfig::new(j);
            let mut c = SimMitConfig::new(
                MitFlavor::Damiao,
                id,
                0x10 + u16::from(id),
                MitLimits::DM_J4310,
                plant,
            );
            c.nominal = NominalParams::paper_default();
            Box::new(SimMitDrive::new(c).unwrap()) as Box<dyn rtobd::sim::drive::SimDrive + Send>
        })
        .collect();
    let bus = SimBus::new(SimBusMode::Lockstep, drives);
    let observer = ObserverConfig {
        period_s: 1e-3,
        velocity_cutoff_rad_s: 6283.0,
        dob_cutoff_rad_s: 188.5,
        rtob_cutoff_rad_s: 188.5,
        discretization: Discretization::ZeroOrderHold,
    };
    let spec = exact_axis_spec(&j, observer);
    let controller = Controller::new(
        &[spec, spec],
        &[],
        StopSpec {
            damping_nm_s_per_rad: 1e-3,
            stop_cycles: 50,
        },
        50,
    );
    let limits = AxisLimits {
        position_min_rad: -12.0,
        position_max_rad: 12.0,
        velocity_max_rad_s: 25.0,
        max_position_jump_rad: 1.0,
        feedback_missing_cycles: 3,
    };
    let host = |id: u8| {
        AnyDrive::Mit(
            MitDrive::new(
                MitFlavor::Damiao,
                id,
                0x10 + u16::from(id),
                MitLimits::DM_J4310,
                0.6,
            )
            .unwrap(),
        )
    };
    let (ctx, crx) = bounded(16);
    let (etx, erx) = bounded(256);
    let config = CycleConfig {
        period_ns: 1_000_000,
        receive_window_ns: 500_000,
        host_node: HOST_NODE,
        host_heartbeat_period_ns: 50_000_000,
        drive_heartbeat_timeout_ns: 150_000_000,
        status_every: 100,
        overrun_storm: 50,
        drive_clock: rtobd::drive::DriveClock::Wall,
    };
    let cycle = Cycle::new(
        bus,
        NoTelemetry,
        config,
        vec![(host(1), limits), (host(2), limits)],
        controller,
        crx,
        etx,
    );
    let mut r = Rig {
        cycle,
        commands: ctx,
        events: erx,
    };
    r.cycle.enable_drives();
    r.commands.send(Command::SetMode(Mode::Hold)).unwrap();
    r.run(300);
    assert!(
        !r.cycle.latch().is_faulted(),
        "{} {:?}",
        rtobd::rt::describe_faults(r.cycle.latch().flags()),
        r.events()
    );
    for i in 0..2 {
        assert!(
            r.cycle.bus.truth(i).unwrap().enabled,
            "motor {i} in motor mode"
        );
    }
    assert!(
        r.cycle.stats().missed_feedback <= 2,
        "one reply per command: missed {}",
        r.cycle.stats().missed_feedback
    );
    r.cycle.bus.inject_drive_fault(0, 0x2310);
    r.run(100);
    assert!(
        r.cycle.latch().flags() & fault::DRIVE_FAULT != 0,
        "{}",
        rtobd::rt::describe_faults(r.cycle.latch().flags())
    );
    assert!(
        !r.cycle.bus.truth(1).unwrap().enabled,
        "the healthy motor left motor mode too"
    );
    r.commands.send(Command::ClearFault).unwrap();
    r.run(300);
    assert!(
        !r.cycle.latch().is_faulted(),
        "{}",
        rtobd::rt::describe_faults(r.cycle.latch().flags())
    );
    // "Zero" on the MIT wire is not zero: 12 bits over +-10 N*m, truncated, put 0 N*m at
    // code 2047 = -2.44 mN*m. The residual must stay within that one quantum.
    let quantum = 20.0 / 4095.0;
    for i in 0..2 {
        let t = r.cycle.bus.truth(i).unwrap();
        assert!(
            t.enabled && t.applied_torque_nm.abs() <= quantum,
            "motor {i} back, idle, zero torque: {t:?}"
        );
    }
    r.cycle.safe_shutdown(300);
    assert!(!r.cycle.bus.truth(0).unwrap().enabled && !r.cycle.bus.truth(1).unwrap().enabled);
}

/// Bus-off: latched as a fault, the controller recovered without a restart, and the
/// fault clears once the bus carries frames again.
#[test]
fn bus_off_latches_recovers_and_clears() {
    let mut r = rig();
    r.cycle.enable_drives();
    r.commands.send(Command::SetMode(Mode::Hold)).unwrap();
    r.run(200);
    let e = rtobd::bus::decode_error_frame(0x2000_0040, &[0; 8]).unwrap();
    r.cycle.bus.inject_error(e);
    r.run(100);
    assert!(
        r.cycle.latch().flags() & fault::BUS_OFF != 0,
        "{}",
        rtobd::rt::describe_faults(r.cycle.latch().flags())
    );
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
    r.commands.send(Command::ClearFault).unwrap();
    r.run(200);
    assert!(
        !r.cycle.latch().is_faulted(),
        "{}",
        rtobd::rt::describe_faults(r.cycle.latch().flags())
    );
    for i in 0..2 {
        assert!(
            r.cycle.bus.truth(i).unwrap().enabled,
            "drive {i} back after bus-off"
        );
    }
}
