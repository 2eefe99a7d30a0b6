//! Every fault the cycle latches, injected where it happens, at the bus (a drive that
//! stops answering, an encoder that jumps, a send that fails, a loop that wakes late
//! every cycle, a drive that never enables) or in the joint's motion (a position or speed
//! past its limit), over the simulated CiA 402 pair in lockstep. Each test asserts the
//! flag, the safe state (every drive disabled, mode fault-stop) and how many cycles the
//! reaction took, against the bound the configuration sets.

use rtobd::bus::{BusEvent, BusReceiveError, BusSendError, BusSet, SimBus, SimBusMode};
use rtobd::drive::CanFrame;
use rtobd::rt::{describe_faults, fault, Command, Mode, NoTelemetry};
use rtobd::testing::{Rig, RigBuilder};

/// What the bus does wrong, from the cycle it is armed.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Injection {
    None,
    /// Nothing from this node reaches the host (TPDOs, heartbeat, EMCY).
    Silent(u8),
    /// This node's heartbeats (0x700 + node) do not reach the host; the rest does.
    HeartbeatSilent(u8),
    /// The node's position (TPDO1 bytes 4..8) reads this many increments off.
    PositionOffset(u8, i32),
    /// Every send fails (a full or down interface).
    SendFails,
    /// Every wake-up is this many ns late.
    WakeLate(u64),
    /// The node's controlwords never reach it (RPDO1 0x200 + node dropped).
    CommandsLost(u8),
    /// The node's TPDO1 (statusword, torque, position) arrives cut to 4 bytes.
    ShortFeedback(u8),
    /// The node's TPDO1 statusword reads this value (the drive left its state).
    Statusword(u8, u16),
    /// One EMCY from the node (over-current, 0x2310) arrives with the next frames.
    Emcy(u8),
    /// One error frame: the controller went error-passive (receive and transmit
    /// counters 128), the bus itself still carrying frames.
    ErrorPassive,
    /// The interface is down: sends fail (ENETDOWN) and nothing arrives.
    InterfaceDown,
}

struct FaultBus {
    inner: SimBus,
    injection: Injection,
}

fn node_of(id: u32) -> u8 {
    (id & 0x7F) as u8
}

/// Wraps a single-bus [`SimBus`] (bus 0).
impl BusSet for FaultBus {
    fn bus_count(&self) -> usize {
        self.inner.bus_count()
    }
    fn with_bus(&mut self, bus: usize, job: &mut dyn FnMut(&mut dyn rtobd::bus::CanBus)) {
        self.inner.with_bus(bus, job)
    }
    fn send(&mut self, bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        match self.injection {
            Injection::SendFails => (0, Err(BusSendError::BusOff)),
            Injection::InterfaceDown => (0, Err(BusSendError::InterfaceDown)),
            Injection::CommandsLost(n) => {
                let kept: Vec<CanFrame> = frames
                    .iter()
                    .filter(|f| f.id() != 0x200 + u32::from(n))
                    .copied()
                    .collect();
                let (_, r) = self.inner.send(bus, &kept);
                (frames.len(), r)
            }
            _ => self.inner.send(bus, frames),
        }
    }

