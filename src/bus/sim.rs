//! In-process simulated bus: hosts [`SimDrive`]s in the same process, so the whole stack
//! runs on a machine without CAN. Lockstep (simulated time, as fast as the CPU allows,
//! deterministic), real time (CLOCK_MONOTONIC), or paced (the loop on CLOCK_MONOTONIC,
//! the plants one period per cycle): see [`SimBusMode`].

use super::{
    monotonic_now_ns, sleep_until_ns, BusErrorFrame, BusEvent, BusReceiveError, BusSendError,
    BusSet, CanBus, RxFrame, MAX_BUSES,
};
use crate::drive::CanFrame;
use crate::rt::Histogram;
use crate::sim::drive::{DriveTruth, FrameQueue, SimDrive};
use crate::sim::SimArm;

pub use rtobd_core::sim::SimBusMode;

/// Capacity of each bus's receive queue; beyond it frames are dropped and counted.
pub const SIM_RX_CAPACITY: usize = 256;

/// Where a real-time or paced simulated bus spends the loop's time before it sleeps:
/// the drives' simulation runs then, so that it does not count as the loop's wake-up
/// latency, unless it ends after the deadline. For benchmarks (`bench/wake.rs`).
#[derive(Debug, Clone, Default)]
pub struct SimTiming {
    /// Time spent simulating the drives before each sleep.
    pub before_sleep: Histogram,
    /// Sleeps the simulation made late: it began before the deadline and ended after it.
    pub made_late: u64,
}

/// One simulated bus's receive queue (fixed capacity, allocated once).
struct RxQueue {
    events: [Option<BusEvent>; SIM_RX_CAPACITY],
    head: usize,
    len: usize,
}

impl RxQueue {
    fn new() -> Self {
        Self {
            events: [None; SIM_RX_CAPACITY],
            head: 0,
            len: 0,
        }
    }

    /// False when full (the event is dropped).
    fn push(&mut self, e: BusEvent) -> bool {
        if self.len == SIM_RX_CAPACITY {
            return false;
        }
        self.events[(self.head + self.len) % SIM_RX_CAPACITY] = Some(e);
        self.len += 1;
        true
    }

    fn pop(&mut self) -> Option<BusEvent> {
        if self.len == 0 {
            return None;
        }
        let e = self.events[self.head].take();
        self.head = (self.head + 1) % SIM_RX_CAPACITY;
        self.len -= 1;
        e
    }
}

/// The simulated buses and the drives on them: one plant, one clock, one or more buses
/// ([`SimBus::on_buses`]). A frame reaches only the drives of its bus, and what a drive
/// sends reaches only its bus's host queue and drives.
pub struct SimBus {
    mode: SimBusMode,
    drives: Vec<Box<dyn SimDrive + Send>>,
    /// The bus of each drive.
    drive_bus: Vec<usize>,
    rx: Vec<RxQueue>,
    bus_off: Vec<bool>,
    dropped: u64,
    scratch: FrameQueue,
    /// The drives' time (lockstep and paced), ns since the start.
    sim_ns: u64,
    /// Paced: how far the drives advance per cycle.
    pace_period_ns: u64,
    origin_ns: u64,
    /// Arms whose joints are some of the drives (on any buses): synced before the drives
    /// see a new time.
    arms: Vec<SimArm>,
    timing: SimTiming,
}

impl SimBus {
    /// A lockstep or real-time bus with `drives`; simulated time starts at 0. A paced
    /// bus needs its period: [`SimBus::paced`]. Every drive is on bus 0 until
    /// [`Self::on_buses`].
    pub fn new(mode: SimBusMode, drives: Vec<Box<dyn SimDrive + Send>>) -> Self {
        assert!(
            mode != SimBusMode::Paced,
            "a paced SimBus is made by SimBus::paced"
        );
        Self::build(mode, 0, drives)
    }

