//! The real-time cycle under the conditions of a noisy host, reproduced deterministically
//! in lockstep: late wake-ups (periods skipped) and feedback frames that arrive after the
//! receive window (delivered in the next cycle). What a software-emulated VM does to the
//! vcan suite, without the VM. Identification motion must stay stable and fault-free.

#[path = "common/sim_cycle.rs"]
mod sim_cycle;

use rtobd::bus::{BusEvent, BusReceiveError, BusSendError, BusSet, SimBus, SimBusMode};
use rtobd::daemon::setup::sim_drives;
use rtobd::drive::{CanFrame, DriveClock};
use rtobd::rt::describe_faults;
use rtobd::testing::identify_commands;

/// SimBus, but a seeded fraction of received frames is held back to the next cycle, a
/// seeded fraction of wake-ups is late by 1-3 periods, and a seeded fraction of cycles
/// starts a stall of the drives' side of 1-2 cycles (everything they send meanwhile
/// arrives at once, in order, afterwards: a descheduled vcan-sim).
struct LossyBus {
    inner: SimBus,
    rng: u64,
    late_fraction: f64,
    wake_late_fraction: f64,
    stall_fraction: f64,
    stalled_cycles: u32,
    period_ns: u64,
    /// Late wake-ups leave the drives' time alone (vcan-sim's SYNC-locked clock): only
    /// the host's clock, `now_ns`, runs ahead by the lateness.
    sync_locked: bool,
    host_ahead_ns: u64,
    held: Vec<BusEvent>,
    stall_held: Vec<BusEvent>,
    release: Vec<BusEvent>,
    pub delayed: u64,
    pub late_wakes: u64,
    pub stalls: u64,
}

