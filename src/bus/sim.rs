//! In-process simulated bus: hosts [`SimDrive`]s in the same process, so the whole stack
//! runs on a machine without CAN. Lockstep (simulated time, as fast as the CPU allows,
//! deterministic) or real time (CLOCK_MONOTONIC).

use super::{
    monotonic_now_ns, sleep_until_ns, BusErrorFrame, BusEvent, BusReceiveError, BusSendError,
    CanBus, RxFrame,
};
use crate::drive::CanFrame;
use crate::sim::drive::{DriveTruth, FrameQueue, SimDrive};

pub use rtobd_core::sim::SimBusMode;

/// Capacity of the receive queue; beyond it frames are dropped and counted.
pub const SIM_RX_CAPACITY: usize = 256;

/// The simulated bus and the drives on it.
pub struct SimBus {
    mode: SimBusMode,
    drives: Vec<Box<dyn SimDrive + Send>>,
    rx: [Option<BusEvent>; SIM_RX_CAPACITY],
    head: usize,
    len: usize,
    dropped: u64,
    scratch: FrameQueue,
    now_ns: u64,
    origin_ns: u64,
    bus_off: bool,
}

impl SimBus {
    /// A bus with `drives`; simulated time starts at 0.
    pub fn new(mode: SimBusMode, drives: Vec<Box<dyn SimDrive + Send>>) -> Self {
        Self {
            mode,
            drives,
            rx: [None; SIM_RX_CAPACITY],
            head: 0,
            len: 0,
            dropped: 0,
            scratch: FrameQueue::default(),
            now_ns: 0,
            origin_ns: monotonic_now_ns(),
            bus_off: false,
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
            let now = self.clock_ns();
            self.broadcast_scratch(index, now);
        }
    }

    /// Frames dropped because the receive queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Deliver an error frame to the host, as a controller would; a bus-off one makes
    /// sends fail until [`CanBus::recover`].
    pub fn inject_error(&mut self, e: BusErrorFrame) {
        self.bus_off |= e.bus_off;
        self.push(BusEvent::Error(e));
    }

    fn push(&mut self, e: BusEvent) {
        if self.len == SIM_RX_CAPACITY {
            self.dropped += 1;
            return;
        }
        self.rx[(self.head + self.len) % SIM_RX_CAPACITY] = Some(e);
        self.len += 1;
    }

    fn pop(&mut self) -> Option<BusEvent> {
        if self.len == 0 {
            return None;
        }
        let e = self.rx[self.head].take();
        self.head = (self.head + 1) % SIM_RX_CAPACITY;
        self.len -= 1;
        e
    }

    fn clock_ns(&self) -> u64 {
        match self.mode {
            SimBusMode::Lockstep => self.now_ns,
            SimBusMode::RealTime => monotonic_now_ns().saturating_sub(self.origin_ns),
        }
    }

    /// Advance every drive to the bus clock and collect what they send.
    fn advance_drives(&mut self) {
        self.advance_drives_to(self.clock_ns());
    }

    /// Advance every drive to `now_ns` (bus time) and collect what they send.
    fn advance_drives_to(&mut self, now_ns: u64) {
        if self.mode == SimBusMode::Lockstep {
            self.now_ns = now_ns;
        }
        let now_us = now_ns / 1000;
        for i in 0..self.drives.len() {
            self.scratch.clear();
            self.drives[i].advance(now_us, &mut self.scratch);
            self.broadcast_scratch(i, now_ns);
        }
    }

    /// Frames a drive sent: to the host, and to every other drive (it is one bus). What
    /// the other drives send in turn (their replies, and time-driven frames that fall due
    /// as they catch up to `now`) goes to the host but is not passed around again, so a
    /// chatter loop between drives cannot form.
    fn broadcast_scratch(&mut self, sender: usize, now_ns: u64) {
        let frames = self.scratch.clone();
        let mut replies = FrameQueue::default();
        for f in frames.as_slice() {
            self.push(BusEvent::Frame(RxFrame {
                frame: *f,
                timestamp_ns: now_ns,
            }));
            for j in 0..self.drives.len() {
                if j != sender {
                    replies.clear();
                    self.drives[j].receive(now_ns / 1000, f, &mut replies);
                    for r in replies.as_slice() {
                        self.push(BusEvent::Frame(RxFrame {
                            frame: *r,
                            timestamp_ns: now_ns,
                        }));
                    }
                }
            }
        }
    }
}