    /// A paced bus: the loop sleeps on the host's clock, the drives advance
    /// `period_ns` per cycle (per [`BusSet::sleep_until`]).
    pub fn paced(period_ns: u64, drives: Vec<Box<dyn SimDrive + Send>>) -> Self {
        assert!(period_ns > 0, "a paced SimBus needs a period");
        Self::build(SimBusMode::Paced, period_ns, drives)
    }

    fn build(mode: SimBusMode, pace_period_ns: u64, drives: Vec<Box<dyn SimDrive + Send>>) -> Self {
        let n = drives.len();
        Self {
            mode,
            drives,
            drive_bus: vec![0; n],
            rx: vec![RxQueue::new()],
            bus_off: vec![false],
            dropped: 0,
            scratch: FrameQueue::default(),
            sim_ns: 0,
            pace_period_ns,
            origin_ns: monotonic_now_ns(),
            arms: Vec::new(),
            timing: SimTiming::default(),
        }
    }

    /// Where the loop's time went before its sleeps (real-time and paced modes).
    pub fn timing(&self) -> &SimTiming {
        &self.timing
    }

    /// Records the simulation that began at `began_ns` before a sleep until `t_ns`; true
    /// when the deadline is still ahead.
    fn note_simulated(&mut self, began_ns: u64, t_ns: u64) -> bool {
        let ended_ns = self.clock_ns();
        self.timing
            .before_sleep
            .record(ended_ns.saturating_sub(began_ns));
        let ahead = ended_ns < t_ns;
        if !ahead && began_ns < t_ns {
            self.timing.made_late += 1;
        }
        ahead
    }

    /// The same drives on `count` buses, drive `i` on bus `drive_bus[i]` (configuration
    /// time).
    ///
    /// # Panics
    /// If `drive_bus` does not give one bus below `count` per drive, or `count` is 0 or
    /// above [`MAX_BUSES`].
    pub fn on_buses(mut self, count: usize, drive_bus: &[usize]) -> Self {
        assert!(
            (1..=MAX_BUSES).contains(&count),
            "1 to {MAX_BUSES} simulated buses"
        );
        assert!(
            drive_bus.len() == self.drives.len() && drive_bus.iter().all(|&b| b < count),
            "one bus below {count} per drive"
        );
        self.drive_bus = drive_bus.to_vec();
        self.rx = (0..count).map(|_| RxQueue::new()).collect();
        self.bus_off = vec![false; count];
        self
    }

    /// The same bus with simulated arms over some of its drives (each built by
    /// [`SimArm::attach`] on these drives): configuration time.
    pub fn with_arms(mut self, arms: Vec<SimArm>) -> Self {
        self.arms = arms;
        self
    }

    /// The drives, to attach arms to before [`Self::with_arms`].
    pub fn drives_mut(&mut self) -> &mut [Box<dyn SimDrive + Send>] {
        &mut self.drives
    }

    /// Arm `index` (ground truth of the whole chain).
    pub fn arm(&self, index: usize) -> Option<&SimArm> {
        self.arms.get(index)
    }

    /// Arm `index`, to change its environment (a tip wall).
    pub fn arm_mut(&mut self, index: usize) -> Option<&mut SimArm> {
        self.arms.get_mut(index)
    }

    fn sync_arms(&mut self, now_us: u64) {
        for arm in &mut self.arms {
            arm.sync(now_us, &mut self.drives);
        }
    }

    /// Truth of drive `index` (in construction order).
    pub fn truth(&self, index: usize) -> Option<DriveTruth> {
        self.drives.get(index).map(|d| d.truth())
    }

    /// The drive at `index`, to inject faults in tests.
    pub fn drive_mut(&mut self, index: usize) -> Option<&mut (dyn SimDrive + Send + 'static)> {
        self.drives.get_mut(index).map(|d| d.as_mut())
    }

