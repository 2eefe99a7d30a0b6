//! The real-time cycle under the conditions of a noisy host, reproduced deterministically
//! in lockstep: late wake-ups (periods skipped) and feedback frames that arrive after the
//! receive window (delivered in the next cycle). What a software-emulated VM does to the
//! vcan suite, without the VM. Identification motion must stay stable and fault-free.

#[path = "common/sim_cycle.rs"]
mod sim_cycle;

use rtobd::bus::{BusEvent, BusReceiveError, BusSendError, CanBus, SimBus, SimBusMode};
use rtobd::daemon::setup::sim_drives;
use rtobd::drive::CanFrame;
use rtobd::rt::{describe_faults, Command, Mode};

/// SimBus, but a seeded fraction of received frames is held back to the next cycle and
/// a seeded fraction of wake-ups is late by 1-3 periods.
struct LossyBus {
    inner: SimBus,
    rng: u64,
    late_fraction: f64,
    wake_late_fraction: f64,
    period_ns: u64,
    held: Vec<BusEvent>,
    release: Vec<BusEvent>,
    pub delayed: u64,
    pub late_wakes: u64,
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

impl CanBus for LossyBus {
    fn send(&mut self, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        self.inner.send(frames)
    }
    fn receive(&mut self, deadline_ns: u64) -> Result<Option<BusEvent>, BusReceiveError> {
        if let Some(e) = self.release.pop() {
            return Ok(Some(e));
        }
        loop {
            match self.inner.receive(deadline_ns)? {
                Some(BusEvent::Frame(f)) if self.uniform() < self.late_fraction => {
                    self.delayed += 1;
                    self.held.push(BusEvent::Frame(f));
                }
                other => return Ok(other),
            }
        }
    }
    fn now_ns(&self) -> u64 {
        self.inner.now_ns()
    }
    fn sleep_until(&mut self, t_ns: u64) {
        let late = if self.uniform() < self.wake_late_fraction {
            self.late_wakes += 1;
            (1 + (self.uniform() * 3.0) as u64) * self.period_ns
        } else {
            0
        };
        self.inner.sleep_until(t_ns + late);
        // Held frames arrive now, in their order, before anything newer.
        self.held.reverse();
        self.release.append(&mut self.held);
    }
    fn recover(&mut self) -> Result<(), BusSendError> {
        self.inner.recover()
    }
}

fn run(late_fraction: f64, wake_late_fraction: f64) -> (f64, u32, u64, u64, u64) {
    let cfg = sim_cycle::free_motion_config();
    let bus = LossyBus {
        inner: SimBus::new(SimBusMode::Lockstep, sim_drives(&cfg).unwrap()),
        rng: 0x9E37_79B9_7F4A_7C15,
        late_fraction: 0.0,
        wake_late_fraction: 0.0,
        period_ns: cfg.daemon.period_ns(),
        held: Vec::new(),
        release: Vec::new(),
        delayed: 0,
        late_wakes: 0,
    };
    // Bring-up on a clean bus; the losses start with the cycle.
    let (mut cycle, cmd_tx, ev_rx, _) = sim_cycle::cycle_on(bus, &cfg);
    cycle.bus.late_fraction = late_fraction;
    cycle.bus.wake_late_fraction = wake_late_fraction;
    cycle.enable_drives();
    for _ in 0..500 {
        cycle.run_once();
    }
    cmd_tx.send(Command::SetMode(Mode::Identify)).unwrap();
    cmd_tx
        .send(Command::IdentifyVelocity {
            axis: 0,
            omega_rad_s: Some(40.0),
        })
        .unwrap();
    let mut speeds = Vec::new();
    for k in 0..3000 {
        cycle.run_once();
        if k >= 1000 {
            speeds.push(cycle.bus.inner.truth(0).unwrap().plant.omega_rad_s);
        }
    }
    drop(ev_rx);
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    let s = cycle.stats();
    (
        mean,
        cycle.latch().flags(),
        s.missed_feedback,
        cycle.bus.delayed,
        cycle.bus.late_wakes,
    )
}

#[test]
fn identify_motion_is_stable_with_late_feedback_and_late_wakeups() {
    let (mean, flags, missed, delayed, late) = run(0.0, 0.0);
    assert_eq!(flags, 0, "{}", describe_faults(flags));
    assert!((mean - 40.0).abs() < 0.4, "clean: {mean} rad/s");
    assert_eq!((missed, delayed, late), (0, 0, 0));
    // 30 % of frames late by a cycle, 10 % of wake-ups 1-3 periods late: what the
    // software-emulated VM showed (36 % cycles without feedback, p99 wake-up 2.4 ms).
    let (mean, flags, missed, delayed, late) = run(0.5, 0.1);
    eprintln!("lossy: mean {mean} rad/s, {missed} cycles without feedback, {delayed} frames delayed, {late} late wake-ups");
    assert!(delayed > 1000 && late > 200, "{delayed} {late}");
    assert_eq!(flags, 0, "{}", describe_faults(flags));
    assert!((mean - 40.0).abs() < 2.0, "lossy: {mean} rad/s");
}