impl CanBus for SimBus {
    /// Each frame reaches every drive at once; replies queue for `receive`.
    fn send(&mut self, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        if self.bus_off {
            return (0, Err(BusSendError::BusOff));
        }
        let now_ns = self.clock_ns();
        for f in frames {
            for i in 0..self.drives.len() {
                self.scratch.clear();
                self.drives[i].receive(now_ns / 1000, f, &mut self.scratch);
                self.broadcast_scratch(i, now_ns);
            }
        }
        (frames.len(), Ok(()))
    }

    fn receive(&mut self, deadline_ns: u64) -> Result<Option<BusEvent>, BusReceiveError> {
        if let Some(e) = self.pop() {
            return Ok(Some(e));
        }
        if self.mode == SimBusMode::RealTime {
            self.advance_drives();
            if self.len == 0 && self.clock_ns() < deadline_ns {
                sleep_until_ns(self.origin_ns + deadline_ns);
                self.advance_drives();
            }
        }
        Ok(self.pop())
    }

    fn now_ns(&self) -> u64 {
        self.clock_ns()
    }

    /// Real time: the drives are simulated up to the deadline *before* sleeping (their
    /// commands are all known by then), so the simulation's compute time does not show
    /// up as the loop's wake-up latency; only a late wake-up is caught up after it.
    fn sleep_until(&mut self, t_ns: u64) {
        match self.mode {
            SimBusMode::Lockstep => self.advance_drives_to(self.now_ns.max(t_ns)),
            SimBusMode::RealTime => {
                let now = self.clock_ns();
                if now < t_ns {
                    self.advance_drives_to(t_ns);
                    sleep_until_ns(self.origin_ns + t_ns);
                } else {
                    self.advance_drives();
                }
            }
        }
    }
}

impl SimBus {
    /// The simulated controller's restart (what [`super::restart_interface`] does to a
    /// real one): sending works again, and the restart is reported as an error frame.
    pub fn recover(&mut self) {
        self.bus_off = false;
        if let Some(e) =
            super::decode_error_frame(super::CAN_ERR_FLAG | super::error_class::RESTARTED, &[0; 8])
        {
            self.inject_error(e);
        }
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
            bus.receive(0).unwrap(),
            None,
            "lockstep receive never waits"
        );
        let req = CanFrame::new(0x600, &[1, 2, 3]).unwrap();
        assert_eq!(bus.send(&[req, req]), (2, Ok(())));
        for _ in 0..2 {
            match bus.receive(0).unwrap() {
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
        match bus.receive(0).unwrap() {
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
    fn bus_off_blocks_sends_until_recovered_and_queue_overflow_counts() {
        let mut bus = SimBus::new(
            SimBusMode::Lockstep,
            vec![Box::new(Echo { advanced_to_us: 0 })],
        );
        let e = super::super::decode_error_frame(0x2000_0040, &[0; 8]).unwrap();
        bus.inject_error(e);
        assert_eq!(bus.receive(0).unwrap(), Some(BusEvent::Error(e)));
        let req = CanFrame::new(0x600, &[]).unwrap();
        assert_eq!(bus.send(&[req]), (0, Err(BusSendError::BusOff)));
        bus.recover();
        // The restart is reported as the kernel reports it: an error frame, "restarted".
        match bus.receive(0).unwrap() {
            Some(BusEvent::Error(e)) => assert!(e.restarted && !e.bus_off, "{e:?}"),
            other => panic!("expected the restart, got {other:?}"),
        }
        let many = [req; SIM_RX_CAPACITY + 10];
        assert_eq!(bus.send(&many).0, SIM_RX_CAPACITY + 10);
        assert_eq!(bus.dropped(), 10);
    }
}