    /// Make drive `index` fault with `error_code` (its EMCY reaches the host).
    pub fn inject_drive_fault(&mut self, index: usize, error_code: u16) {
        if index < self.drives.len() {
            self.scratch.clear();
            self.drives[index].inject_fault(error_code, &mut self.scratch);
            let (drive_ns, stamp_ns) = (self.drive_ns(), self.clock_ns());
            self.broadcast_scratch(index, drive_ns, stamp_ns);
        }
    }

    /// Frames dropped because a receive queue was full (all buses).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Deliver an error frame to the host on bus `bus`, as its controller would; a
    /// bus-off one makes that bus's sends fail until [`Self::recover`].
    pub fn inject_error(&mut self, bus: usize, e: BusErrorFrame) {
        self.bus_off[bus] |= e.bus_off;
        self.push(bus, BusEvent::Error(e));
    }

    /// Deliver `frame` to the host on bus `bus` as if another node on it sent it now (an
    /// I/O module, e.g. the clutch pedal's).
    pub fn inject_frame(&mut self, bus: usize, frame: CanFrame) {
        let timestamp_ns = self.clock_ns();
        self.push(
            bus,
            BusEvent::Frame(RxFrame {
                frame,
                timestamp_ns,
            }),
        );
    }

    /// The simulated controller's restart of bus `bus` (what
    /// [`super::restart_interface`] does to a real one): sending works again, and the
    /// restart is reported as an error frame.
    pub fn recover(&mut self, bus: usize) {
        self.bus_off[bus] = false;
        if let Some(e) =
            super::decode_error_frame(super::CAN_ERR_FLAG | super::error_class::RESTARTED, &[0; 8])
        {
            self.inject_error(bus, e);
        }
    }

    /// Bus `bus` as a single [`CanBus`] (SDO transfers, single-bus tests).
    pub fn port(&mut self, bus: usize) -> SimPort<'_> {
        assert!(bus < self.rx.len(), "no simulated bus {bus}");
        SimPort { set: self, bus }
    }

    fn push(&mut self, bus: usize, e: BusEvent) {
        if !self.rx[bus].push(e) {
            self.dropped += 1;
        }
    }

    /// The loop's clock: what [`BusSet::now_ns`] reads and frames are stamped with.
    fn clock_ns(&self) -> u64 {
        match self.mode {
            SimBusMode::Lockstep => self.sim_ns,
            SimBusMode::RealTime | SimBusMode::Paced => {
                monotonic_now_ns().saturating_sub(self.origin_ns)
            }
        }
    }

    /// The drives' clock: the host's in real time, the simulated one otherwise.
    fn drive_ns(&self) -> u64 {
        match self.mode {
            SimBusMode::RealTime => self.clock_ns(),
            SimBusMode::Lockstep | SimBusMode::Paced => self.sim_ns,
        }
    }

    /// Advance every drive to the bus clock (real time) and collect what they send.
    fn advance_drives(&mut self) {
        let now_ns = self.drive_ns();
        self.advance_drives_to(now_ns, now_ns);
    }

    /// Advance every drive to `drive_ns` (the drives' time) and collect what they send,
    /// stamped `stamp_ns` (the loop's time they arrive at).
    fn advance_drives_to(&mut self, drive_ns: u64, stamp_ns: u64) {
        if self.mode != SimBusMode::RealTime {
            self.sim_ns = drive_ns;
        }
        let now_us = drive_ns / 1000;
        self.sync_arms(now_us);
        for i in 0..self.drives.len() {
            self.scratch.clear();
            self.drives[i].advance(now_us, &mut self.scratch);
            self.broadcast_scratch(i, drive_ns, stamp_ns);
        }
    }

    /// Frames a drive sent: to the host, and to every other drive on its bus. What the
    /// other drives send in turn (their replies, and time-driven frames that fall due as
    /// they catch up to `now`) goes to the host but is not passed around again, so a
    /// chatter loop between drives cannot form.
    /// `drive_ns` is the drives' time, `stamp_ns` the loop's (the frames' timestamps).
    fn broadcast_scratch(&mut self, sender: usize, drive_ns: u64, stamp_ns: u64) {
        let bus = self.drive_bus[sender];
        let frames = self.scratch.clone();
        let mut replies = FrameQueue::default();
        for f in frames.as_slice() {
            self.push(
                bus,
                BusEvent::Frame(RxFrame {
                    frame: *f,
                    timestamp_ns: stamp_ns,
                }),
            );
            for j in 0..self.drives.len() {
                if j != sender && self.drive_bus[j] == bus {
                    replies.clear();
                    self.drives[j].receive(drive_ns / 1000, f, &mut replies);
                    for r in replies.as_slice() {
                        self.push(
                            bus,
                            BusEvent::Frame(RxFrame {
                                frame: *r,
                                timestamp_ns: stamp_ns,
                            }),
                        );
                    }
                }
            }
        }
    }
}