impl LossyBus {
    fn uniform(&mut self) -> f64 {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Wraps a single-bus [`SimBus`] (bus 0).
impl BusSet for LossyBus {
    fn bus_count(&self) -> usize {
        self.inner.bus_count()
    }
    fn with_bus(&mut self, bus: usize, job: &mut dyn FnMut(&mut dyn rtobd::bus::CanBus)) {
        self.inner.with_bus(bus, job)
    }
    fn send(&mut self, bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        // A stall ends just after the host's SYNC went out: what the drives sent during
        // it arrives inside the new SYNC's receive window, ahead of the answer to it.
        if self.stalled_cycles == 0
            && !self.stall_held.is_empty()
            && frames.iter().any(|f| f.id() == 0x80)
        {
            self.stall_held.reverse();
            self.release.append(&mut self.stall_held);
        }
        self.inner.send(bus, frames)
    }
    fn receive(
        &mut self,
        bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError> {
        if let Some(e) = self.release.pop() {
            return Ok(Some(e));
        }
        loop {
            match self.inner.receive(bus, deadline_ns)? {
                // Received frames are stamped by the host's clock.
                Some(BusEvent::Frame(mut f)) => {
                    f.timestamp_ns += self.host_ahead_ns;
                    if self.stalled_cycles > 0 {
                        self.delayed += 1;
                        self.stall_held.push(BusEvent::Frame(f));
                    } else if self.uniform() < self.late_fraction {
                        self.delayed += 1;
                        self.held.push(BusEvent::Frame(f));
                    } else {
                        return Ok(Some(BusEvent::Frame(f)));
                    }
                }
                other => return Ok(other),
            }
        }
    }
    fn now_ns(&self) -> u64 {
        self.inner.now_ns() + self.host_ahead_ns
    }
    fn sleep_until(&mut self, t_ns: u64) {
        let late = if self.uniform() < self.wake_late_fraction {
            self.late_wakes += 1;
            (1 + (self.uniform() * 3.0) as u64) * self.period_ns
        } else {
            0
        };
        if self.sync_locked {
            // The drives advance one period per SYNC; the host's clock runs ahead.
            self.host_ahead_ns += late;
            self.inner
                .sleep_until(t_ns.saturating_sub(self.host_ahead_ns - late));
        } else {
            self.inner.sleep_until(t_ns + late);
        }
        // Held frames arrive now, in their order, before anything newer.
        self.held.reverse();
        self.release.append(&mut self.held);
        self.stalled_cycles = self.stalled_cycles.saturating_sub(1);
        if self.stalled_cycles == 0
            && self.stall_held.is_empty()
            && self.uniform() < self.stall_fraction
        {
            self.stalls += 1;
            self.stalled_cycles = 1 + (self.uniform() * 2.0) as u32;
        }
    }
}

fn run(late_fraction: f64, wake_late_fraction: f64) -> (f64, u32, u64, u64, u64, f64) {
    run_with(
        late_fraction,
        wake_late_fraction,
        0.0,
        false,
        DriveClock::Wall,
    )
}

fn run_with(
    late_fraction: f64,
    wake_late_fraction: f64,
    stall_fraction: f64,
    sync_locked: bool,
    drive_clock: DriveClock,
) -> (f64, u32, u64, u64, u64, f64) {
    let mut cfg = sim_cycle::free_motion_config();
    cfg.bus.drive_clock = drive_clock;
    let bus = LossyBus {
        sync_locked,
        host_ahead_ns: 0,
        stall_fraction: 0.0,
        stalled_cycles: 0,
        stalls: 0,
        inner: SimBus::new(SimBusMode::Lockstep, sim_drives(&cfg).unwrap()),
        rng: 0x9E37_79B9_7F4A_7C15,
        late_fraction: 0.0,
        wake_late_fraction: 0.0,
        period_ns: cfg.daemon.period_ns(),
        held: Vec::new(),
        stall_held: Vec::new(),
        release: Vec::new(),
        delayed: 0,
        late_wakes: 0,
    };
    // Bring-up on a clean bus; the losses start with the cycle.
    let (mut cycle, cmd_tx, ev_rx, _) = sim_cycle::cycle_on(bus, &cfg);
    cycle.bus.late_fraction = late_fraction;
    cycle.bus.wake_late_fraction = wake_late_fraction;
    cycle.bus.stall_fraction = stall_fraction;
    cycle.enable_drives();
    for _ in 0..500 {
        cycle.run_once();
    }
    for c in identify_commands(0, 40.0) {
        cmd_tx.send(c.into()).unwrap();
    }
    let (mut speeds, mut dob) = (Vec::new(), Vec::new());
    for k in 0..3000 {
        cycle.run_once();
        if k >= 1000 {
            speeds.push(cycle.bus.inner.truth(0).unwrap().plant.omega_rad_s);
            dob.push(cycle.outputs()[0].estimate.dob_nm);
        }
    }
    drop(ev_rx);
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    let dob_mean = dob.iter().sum::<f64>() / dob.len() as f64;
    let dob_std =
        (dob.iter().map(|d| (d - dob_mean).powi(2)).sum::<f64>() / dob.len() as f64).sqrt();
    eprintln!("DOB std at constant speed: {dob_std:.3e} N*m");
    let s = cycle.stats();
    (
        mean,
        cycle.latch().flags(),
        s.missed_feedback,
        cycle.bus.delayed,
        cycle.bus.late_wakes,
        dob_std,
    )
}

#[test]
fn identify_motion_is_stable_with_late_feedback_and_late_wakeups() {
    let (mean, flags, missed, delayed, late, _) = run(0.0, 0.0);
    assert_eq!(flags, 0, "{}", describe_faults(flags));
    assert!((mean - 40.0).abs() < 0.4, "clean: {mean} rad/s");
    assert_eq!((missed, delayed, late), (0, 0, 0));
    // 30 % of frames late by a cycle, 10 % of wake-ups 1-3 periods late: what the
    // software-emulated VM showed (36 % cycles without feedback, p99 wake-up 2.4 ms).
    let (mean, flags, missed, delayed, late, _) = run(0.5, 0.1);
    eprintln!("lossy: mean {mean} rad/s, {missed} cycles without feedback, {delayed} frames delayed, {late} late wake-ups");
    assert!(delayed > 1000 && late > 200, "{delayed} {late}");
    assert_eq!(flags, 0, "{}", describe_faults(flags));
    assert!((mean - 40.0).abs() < 2.0, "lossy: {mean} rad/s");
}

/// Drives whose time follows SYNC (vcan-sim `clock = "sync-locked"`) while the host wakes
/// late: the plant advances one period per SYNC, the host's clock runs ahead. With
/// `drive-clock = "sync-locked"` the cycle counts one period between samples and the
/// motion is as clean as without lateness; counting the host's periods instead
/// (`"wall"`, right for real drives) divides by time that the plant never saw.
#[test]
fn sync_locked_drives_see_nothing_of_late_wakeups_when_the_cycle_counts_syncs() {
    let (mean, flags, _, _, late, dob_std) = run_with(0.0, 0.1, 0.0, true, DriveClock::SyncLocked);
    eprintln!("sync-locked, counted per SYNC: mean {mean} rad/s, {late} late wake-ups");
    assert!(late > 200, "{late}");
    assert_eq!(flags, 0, "{}", describe_faults(flags));
    // Measured: 40.0014 rad/s and a DOB spread of 1.07e-3 N*m, both exactly those of a
    // run without late wake-ups (the lateness leaves no trace).
    assert!((mean - 40.0).abs() < 0.05, "{mean} rad/s");
    assert!(dob_std < 1.2e-3, "DOB spread {dob_std} N*m");
    let (mean_wall, flags_wall, _, _, _, dob_std_wall) =
        run_with(0.0, 0.1, 0.0, true, DriveClock::Wall);
    eprintln!(
        "sync-locked, counted per host period: mean {mean_wall} rad/s, faults {}",
        describe_faults(flags_wall)
    );
    // Measured: 41.08 rad/s: the speed estimate divides by 2-4 periods after each late
    // wake-up, in which the plant moved one.
    // and a DOB spread of 2.8e-2 N*m, 26 times the clean one.
    assert!(
        flags_wall != 0 || (mean_wall - 40.0).abs() > 0.4 && dob_std_wall > 10.0 * dob_std,
        "the wrong clock must show: {mean_wall} rad/s, DOB spread {dob_std_wall} N*m"
    );
}

/// Sync-locked drives behind a host that also stalls their side for 1-2 cycles at a time
/// (the emulated VM: 2 % of cycles without feedback, bursts of late frames; 1-2 cycles
/// here, since the configuration faults at 3 cycles without feedback): each
/// position frame is the answer to the oldest unanswered SYNC, so a frame two cycles
/// late is not taken for the answer to the previous one.
#[test]
fn sync_locked_answers_are_matched_to_their_sync_through_bursts() {
    let (mean, flags, missed, delayed, late, dob_std) =
        run_with(0.0, 0.1, 0.05, true, DriveClock::SyncLocked);
    eprintln!(
        "sync-locked with stalls: mean {mean} rad/s, {missed} cycles without feedback, \
         {delayed} frames delayed, {late} late wake-ups"
    );
    assert!(missed > 100 && delayed > 500, "{missed} {delayed}");
    assert_eq!(flags, 0, "{}", describe_faults(flags));
    // Measured: 40.0016 rad/s, DOB spread 1.08e-3 N*m (1.07e-3 without stalls). Taking
    // the answers to the previous SYNC for this one's instead ends in a fault.
    assert!((mean - 40.0).abs() < 0.05, "{mean} rad/s");
    assert!(dob_std < 1.2e-3, "DOB spread {dob_std} N*m");
}
