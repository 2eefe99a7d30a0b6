//! The simulated drives' time when they are hosted beside a real bus (vcan-sim):
//! either the host's clock, or time locked to the master's SYNC.
//!
//! A simulated drive is a pure function of the frames it sees and the time it is told
//! (`SimDrive::receive` / `advance` take microseconds). Under [`ClockMode::Wall`] that time
//! is the host's monotonic clock, as for real hardware: a host too slow to simulate in real
//! time (a software-emulated VM) then moves the plant by however long it was descheduled
//! between two SYNCs, and the master's estimators see the jitter.
//!
//! Under [`ClockMode::SyncLocked`] each SYNC received advances simulated time by exactly
//! one communication cycle period, whatever the host's clock says, and every other frame
//! happens at the time of the SYNC before it. The plant then integrates exactly one period
//! with the torque the drive latched, whenever the master's SYNCs arrive. When the master
//! falls silent (no SYNC for `free_run_after_us` of host time: it died, or has not started
//! its cycle yet), time runs on with the host's clock from there, so heartbeats continue
//! and the drive's watchdogs see the silence and remove torque.

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The host's monotonic clock.
    Wall,
    /// One period per SYNC; the host's clock only after a silence.
    SyncLocked {
        /// Host time without a SYNC after which simulated time runs with the host's
        /// clock, us.
        free_run_after_us: u64,
    },
}

/// Simulated time in microseconds since the clock was created.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimClock {
    mode: ClockMode,
    /// Host time at creation, us.
    origin_host_us: u64,
    /// Simulated time of the last SYNC (or of creation), us.
    locked_us: u64,
    /// Host time of the last SYNC (or of creation), us.
    locked_host_us: u64,
    syncs: u64,
}

impl SimClock {
    /// A clock reading 0 at host time `host_us`.
    pub fn new(mode: ClockMode, host_us: u64) -> Self {
        Self {
            mode,
            origin_host_us: host_us,
            locked_us: 0,
            locked_host_us: host_us,
            syncs: 0,
        }
    }

    pub fn mode(&self) -> ClockMode {
        self.mode
    }

    /// SYNCs counted so far.
    pub fn syncs(&self) -> u64 {
        self.syncs
    }

    /// Simulated time of something (a frame, a timer tick) at host time `host_us`.
    pub fn at(&self, host_us: u64) -> u64 {
        match self.mode {
            ClockMode::Wall => host_us.saturating_sub(self.origin_host_us),
            ClockMode::SyncLocked {
                free_run_after_us, ..
            } => {
                let silent_us = host_us.saturating_sub(self.locked_host_us);
                self.locked_us + silent_us.saturating_sub(free_run_after_us)
            }
        }
    }

    /// A SYNC received at host time `host_us`, `period_us` after the previous one in
    /// simulated time (the communication cycle period, object 0x1006; unused by
    /// [`ClockMode::Wall`]); its simulated time.
    pub fn on_sync(&mut self, host_us: u64, period_us: u64) -> u64 {
        self.syncs += 1;
        match self.mode {
            ClockMode::Wall => self.at(host_us),
            ClockMode::SyncLocked { .. } => {
                self.locked_us = self.at(host_us) + period_us;
                self.locked_host_us = self.locked_host_us.max(host_us);
                self.locked_us
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOCKED: ClockMode = ClockMode::SyncLocked {
        free_run_after_us: 500_000,
    };
    const T: u64 = 4000;

    #[test]
    fn wall_clock_is_host_time_since_creation() {
        let mut c = SimClock::new(ClockMode::Wall, 10_000);
        assert_eq!(c.at(10_000), 0);
        assert_eq!(c.at(12_345), 2_345);
        assert_eq!(c.on_sync(13_000, 4_000), 3_000);
        assert_eq!(c.at(9_000), 0, "an earlier host time does not wrap");
    }

    #[test]
    fn locked_clock_advances_one_period_per_sync_whatever_the_host_time() {
        let mut c = SimClock::new(LOCKED, 1_000_000);
        // SYNCs 1 ms, 30 ms and 0.2 ms apart on the host: 4 ms of simulated time each.
        assert_eq!(c.on_sync(1_001_000, T), 4_000);
        assert_eq!(c.on_sync(1_031_000, T), 8_000);
        assert_eq!(c.on_sync(1_031_200, T), 12_000);
        // Frames between SYNCs happen at the last SYNC's time...
        assert_eq!(c.at(1_031_300), 12_000);
        // ... up to a silence of 0.5 s of host time,
        assert_eq!(c.at(1_531_200), 12_000);
        // after which simulated time runs with the host's clock,
        assert_eq!(c.at(1_531_200 + 70_000), 82_000);
        // and the next SYNC adds its period to that.
        assert_eq!(c.on_sync(1_531_200 + 70_000, T), 86_000);
        assert_eq!(c.at(1_531_200 + 80_000), 86_000);
        assert_eq!(c.syncs(), 4);
    }

    #[test]
    fn locked_clock_free_runs_before_the_first_sync() {
        let c = SimClock::new(LOCKED, 0);
        assert_eq!(c.at(400_000), 0);
        assert_eq!(c.at(2_500_000), 2_000_000);
    }

    #[test]
    fn a_sync_stamped_before_the_previous_one_still_advances_one_period() {
        let mut c = SimClock::new(LOCKED, 0);
        assert_eq!(c.on_sync(5_000, T), 4_000);
        assert_eq!(c.on_sync(4_000, T), 8_000);
        assert_eq!(c.at(5_100), 8_000);
    }
}