impl BusSet for SimBus {
    fn bus_count(&self) -> usize {
        self.rx.len()
    }

    /// Each frame reaches every drive of the bus at once; replies queue for `receive`.
    fn send(&mut self, bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        if self.bus_off[bus] {
            return (0, Err(BusSendError::BusOff));
        }
        let (drive_ns, stamp_ns) = (self.drive_ns(), self.clock_ns());
        self.sync_arms(drive_ns / 1000);
        for f in frames {
            for i in 0..self.drives.len() {
                if self.drive_bus[i] != bus {
                    continue;
                }
                self.scratch.clear();
                self.drives[i].receive(drive_ns / 1000, f, &mut self.scratch);
                self.broadcast_scratch(i, drive_ns, stamp_ns);
            }
        }
        (frames.len(), Ok(()))
    }

    /// Lockstep and paced: the drives answer as frames reach them, so nothing more comes
    /// before the next cycle and receiving never waits (a drive that does not answer is
    /// missing at once, not after the receive window).
    fn receive(
        &mut self,
        bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError> {
        if let Some(e) = self.rx[bus].pop() {
            return Ok(Some(e));
        }
        if self.mode == SimBusMode::RealTime {
            self.advance_drives();
            if self.rx[bus].len == 0 && self.clock_ns() < deadline_ns {
                sleep_until_ns(self.origin_ns + deadline_ns);
                self.advance_drives();
            }
        }
        Ok(self.rx[bus].pop())
    }

    fn now_ns(&self) -> u64 {
        self.clock_ns()
    }

    /// Real time: the drives are simulated up to the deadline *before* sleeping (their
    /// commands are all known by then), so the simulation's compute time does not show
    /// up as the loop's wake-up latency; only a late wake-up is caught up after it.
    ///
    /// Paced: the drives advance one period whenever the loop sleeps, however late it
    /// wakes; the lateness is the loop's own, measured on the host's clock.
    fn sleep_until(&mut self, t_ns: u64) {
        match self.mode {
            SimBusMode::Lockstep => {
                let t = self.sim_ns.max(t_ns);
                self.advance_drives_to(t, t);
            }
            SimBusMode::Paced => {
                let began_ns = self.clock_ns();
                let stamp_ns = began_ns.max(t_ns);
                self.advance_drives_to(self.sim_ns + self.pace_period_ns, stamp_ns);
                if self.note_simulated(began_ns, t_ns) {
                    sleep_until_ns(self.origin_ns + t_ns);
                }
            }
            SimBusMode::RealTime => {
                let began_ns = self.clock_ns();
                if began_ns < t_ns {
                    self.advance_drives_to(t_ns, t_ns);
                    if self.note_simulated(began_ns, t_ns) {
                        sleep_until_ns(self.origin_ns + t_ns);
                    }
                } else {
                    self.advance_drives();
                }
            }
        }
    }

    fn with_bus(&mut self, bus: usize, job: &mut dyn FnMut(&mut dyn CanBus)) {
        job(&mut self.port(bus))
    }
}

/// One bus of a [`SimBus`] as a [`CanBus`] (its time is the whole simulation's: sleeping
/// on it advances every drive).
pub struct SimPort<'a> {
    set: &'a mut SimBus,
    bus: usize,
}

