//! The real-time cycle end to end over the in-process simulated bus, CiA 402 drives:
//! SDO start-up, enable, bilateral torque exchange at 1 kHz, drive fault (EMCY), latch,
//! clear, re-enable without a stale command, safe shutdown. Lockstep: deterministic.

use rtobd::bus::SimBus;
use rtobd::model::JointParams;
use rtobd::rt::{fault, AxisLimits, Command, Event, Mode, NoTelemetry};
use rtobd::sim::{Environment, Hand};
use rtobd::testing::RigBuilder;

type Rig = rtobd::testing::Rig<SimBus, NoTelemetry>;

fn joint() -> JointParams {
    rtobd::testing::varied_joint()
}

/// Two drives, a bilateral pair; an operator's hand moves the master.
fn rig() -> Rig {
    rig_builder().build_sim(NoTelemetry)
}

/// [`rig`]'s builder.
fn rig_builder() -> RigBuilder {
    let hand = Hand {
        start_s: 0.0,
        amplitude_rad: 0.2,
        frequency_hz: 0.5,
        offset_rad: 0.0,
        stiffness_nm_per_rad: 20.0,
        damping_nm_s_per_rad: 0.5,
    };
    let mut b = RigBuilder::cia402(&[1, 2]).pair().environment(
        0,
        Environment {
            hand: Some(hand),
            ..Default::default()
        },
    );
    b.limits = AxisLimits {
        current_limit_a: 5.0,
        torque_limit_nm: 1.2,
        position_min_rad: -1000.0,
        position_max_rad: 1000.0,
        velocity_max_rad_s: 400.0,
        max_position_jump_rad: 1.0,
        feedback_missing_cycles: 3,
    };
    b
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
    r.send(Command::SetMode(Mode::Bilateral));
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
    r.send(Command::SetMode(Mode::Hold));
    r.run(1);
    assert!(r
        .events()
        .iter()
        .any(|e| matches!(e, Event::CommandDone { result: Err(_), .. })));

    // Clear: drives re-enable in hold (no stale command: what they apply is the hold law
    // at the present state, gravity compensation, not the bilateral command of before).
    r.send(Command::ClearFault);
    r.run(100);
    let ev = r.events();
    assert!(
        !r.cycle.latch().is_faulted(),
        "{} {ev:?} {:?}",
        rtobd::rt::describe_faults(r.cycle.latch().flags()),
        r.cycle.bus.truth(1)
    );
    assert_eq!(r.cycle.mode(), Mode::Hold);
    for i in 0..2 {
        let t = r.cycle.bus.truth(i).unwrap();
        assert!(t.enabled && !t.fault, "drive {i} re-enabled: {t:?}");
    }
    // The slave (no hand on it) at rest: it applies its gravity torque, within the
    // friction compensation and damping.
    let t = r.cycle.bus.truth(1).unwrap();
    assert!(
        (t.applied_torque_nm - t.plant.gravity_nm).abs() < joint().friction.static_nm,
        "hold after clear applies gravity: {t:?}"
    );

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
    r.send(Command::SetMode(Mode::Hold));
    r.run(200);
    r.send(Command::InjectFault(fault::ESTOP));
    r.run(100);
    let ev = r.events();
    assert_eq!(r.cycle.latch().flags(), fault::ESTOP, "{ev:?}");
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
    assert!(!r.cycle.bus.truth(0).unwrap().enabled);
    r.send(Command::ClearFault);
    r.run(50);
    assert!(!r.cycle.latch().is_faulted() && r.cycle.mode() == Mode::Hold);
}

