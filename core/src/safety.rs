//! Per-cycle safety supervision (pure, real-time safe): limits, missing feedback, drive
//! faults, bus errors, non-finite numbers and position jumps become latched fault flags.
//!
//! A fault latches until cleared by command, and a clear is refused while its cause is
//! still present. What the daemon does on a fault (safe stop, then disable) is decided by
//! the cycle; this module only decides *whether* it is faulted and why.

pub use crate::wire::fault;

/// Every limit of one axis, motor side: what the configuration validates, the per-axis
/// step clamps to (current), and supervision checks each cycle (the rest).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisLimits {
    pub position_min_rad: f64,
    pub position_max_rad: f64,
    pub velocity_max_rad_s: f64,
    /// Largest current command, A (commands are clamped to it, and counted).
    pub current_limit_a: f64,
    /// Largest torque command magnitude, N*m (calibration's guard; the configuration
    /// checks it against the current limit).
    pub torque_limit_nm: f64,
    /// Largest plausible change of position in one cycle, rad.
    pub max_position_jump_rad: f64,
    /// Consecutive cycles without fresh feedback before it is a fault.
    pub feedback_missing_cycles: u32,
}

/// What one axis reported this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisObservation {
    /// Fresh feedback arrived this cycle.
    pub fresh: bool,
    pub position_rad: f64,
    pub velocity_rad_s: f64,
    /// The drive says it is faulted (statusword, EMCY, MIT error).
    pub drive_fault: bool,
    /// The drive's heartbeat has not been seen within its timeout.
    pub heartbeat_lost: bool,
    /// The command computed for this axis (checked for NaN/inf), N*m.
    pub command_nm: f64,
    /// Loop periods between this fresh sample and the previous one, when the caller knows
    /// them from the samples' SYNC times (0: count the checks since the last fresh one).
    pub sample_periods: u32,
    /// The estimates (checked for NaN/inf).
    pub estimate_finite: bool,
}

/// Per-axis supervision state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisSupervisor {
    pub limits: AxisLimits,
    missing: u32,
    /// Loop periods since the last fresh sample (the allowed jump grows with them).
    periods_since_fresh: u32,
    last_position_rad: Option<f64>,
    /// Conditions present this cycle (not latched).
    present: u32,
}

impl AxisSupervisor {
    pub fn new(limits: AxisLimits) -> Self {
        Self {
            limits,
            missing: 0,
            periods_since_fresh: 0,
            last_position_rad: None,
            present: 0,
        }
    }

    /// Check one cycle; returns the conditions present now. `periods` is the number of
    /// loop periods since the last check (more than 1 after an overrun); the allowed
    /// position change grows with the periods since the last fresh sample, so a few
    /// missing replies do not read as a jump. Real-time safe.
    pub fn check(&mut self, o: &AxisObservation, periods: u32) -> u32 {
        let l = &self.limits;
        self.periods_since_fresh = self.periods_since_fresh.saturating_add(periods.max(1));
        let span = if o.sample_periods > 0 {
            o.sample_periods
        } else {
            self.periods_since_fresh
        };
        let max_jump = l.max_position_jump_rad * f64::from(span);
        let mut f = 0;
        if o.fresh {
            self.missing = 0;
            self.periods_since_fresh = 0;
            if !(o.position_rad.is_finite() && o.velocity_rad_s.is_finite()) {
                f |= fault::NON_FINITE;
            } else {
                if let Some(last) = self.last_position_rad {
                    if (o.position_rad - last).abs() > max_jump {
                        f |= fault::POSITION_JUMP;
                    }
                }
                self.last_position_rad = Some(o.position_rad);
                if o.position_rad < l.position_min_rad || o.position_rad > l.position_max_rad {
                    f |= fault::LIMIT_POSITION;
                }
                if o.velocity_rad_s.abs() > l.velocity_max_rad_s {
                    f |= fault::LIMIT_VELOCITY;
                }
            }
        } else {
            self.missing = self.missing.saturating_add(1);
        }
        if self.missing >= l.feedback_missing_cycles {
            f |= fault::FEEDBACK_LOST;
        }
        if o.drive_fault {
            f |= fault::DRIVE_FAULT;
        }
        if o.heartbeat_lost {
            f |= fault::HEARTBEAT_LOST;
        }
        if !(o.command_nm.is_finite() && o.estimate_finite) {
            f |= fault::NON_FINITE;
        }
        self.present = f;
        f
    }

    /// Forget the last position (after a re-enable or a drive re-zero), so the next sample
    /// is not compared against a stale one.
    pub fn forget_position(&mut self) {
        self.last_position_rad = None;
    }

    pub fn present(&self) -> u32 {
        self.present
    }
}

/// The latch over all axes and the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultLatch {
    latched: u32,
    axis_mask: u64,
    first_cycle: Option<u64>,
}

/// Why a clear was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultClearError {
    /// These conditions are still present.
    StillPresent(u32),
}

impl FaultLatch {
    /// Latch `flags` raised on `axis` (None for bus-wide) at `cycle`. Real-time safe.
    pub fn raise(&mut self, flags: u32, axis: Option<usize>, cycle: u64) {
        if flags == 0 {
            return;
        }
        if self.latched == 0 {
            self.first_cycle = Some(cycle);
        }
        self.latched |= flags;
        if let Some(a) = axis {
            // Axes are below MAX_AXES (<= 64); a larger index marks the top bit rather
            // than overflowing.
            self.axis_mask |= 1 << a.min(u64::BITS as usize - 1);
        }
    }