impl CanBus for SimPort<'_> {
    fn send(&mut self, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        self.set.send(self.bus, frames)
    }
    fn receive(&mut self, deadline_ns: u64) -> Result<Option<BusEvent>, BusReceiveError> {
        self.set.receive(self.bus, deadline_ns)
    }
    fn now_ns(&self) -> u64 {
        self.set.now_ns()
    }
    fn sleep_until(&mut self, t_ns: u64) {
        self.set.sleep_until(t_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Replies to id 0x600 with id 0x580 (same data); sends 0x701 on every advance.
    struct Echo {
        advanced_to_us: u64,
    }

    impl SimDrive for Echo {
        fn receive(&mut self, _now_us: u64, frame: &CanFrame, out: &mut FrameQueue) {
            if frame.id() == 0x600 {
                out.push(CanFrame::new(0x580, frame.data()).unwrap());
            }
        }
        fn advance(&mut self, now_us: u64, out: &mut FrameQueue) {
            self.advanced_to_us = now_us;
            out.push(CanFrame::new(0x701, &[0x05]).unwrap());
        }
        fn truth(&self) -> DriveTruth {
            DriveTruth {
                applied_torque_nm: self.advanced_to_us as f64,
                ..Default::default()
            }
        }
    }

    #[test]
    fn lockstep_delivers_replies_and_time_driven_frames() {
        let mut bus = SimBus::new(
            SimBusMode::Lockstep,
            vec![Box::new(Echo { advanced_to_us: 0 })],
        );
        assert_eq!(
            bus.receive(0, 0).unwrap(),
            None,
            "lockstep receive never waits"
        );
        let req = CanFrame::new(0x600, &[1, 2, 3]).unwrap();
        assert_eq!(bus.send(0, &[req, req]), (2, Ok(())));
        for _ in 0..2 {
            match bus.receive(0, 0).unwrap() {
                Some(BusEvent::Frame(rx)) => {
                    assert_eq!((rx.frame.id(), rx.frame.data()), (0x580, &[1u8, 2, 3][..]))
                }
                other => panic!("expected a reply, got {other:?}"),
            }
        }
        bus.sleep_until(1_500_000);
        assert_eq!(bus.now_ns(), 1_500_000);
        assert_eq!(
            bus.truth(0).unwrap().applied_torque_nm,
            1500.0,
            "drive advanced to 1500 us"
        );
        match bus.receive(0, 0).unwrap() {
            Some(BusEvent::Frame(rx)) => {
                assert_eq!((rx.frame.id(), rx.timestamp_ns), (0x701, 1_500_000))
            }
            other => panic!("expected the heartbeat, got {other:?}"),
        }
        // Time never goes backwards.
        bus.sleep_until(1_000);
        assert_eq!(bus.now_ns(), 1_500_000);
    }

    #[test]
    fn paced_drives_advance_one_period_per_cycle_however_late_the_loop_wakes() {
        let mut bus = SimBus::paced(1_000_000, vec![Box::new(Echo { advanced_to_us: 0 })]);
        let t0 = bus.now_ns();
        bus.sleep_until(t0 + 2_000_000);
        assert!(
            bus.now_ns() >= t0 + 2_000_000,
            "the loop sleeps on the host's clock"
        );
        assert_eq!(bus.truth(0).unwrap().applied_torque_nm, 1000.0);
        // A stall of 30 periods: the loop wakes late, the drives still advance one period.
        std::thread::sleep(std::time::Duration::from_millis(30));
        bus.sleep_until(t0 + 3_000_000);
        assert_eq!(bus.truth(0).unwrap().applied_torque_nm, 2000.0);
        // Frames carry the loop's (host) time; the drives answer at once, so receiving
        // never waits for a deadline (one a minute away would fail this test's time).
        let mut heartbeats = 0;
        let deadline = bus.now_ns() + 60_000_000_000;
        while let Some(BusEvent::Frame(rx)) = bus.receive(0, deadline).unwrap() {
            assert_eq!(rx.frame.id(), 0x701);
            assert!(
                rx.timestamp_ns >= t0 + 2_000_000,
                "host time: {}",
                rx.timestamp_ns
            );
            heartbeats += 1;
        }
        assert_eq!(heartbeats, 2);
        assert!(bus.now_ns() < deadline, "receive returned without waiting");
    }

    #[test]
    fn bus_off_blocks_sends_until_recovered_and_queue_overflow_counts() {
        let mut bus = SimBus::new(
            SimBusMode::Lockstep,
            vec![Box::new(Echo { advanced_to_us: 0 })],
        );
        let e = super::super::decode_error_frame(0x2000_0040, &[0; 8]).unwrap();
        bus.inject_error(0, e);
        assert_eq!(bus.receive(0, 0).unwrap(), Some(BusEvent::Error(e)));
        let req = CanFrame::new(0x600, &[]).unwrap();
        assert_eq!(bus.send(0, &[req]), (0, Err(BusSendError::BusOff)));
        bus.recover(0);
        // The restart is reported as the kernel reports it: an error frame, "restarted".
        match bus.receive(0, 0).unwrap() {
            Some(BusEvent::Error(e)) => assert!(e.restarted && !e.bus_off, "{e:?}"),
            other => panic!("expected the restart, got {other:?}"),
        }
        let many = [req; SIM_RX_CAPACITY + 10];
        assert_eq!(bus.send(0, &many).0, SIM_RX_CAPACITY + 10);
        assert_eq!(bus.dropped(), 10);
    }

    #[test]
    fn drives_on_different_buses_hear_only_their_own_bus() {
        // Two drives with the same id, one per bus: each request is answered once, on
        // its own bus; time-driven frames go to each drive's bus.
        let mut bus = SimBus::new(
            SimBusMode::Lockstep,
            vec![
                Box::new(Echo { advanced_to_us: 0 }),
                Box::new(Echo { advanced_to_us: 0 }),
            ],
        )
        .on_buses(2, &[0, 1]);
        assert_eq!(bus.bus_count(), 2);
        let req = CanFrame::new(0x600, &[7]).unwrap();
        assert_eq!(bus.send(1, &[req]), (1, Ok(())));
        assert_eq!(bus.receive(0, 0).unwrap(), None, "bus 0 heard nothing");
        match bus.receive(1, 0).unwrap() {
            Some(BusEvent::Frame(rx)) => {
                assert_eq!((rx.frame.id(), rx.frame.data()), (0x580, &[7u8][..]))
            }
            other => panic!("expected one reply on bus 1, got {other:?}"),
        }
        assert_eq!(bus.receive(1, 0).unwrap(), None, "one reply only");
        bus.sleep_until(2_000_000);
        for b in 0..2 {
            match bus.receive(b, 0).unwrap() {
                Some(BusEvent::Frame(rx)) => assert_eq!(rx.frame.id(), 0x701),
                other => panic!("expected bus {b}'s heartbeat, got {other:?}"),
            }
            assert_eq!(bus.receive(b, 0).unwrap(), None);
        }
        // Bus-off is per bus.
        let e = super::super::decode_error_frame(0x2000_0040, &[0; 8]).unwrap();
        bus.inject_error(0, e);
        assert_eq!(bus.send(0, &[req]), (0, Err(BusSendError::BusOff)));
        assert_eq!(bus.send(1, &[req]), (1, Ok(())));
        // A port is one bus as a CanBus.
        let mut port = bus.port(1);
        assert!(matches!(
            CanBus::receive(&mut port, 0).unwrap(),
            Some(BusEvent::Frame(_))
        ));
    }
}