/// A fault clear re-enables the drives in hold, not in zero torque: the simulated holding
/// brake held the joint through the stop with its link horizontal (gravity at its peak,
/// about 8 % of rated at the motor, more than static friction), and the brake releases at
/// the enable. In zero torque the joint would fall at once.
#[test]
fn a_fault_clear_re_enables_in_hold_so_a_braked_joint_under_gravity_stays_put() {
    let mut b = RigBuilder::cia402(&[1]);
    b.holding_brake = true;
    let mut r = b.build_sim(NoTelemetry);
    let j = joint();
    assert!(
        j.gravity_motor_nm(0.0) > j.friction.static_nm,
        "the joint would fall"
    );
    r.cycle.enable_drives();
    r.send(Command::SetMode(Mode::Hold));
    r.run(500);
    r.send(Command::EStop);
    r.run(500);
    let t = r.cycle.bus.truth(0).unwrap();
    assert!(
        !t.enabled && t.plant.brake_nm != 0.0,
        "stopped on its brake: {t:?}"
    );
    let braked_rad = j.load_angle_rad(t.plant.theta_rad);
    r.send(Command::ClearFault);
    let mut worst_rad = 0.0f64;
    for _ in 0..2000 {
        r.cycle.run_once();
        let theta_rad = j.load_angle_rad(r.cycle.bus.truth(0).unwrap().plant.theta_rad);
        worst_rad = worst_rad.max((theta_rad - braked_rad).abs());
    }
    let t = r.cycle.bus.truth(0).unwrap();
    assert!(
        t.enabled && t.plant.brake_nm == 0.0,
        "brake released: {t:?}"
    );
    // Hold's gravity model is exact here: 9 urad at the link was seen. Re-enabled in zero
    // torque, the joint fell 1.9 rad in these 2 s.
    assert!(
        worst_rad < 1e-3,
        "moved {worst_rad} rad at the link after the clear"
    );
    assert!(!r.cycle.latch().is_faulted() && r.cycle.mode() == Mode::Hold);
}

/// The same cycle with Damiao MIT-mode motors: enable (enter motor mode), hold, motor
/// fault in the status nibble -> latch, clear (clear-error + re-enter), hold.
#[test]
fn mit_pair_enables_holds_faults_and_clears() {
    // Link mounted vertical (offset pi/2): at rest it does not fall in idle, and motion
    // stays inside the MIT position range (+-12.5 rad).
    let mut j = joint();
    j.link.angle_offset_rad = std::f64::consts::FRAC_PI_2;
    let mut b = RigBuilder::mit_damiao(&[1, 2]);
    b.joint = j;
    b.limits = AxisLimits {
        current_limit_a: 5.0,
        torque_limit_nm: 1.2,
        position_min_rad: -12.0,
        position_max_rad: 12.0,
        velocity_max_rad_s: 25.0,
        max_position_jump_rad: 1.0,
        feedback_missing_cycles: 3,
    };
    let mut r = b.build_sim(NoTelemetry);
    r.cycle.enable_drives();
    r.send(Command::SetMode(Mode::Hold));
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
    r.send(Command::ClearFault);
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
            "motor {i} back in hold: at rest, link upright, no gravity to hold: {t:?}"
        );
    }
    r.cycle.safe_shutdown(300);
    assert!(!r.cycle.bus.truth(0).unwrap().enabled && !r.cycle.bus.truth(1).unwrap().enabled);
}