    pub fn is_faulted(&self) -> bool {
        self.latched != 0
    }

    pub fn flags(&self) -> u32 {
        self.latched
    }

    /// Bit `k` set: axis `k` raised a latched fault.
    pub fn axis_mask(&self) -> u64 {
        self.axis_mask
    }

    /// Cycle at which the first latched fault was raised.
    pub fn first_cycle(&self) -> Option<u64> {
        self.first_cycle
    }

    /// Clear, unless any condition in `present_now` is still there (an e-stop clears only
    /// by this explicit command, so it is never "present").
    pub fn clear(&mut self, present_now: u32) -> Result<(), FaultClearError> {
        let still = present_now & self.latched;
        if still != 0 {
            return Err(FaultClearError::StillPresent(still));
        }
        *self = Self::default();
        Ok(())
    }
}

/// Human-readable list of fault flags (not real-time: allocates).
pub fn describe_faults(flags: u32) -> String {
    let names: Vec<&str> = fault::descriptions(flags).collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> AxisLimits {
        AxisLimits {
            current_limit_a: 5.0,
            torque_limit_nm: 1.2,
            position_min_rad: -10.0,
            position_max_rad: 10.0,
            velocity_max_rad_s: 100.0,
            max_position_jump_rad: 0.5,
            feedback_missing_cycles: 3,
        }
    }

    fn ok(p: f64) -> AxisObservation {
        AxisObservation {
            fresh: true,
            position_rad: p,
            velocity_rad_s: 1.0,
            drive_fault: false,
            heartbeat_lost: false,
            command_nm: 0.01,
            sample_periods: 0,
            estimate_finite: true,
        }
    }

    #[test]
    fn each_condition_raises_its_flag() {
        let mut s = AxisSupervisor::new(limits());
        assert_eq!(s.check(&ok(0.0), 1), 0);
        assert_eq!(s.check(&ok(0.6), 1), fault::POSITION_JUMP);
        // Two periods passed (an overrun skipped one): 0.6 rad more is allowed.
        assert_eq!(s.check(&ok(1.2), 2), 0);
        assert_eq!(
            s.check(&ok(10.5), 1),
            fault::POSITION_JUMP | fault::LIMIT_POSITION
        );
        let mut s = AxisSupervisor::new(limits());
        assert_eq!(
            s.check(
                &AxisObservation {
                    velocity_rad_s: 101.0,
                    ..ok(0.0)
                },
                1
            ),
            fault::LIMIT_VELOCITY
        );
        assert_eq!(
            s.check(
                &AxisObservation {
                    position_rad: f64::NAN,
                    ..ok(0.0)
                },
                1
            ),
            fault::NON_FINITE
        );
        assert_eq!(
            s.check(
                &AxisObservation {
                    command_nm: f64::INFINITY,
                    ..ok(0.0)
                },
                1
            ),
            fault::NON_FINITE
        );
        assert_eq!(
            s.check(
                &AxisObservation {
                    drive_fault: true,
                    ..ok(0.0)
                },
                1
            ),
            fault::DRIVE_FAULT
        );
        assert_eq!(
            s.check(
                &AxisObservation {
                    heartbeat_lost: true,
                    ..ok(0.0)
                },
                1
            ),
            fault::HEARTBEAT_LOST
        );
    }

    #[test]
    fn feedback_lost_after_n_missing_cycles_only() {
        let mut s = AxisSupervisor::new(limits());
        let missing = AxisObservation {
            fresh: false,
            ..ok(0.0)
        };
        assert_eq!(s.check(&missing, 1), 0);
        assert_eq!(s.check(&missing, 1), 0);
        assert_eq!(s.check(&missing, 1), fault::FEEDBACK_LOST);
        // One fresh sample resets the count.
        assert_eq!(s.check(&ok(0.0), 1), 0);
        assert_eq!(s.check(&missing, 1), 0);
    }

    #[test]
    fn allowed_jump_grows_with_the_periods_since_the_last_fresh_sample() {
        let mut s = AxisSupervisor::new(limits());
        let missing = AxisObservation {
            fresh: false,
            ..ok(0.0)
        };
        assert_eq!(s.check(&ok(0.0), 1), 0);
        assert_eq!(s.check(&missing, 1), 0);
        // Two periods since the last sample: 2 * 0.5 rad allowed.
        assert_eq!(s.check(&ok(0.9), 1), 0);
        assert_eq!(s.check(&missing, 1), 0);
        assert_eq!(s.check(&ok(2.0), 1), fault::POSITION_JUMP);
    }

    #[test]
    fn latch_holds_until_cleared_and_refuses_while_present() {
        let mut l = FaultLatch::default();
        l.raise(fault::FEEDBACK_LOST, Some(1), 42);
        l.raise(fault::BUS_OFF, None, 50);
        assert!(l.is_faulted());
        assert_eq!(l.axis_mask(), 0b10);
        assert_eq!(l.first_cycle(), Some(42));
        // The last axis of a full console (63) has its own bit.
        l.raise(fault::FEEDBACK_LOST, Some(63), 51);
        assert_eq!(l.axis_mask(), 1 << 63 | 0b10);
        assert_eq!(
            l.clear(fault::BUS_OFF),
            Err(FaultClearError::StillPresent(fault::BUS_OFF))
        );
        assert!(l.is_faulted());
        assert_eq!(l.clear(0), Ok(()));
        assert!(!l.is_faulted() && l.first_cycle().is_none());
        assert_eq!(
            describe_faults(fault::BUS_OFF | fault::ESTOP),
            "CAN bus-off, emergency stop"
        );
    }
}
