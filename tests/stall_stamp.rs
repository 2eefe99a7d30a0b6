//! A stall of the real-time thread after it woke and before it sent SYNC (a command being
//! handled, a preemption): the joints move meanwhile, and the sample the SYNC then takes
//! must be stamped when the SYNC left. Stamped at the wake-up instead, its motion over the
//! stall reads as one period's: a velocity the joints never had (−37 rad/s for a true
//! −1.6 was measured on the daemon before the fix, docs/reliability.md).

use rtobd::bus::{BusEvent, BusReceiveError, BusSendError, BusSet, SimBus, SimBusMode};
use rtobd::drive::CanFrame;
use rtobd::rt::NoTelemetry;
use rtobd::testing::RigBuilder;

/// Lockstep SimBus whose first receive after a chosen wake-up stalls the host for
/// `stall_ns`: the drives (and the clock) advance by it before the cycle goes on.
struct StallBus {
    inner: SimBus,
    stall_ns: u64,
    stall_at_wake: u64,
    wakes: u64,
    armed: bool,
}

/// Wraps a single-bus [`SimBus`] (bus 0).
impl BusSet for StallBus {
    fn bus_count(&self) -> usize {
        self.inner.bus_count()
    }
    fn with_bus(&mut self, bus: usize, job: &mut dyn FnMut(&mut dyn rtobd::bus::CanBus)) {
        self.inner.with_bus(bus, job)
    }
    fn send(&mut self, bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        self.inner.send(bus, frames)
    }
    fn receive(
        &mut self,
        bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError> {
        if self.armed {
            self.armed = false;
            let t = self.inner.now_ns() + self.stall_ns;
            self.inner.sleep_until(t);
        }
        self.inner.receive(bus, deadline_ns)
    }
    fn now_ns(&self) -> u64 {
        self.inner.now_ns()
    }
    fn sleep_until(&mut self, t_ns: u64) {
        self.inner.sleep_until(t_ns);
        self.wakes += 1;
        self.armed = self.wakes == self.stall_at_wake;
    }
}

#[test]
fn a_stall_before_sync_does_not_read_as_motion() {
    // The joint turns at a steady 40 rad/s under the identify mode's velocity control;
    // the command held through the stall keeps it there.
    let b = RigBuilder::cia402(&[1]);
    let period_ns = b.period_us * 1000;
    let bus = StallBus {
        inner: SimBus::new(SimBusMode::Lockstep, b.sim_drives()),
        stall_ns: 20 * period_ns,
        stall_at_wake: u64::MAX,
        wakes: 0,
        armed: false,
    };
    let mut r = b.build(bus, NoTelemetry);
    r.cycle.enable_drives();
    r.run(300);
    r.identify(0, 40.0);
    r.run(1500);
    let before = r.cycle.outputs()[0].estimate.omega_rad_s;
    let truth_before = r.cycle.bus.inner.truth(0).unwrap().plant.omega_rad_s;
    assert!((before - 40.0).abs() < 2.0, "moving at {before} rad/s");
    r.cycle.bus.stall_at_wake = r.cycle.bus.wakes + 1;
    r.run(1);
    let after = r.cycle.outputs()[0].estimate.omega_rad_s;
    let truth_after = r.cycle.bus.inner.truth(0).unwrap().plant.omega_rad_s;
    // Friction slows the joint through the stall, from 40 rad/s to `truth_after`. The
    // estimate (a low-pass of the mean speed over the sample's span, after 40 rad/s) lies
    // between the slowest and the fastest the joint really was; read over one period
    // instead, the 20 periods' motion would be about 20 times too fast.
    assert!(
        truth_after * 0.95 <= after && after <= truth_before * 1.05,
        "estimate {after} rad/s after the stall; the joint slowed from {truth_before} to \
         {truth_after}"
    );
    // The drive's SYNC watchdog (3 periods) rightly faults it over a 20-period gap; no
    // velocity or position-jump fault is read into the motion.
    let flags = r.cycle.latch().flags();
    assert_eq!(
        flags & !rtobd::rt::fault::DRIVE_FAULT,
        0,
        "{}",
        rtobd::rt::describe_faults(flags)
    );
}