/// Bus-off: latched as a fault, recovery requested from outside the loop, the controller
/// restarted without restarting the process, and the fault clears once the bus carries
/// frames again.
#[test]
fn bus_off_latches_recovers_and_clears() {
    let mut r = rig();
    r.cycle.enable_drives();
    r.send(Command::SetMode(Mode::Hold));
    r.run(200);
    r.events();
    let e = rtobd::bus::decode_error_frame(0x2000_0040, &[0; 8]).unwrap();
    r.cycle.bus.inject_error(0, e);
    r.run(100);
    assert!(
        r.cycle.latch().flags() & fault::BUS_OFF != 0,
        "{}",
        rtobd::rt::describe_faults(r.cycle.latch().flags())
    );
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
    // The loop asks for the restart (it does none itself: netlink is not real-time);
    // the owner of the bus, here the test as the daemon's main thread, restarts it.
    let requests = r
        .events()
        .into_iter()
        .filter(|e| matches!(e, Event::BusOffRecoveryRequested { .. }))
        .count();
    assert_eq!(requests, 1, "once at bus-off, not every cycle");
    r.run(1000);
    assert!(
        r.events()
            .iter()
            .any(|e| matches!(e, Event::BusOffRecoveryRequested { .. })),
        "asked again a second later"
    );
    r.cycle.bus.recover(0);
    r.run(10);
    r.send(Command::ClearFault);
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

/// A command that reaches the loop after its deadline is refused and does not run (the
/// control socket has told its client so); an e-stop is never refused, late or not, and
/// one down the e-stop line latches on the next cycle and is acknowledged.
#[test]
fn expired_commands_do_not_run_and_estops_always_latch() {
    use rtobd::rt::{CommandRefusal, CommandRequest, EStopLine};
    let mut r = rig();
    r.cycle.enable_drives();
    r.run(100);
    let past = Some(rtobd::bus::monotonic_now_ns() - 1);
    r.commands
        .send(CommandRequest {
            id: 7,
            command: Command::SetMode(Mode::Hold),
            expires_at_ns: past,
        })
        .unwrap();
    r.run(1);
    assert_eq!(
        r.cycle.mode(),
        Mode::Idle,
        "the expired mode change did not run"
    );
    assert!(r.events().iter().any(|e| matches!(
        e,
        Event::CommandDone {
            id: 7,
            result: Err(CommandRefusal::Expired),
            ..
        }
    )));
    let line = std::sync::Arc::new(EStopLine::default());
    r.cycle.use_estop_line(line.clone());
    let n = line.request();
    assert!(!line.acknowledged(n));
    r.run(1);
    assert!(line.acknowledged(n), "acknowledged by the next cycle");
    assert_eq!(r.cycle.latch().flags() & fault::ESTOP, fault::ESTOP);
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
    // Cleared, then an e-stop long past its deadline still latches.
    r.run(500);
    r.send(Command::ClearFault);
    r.run(100);
    assert!(!r.cycle.latch().is_faulted());
    r.commands
        .send(CommandRequest {
            id: 8,
            command: Command::EStop,
            expires_at_ns: past,
        })
        .unwrap();
    r.run(1);
    assert_eq!(r.cycle.latch().flags() & fault::ESTOP, fault::ESTOP);
    assert!(r.events().iter().any(|e| matches!(
        e,
        Event::CommandDone {
            id: 8,
            result: Ok(()),
            ..
        }
    )));
}

/// A drive that takes 300 ms to boot after the reset is waited for (its boot-up message),
/// though each SDO may take only 50 ms: without the wait the first SDO of the plan would
/// time out against the initialising drive. A drive that never boots within the bound is
/// a clear error.
#[test]
fn bring_up_waits_for_a_slow_drive_to_boot_and_bounds_the_wait() {
    use rtobd::bus::CanBus;
    use rtobd::rt::bringup::{bring_up_cia402, BringupError};
    let mut b = RigBuilder::cia402(&[1]);
    b.boot_time_us = 300_000;
    let mut sim = SimBus::new(rtobd::bus::SimBusMode::Lockstep, b.sim_drives());
    let mut bus = sim.port(0);
    // Powered on now: still initialising when the bring-up starts.
    bus.sleep_until(1_000_000);
    let t0 = bus.now_ns();
    bring_up_cia402(&mut bus, &b.startup(1), b.sdo_timeout_ns).unwrap();
    let waited_ns = bus.now_ns() - t0;
    assert!(
        (300_000_000..400_000_000).contains(&waited_ns),
        "waited {waited_ns} ns for the 300 ms boot, then configured"
    );
    let mut r = b.build_sim(NoTelemetry);
    r.cycle.enable_drives();
    r.run(200);
    assert!(
        r.cycle.bus.truth(0).unwrap().enabled,
        "configured and enabled"
    );

    b.boot_timeout_ms = 100;
    let mut sim = SimBus::new(rtobd::bus::SimBusMode::Lockstep, b.sim_drives());
    assert_eq!(
        bring_up_cia402(&mut sim.port(0), &b.startup(1), b.sdo_timeout_ns),
        Err(BringupError::NoBootUp(100))
    );
}

/// How the operator works the clutch in [`clutch_case`].
#[derive(Clone, Copy, PartialEq)]
enum ClutchInput {
    /// `Command::Clutch`, what `rtobctl clutch on|off` sends.
    Command,
    /// The pedal: bit 2 of byte 0 of frame 0x18A (a CiA 401 module's TPDO1), sent every
    /// 10 cycles (10 ms), 100 ms timeout.
    Pedal,
}

const PEDAL: rtobd::control::PedalInput = rtobd::control::PedalInput {
    can_id: 0x18A,
    byte: 0,
    bit: 2,
    pressed_when_set: true,
    timeout_ns: 100_000_000,
};

/// The rig with `input`; the pedal reports `pressed` every 10 cycles while `sending`.
struct ClutchRig {
    r: Rig,
    input: ClutchInput,
    pressed: bool,
    sending: bool,
}

impl ClutchRig {
    fn new(input: ClutchInput) -> Self {
        let mut r = if input == ClutchInput::Pedal {
            let mut b = rig_builder();
            b.clutch_pedal = Some(PEDAL);
            b.build_sim(NoTelemetry)
        } else {
            rig()
        };
        r.cycle.enable_drives();
        Self {
            r,
            input,
            pressed: false,
            sending: input == ClutchInput::Pedal,
        }
    }

    fn set(&mut self, engaged: bool) {
        match self.input {
            ClutchInput::Command => self.r.send(Command::Clutch(engaged)),
            ClutchInput::Pedal => self.pressed = engaged,
        }
    }

    fn run_once(&mut self) {
        if self.sending && self.r.cycle.stats().cycles.is_multiple_of(10) {
            let byte = if self.pressed { 0b0000_0100 } else { 0 };
            let frame = rtobd::drive::CanFrame::new(0x18A, &[byte, 0]).unwrap();
            self.r.cycle.bus.inject_frame(0, frame);
        }
        self.r.cycle.run_once();
    }

    fn run(&mut self, cycles: usize) {
        for _ in 0..cycles {
            self.run_once();
        }
    }
}

/// While the clutch is engaged the slave stays put as the hand moves the master;
/// released, the slave follows again with the offset the master gained kept, not glided
/// away. The same through `rtobctl clutch` and through the pedal.
fn clutch_case(input: ClutchInput) {
    let mut c = ClutchRig::new(input);
    c.run(100);
    c.r.send(Command::SetMode(Mode::Bilateral));
    c.run(1000);
    assert!(!c.r.cycle.clutch());
    let theta = |r: &Rig, i: usize| r.cycle.bus.truth(i).unwrap().plant.theta_rad;
    c.set(true);
    // The slave was following the hand at up to 50 rad/s: hold's damping stops it.
    c.run(300);
    assert!(c.r.cycle.clutch());
    let (m0, s0) = (theta(&c.r, 0), theta(&c.r, 1));
    let mut slave_moved = 0.0_f64;
    let mut master_moved = 0.0_f64;
    for _ in 0..1000 {
        c.run_once();
        slave_moved = slave_moved.max((theta(&c.r, 1) - s0).abs());
        master_moved = master_moved.max((theta(&c.r, 0) - m0).abs());
    }
    assert!(
        master_moved > 2.0,
        "the hand moved the master {master_moved} rad"
    );
    assert!(
        slave_moved < 0.05,
        "the clutched slave moved {slave_moved} rad"
    );
    let offset = theta(&c.r, 0) - theta(&c.r, 1);
    assert!(
        offset.abs() > 1.0,
        "the master gained an offset: {offset} rad"
    );
    c.set(false);
    let mut worst = 0.0_f64;
    for k in 0..2000 {
        c.run_once();
        if k > 200 {
            worst = worst.max((theta(&c.r, 0) - theta(&c.r, 1) - offset).abs());
        }
    }
    assert!(!c.r.cycle.clutch() && !c.r.cycle.latch().is_faulted());
    assert!(
        worst < 0.2,
        "after release the slave tracks the master with the offset kept: worst {worst} rad off"
    );
}

#[test]
fn the_clutch_holds_the_slave_while_the_master_moves_and_release_keeps_the_offset() {
    clutch_case(ClutchInput::Command);
}

#[test]
fn the_clutch_pedal_works_the_clutch() {
    clutch_case(ClutchInput::Pedal);
}

/// A pedal that falls silent engages the clutch (the slave holds), says so once, and
/// its next report applies again.
#[test]
fn a_silent_clutch_pedal_engages_the_clutch_until_it_reports_again() {
    let mut c = ClutchRig::new(ClutchInput::Pedal);
    c.run(100);
    c.r.send(Command::SetMode(Mode::Bilateral));
    c.run(500);
    assert!(!c.r.cycle.clutch(), "the pedal reports released");
    let _ = c.r.events();
    c.sending = false;
    // Last frame at most 10 cycles ago; the timeout is 100 ms (100 cycles).
    c.run(80);
    assert!(!c.r.cycle.clutch(), "within the timeout");
    c.run(40);
    assert!(c.r.cycle.clutch(), "silent: engaged");
    let silent =
        c.r.events()
            .iter()
            .filter(|e| matches!(e, rtobd::rt::Event::ClutchPedalSilent { .. }))
            .count();
    assert_eq!(silent, 1, "reported once");
    c.run(500);
    assert!(c.r.cycle.clutch() && !c.r.cycle.latch().is_faulted());
    c.sending = true;
    c.run(20);
    assert!(!c.r.cycle.clutch(), "the pedal is back, released");
}