    fn receive(
        &mut self,
        bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError> {
        match self.injection {
            Injection::Emcy(n) => {
                self.injection = Injection::None;
                let emcy =
                    CanFrame::new(0x80 + u32::from(n), &[0x10, 0x23, 0x02, 0, 0, 0, 0, 0]).unwrap();
                return Ok(Some(BusEvent::Frame(rtobd::bus::RxFrame {
                    frame: emcy,
                    timestamp_ns: self.inner.now_ns(),
                })));
            }
            Injection::ErrorPassive => {
                self.injection = Injection::None;
                // CAN_ERR_CRTL with RX and TX passive, counters 128 / 128.
                let e =
                    rtobd::bus::decode_error_frame(0x2000_0004, &[0, 0x30, 0, 0, 0, 0, 128, 128])
                        .unwrap();
                return Ok(Some(BusEvent::Error(e)));
            }
            Injection::InterfaceDown => {
                self.inner.sleep_until(deadline_ns);
                return Ok(None);
            }
            _ => {}
        }
        loop {
            match self.inner.receive(bus, deadline_ns)? {
                Some(BusEvent::Frame(f))
                    if self.injection == Injection::Silent(node_of(f.frame.id()))
                        || (self.injection
                            == Injection::HeartbeatSilent(node_of(f.frame.id()))
                            && f.frame.id() & 0x780 == 0x700) =>
                {
                    continue
                }
                Some(BusEvent::Frame(mut f)) => {
                    let tpdo1_of = |n: u8| f.frame.id() == 0x180 + u32::from(n);
                    match self.injection {
                        Injection::ShortFeedback(n) if tpdo1_of(n) => {
                            f.frame = CanFrame::new(f.frame.id(), &f.frame.data()[..4]).unwrap();
                        }
                        Injection::Statusword(n, sw) if tpdo1_of(n) => {
                            let mut b = [0u8; 8];
                            b.copy_from_slice(f.frame.data());
                            b[..2].copy_from_slice(&sw.to_le_bytes());
                            f.frame = CanFrame::new(f.frame.id(), &b).unwrap();
                        }
                        _ => {}
                    }
                    if let Injection::PositionOffset(n, counts) = self.injection {
                        if f.frame.id() == 0x180 + u32::from(n) && f.frame.data().len() == 8 {
                            let d = f.frame.data();
                            let p = i32::from_le_bytes([d[4], d[5], d[6], d[7]]) + counts;
                            let mut b = [0u8; 8];
                            b.copy_from_slice(d);
                            b[4..8].copy_from_slice(&p.to_le_bytes());
                            f.frame = CanFrame::new(f.frame.id(), &b).unwrap();
                        }
                    }
                    return Ok(Some(BusEvent::Frame(f)));
                }
                other => return Ok(other),
            }
        }
    }

    fn now_ns(&self) -> u64 {
        self.inner.now_ns()
    }

    fn sleep_until(&mut self, t_ns: u64) {
        match self.injection {
            Injection::WakeLate(late) => self.inner.sleep_until(t_ns + late),
            _ => self.inner.sleep_until(t_ns),
        }
    }
}

/// The pair, enabled and in hold for 0.3 s.
fn rig_with(edit: impl FnOnce(&mut RigBuilder)) -> Rig<FaultBus, NoTelemetry> {
    let mut b = RigBuilder::cia402(&[1, 2]).pair();
    edit(&mut b);
    let bus = FaultBus {
        inner: SimBus::new(SimBusMode::Lockstep, b.sim_drives()),
        injection: Injection::None,
    };
    let mut r = b.build(bus, NoTelemetry);
    r.cycle.enable_drives();
    r.run(300);
    r.send(Command::SetMode(Mode::Hold));
    r.run(300);
    assert!(
        !r.cycle.latch().is_faulted(),
        "healthy before the injection: {}",
        describe_faults(r.cycle.latch().flags())
    );
    r
}

fn rig() -> Rig<FaultBus, NoTelemetry> {
    rig_with(|_| {})
}

/// Run until `flag` latches (at most `max` cycles); the cycles it took.
fn cycles_until(r: &mut Rig<FaultBus, NoTelemetry>, flag: u32, max: usize) -> usize {
    for k in 1..=max {
        r.cycle.run_once();
        if r.cycle.latch().flags() & flag != 0 {
            return k;
        }
    }
    panic!(
        "{} not latched within {max} cycles (latched: {})",
        describe_faults(flag),
        describe_faults(r.cycle.latch().flags())
    );
}

/// The safe state: fault-stop, and within the stop's length every drive disabled.
fn assert_safe_state(r: &mut Rig<FaultBus, NoTelemetry>) {
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
    r.cycle.bus.injection = Injection::None;
    r.run(1000);
    for i in 0..2 {
        assert!(
            !r.cycle.bus.inner.truth(i).unwrap().enabled,
            "drive {i} disabled after the fault"
        );
    }
}

#[test]
fn a_drive_that_stops_answering_is_feedback_lost() {
    let mut r = rig();
    let missing_allowed = RigBuilder::cia402(&[1]).limits.feedback_missing_cycles as usize;
    r.cycle.bus.injection = Injection::Silent(2);
    let k = cycles_until(&mut r, fault::FEEDBACK_LOST, 50);
    assert_eq!(
        k, missing_allowed,
        "feedback lost after {missing_allowed} silent cycles"
    );
    assert_ne!(r.cycle.latch().axis_mask() & 0b10, 0, "axis 1 named");
    assert_safe_state(&mut r);
}

#[test]
fn a_drive_whose_heartbeat_stops_is_heartbeat_lost_and_cannot_be_cleared_meanwhile() {
    let mut r = rig();
    let timeout_ms = RigBuilder::cia402(&[1]).drive_heartbeat_timeout_ms as usize;
    r.cycle.bus.injection = Injection::HeartbeatSilent(1);
    let k = cycles_until(&mut r, fault::HEARTBEAT_LOST, 1000);
    // Lost once no heartbeat came for the timeout; the last one came up to one producer
    // period (50 ms in the rig) before the silence began.
    assert!(
        (timeout_ms - 50..=timeout_ms + 1).contains(&k),
        "heartbeat lost {k} cycles after it stopped (timeout {timeout_ms} ms)"
    );
    r.run(1000);
    r.send(Command::ClearFault);
    r.run(1);
    assert!(
        r.cycle.latch().is_faulted(),
        "refused while the heartbeat is missing"
    );
    assert_safe_state(&mut r);
}

#[test]
fn an_encoder_jump_is_a_position_jump_in_the_cycle_it_arrives() {
    let mut r = rig_with(|b| b.limits.max_position_jump_rad = 0.5);
    // 500 000 increments, half a turn at the rig's encoder: about 3 rad in one period.
    r.cycle.bus.injection = Injection::PositionOffset(1, 500_000);
    let k = cycles_until(&mut r, fault::POSITION_JUMP, 5);
    assert_eq!(k, 1);
    assert_safe_state(&mut r);
}

#[test]
fn failed_sends_latch_send_failed() {
    let mut r = rig();
    r.cycle.bus.injection = Injection::SendFails;
    let k = cycles_until(&mut r, fault::SEND_FAILED, 100);
    assert!(k <= 10, "send failed latched after {k} cycles");
    assert_safe_state(&mut r);
}

#[test]
fn waking_late_every_cycle_is_an_overrun_storm() {
    let mut r = rig_with(|b| b.overrun_storm = 20);
    let period_ns = RigBuilder::cia402(&[1]).period_us * 1000;
    r.cycle.bus.injection = Injection::WakeLate(2 * period_ns);
    let k = cycles_until(&mut r, fault::OVERRUN_STORM, 200);
    assert_eq!(k, 20, "after overrun-storm-cycles overruns in a row");
    assert_safe_state(&mut r);
}

#[test]
fn a_drive_that_never_enables_is_an_enable_timeout() {
    let mut b = RigBuilder::cia402(&[1, 2]).pair();
    b.sdo_timeout_ns = 50_000_000;
    let bus = FaultBus {
        inner: SimBus::new(SimBusMode::Lockstep, b.sim_drives()),
        injection: Injection::CommandsLost(2),
    };
    let mut r = b.build(bus, NoTelemetry);
    r.cycle.enable_drives();
    // The enable grace is 3 s: at 1 kHz, 3000 cycles.
    let k = cycles_until(&mut r, fault::ENABLE_TIMEOUT, 4000);
    assert!(
        (2990..=3010).contains(&k),
        "enable timeout after {k} cycles"
    );
    r.cycle.bus.injection = Injection::None;
    r.run(1000);
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
}

#[test]
fn moving_past_the_position_and_velocity_limits_latches_them() {
    // Identify at 300 rad/s with the velocity limit at 200 rad/s.
    let mut r = rig_with(|b| {
        b.limits.velocity_max_rad_s = 200.0;
    });
    r.identify(0, 300.0);
    cycles_until(&mut r, fault::LIMIT_VELOCITY, 5000);
    let omega = r.cycle.bus.inner.truth(0).unwrap().plant.omega_rad_s;
    assert!(
        (200.0..230.0).contains(&omega),
        "latched at {omega} rad/s, limit 200 rad/s"
    );
    assert_safe_state(&mut r);

    let mut r = rig_with(|b| {
        b.limits.position_max_rad = 1.0;
    });
    r.identify(0, 40.0);
    // Latched in the sample that first lies past the limit: the joint is at most one
    // period's travel (40 rad/s x 1 ms) beyond it.
    cycles_until(&mut r, fault::LIMIT_POSITION, 5000);
    let theta = r.cycle.bus.inner.truth(0).unwrap().plant.theta_rad;
    assert!(
        (1.0..1.0 + 2.0 * 40.0 * 1e-3).contains(&theta),
        "latched at {theta} rad, limit 1 rad"
    );
    assert_safe_state(&mut r);
}

#[test]
fn short_feedback_frames_are_refused_and_become_feedback_lost() {
    let mut r = rig();
    let missing_allowed = RigBuilder::cia402(&[1]).limits.feedback_missing_cycles as usize;
    r.cycle.bus.injection = Injection::ShortFeedback(2);
    let k = cycles_until(&mut r, fault::FEEDBACK_LOST, 50);
    assert_eq!(k, missing_allowed, "the cut frames count as no feedback");
    assert_safe_state(&mut r);
}

#[test]
fn a_drive_that_leaves_operation_enabled_stops_everything() {
    let mut r = rig();
    // Switch on disabled (bit 6), no fault bit: the drive dropped out on its own.
    r.cycle.bus.injection = Injection::Statusword(2, 0x0040);
    let k = cycles_until(&mut r, fault::DRIVE_DISABLED, 100);
    assert_eq!(k, 1, "in the cycle its statusword arrives");
    assert_ne!(r.cycle.latch().axis_mask() & 0b10, 0, "axis 1 named");
    assert_safe_state(&mut r);
}

#[test]
fn an_emcy_is_a_drive_fault_in_the_cycle_it_arrives() {
    let mut r = rig();
    r.cycle.bus.injection = Injection::Emcy(1);
    let k = cycles_until(&mut r, fault::DRIVE_FAULT, 5);
    assert_eq!(k, 1);
    assert_safe_state(&mut r);
}

#[test]
fn an_error_passive_controller_is_reported_and_does_not_stop_the_loop() {
    let mut r = rig();
    r.events();
    r.cycle.bus.injection = Injection::ErrorPassive;
    r.run(500);
    assert!(
        !r.cycle.latch().is_faulted(),
        "{}",
        describe_faults(r.cycle.latch().flags())
    );
    let events = r.events();
    assert!(
        events
            .iter()
            .any(|e| matches!(e, rtobd::rt::Event::BusError { .. })),
        "{events:?}"
    );
}

#[test]
fn an_interface_that_goes_down_and_comes_back() {
    let mut r = rig();
    r.cycle.bus.injection = Injection::InterfaceDown;
    // Nothing arrives and nothing leaves: feedback lost and send failed, both within
    // `feedback-missing-cycles` (3) cycles.
    let k = cycles_until(&mut r, fault::SEND_FAILED, 50);
    assert!(k <= 3, "send failed after {k} cycles");
    assert_ne!(r.cycle.latch().flags() & fault::FEEDBACK_LOST, 0);
    r.run(1000);
    assert_eq!(r.cycle.mode(), Mode::FaultStop);
    // Back: clear-fault is accepted and the drives come back in hold.
    r.cycle.bus.injection = Injection::None;
    r.run(200);
    r.send(Command::ClearFault);
    r.run(500);
    assert!(
        !r.cycle.latch().is_faulted(),
        "{}",
        describe_faults(r.cycle.latch().flags())
    );
    assert_eq!(r.cycle.mode(), Mode::Hold);
}
