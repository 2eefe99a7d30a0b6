//! Velocity from a quantised encoder position by pseudo-differentiation.

use crate::filter::{Discretization, FirstOrderCoeffs, LowPass};

/// `omega_hat = g_v*s/(s+g_v) * theta`, realised as a first-order low-pass of the backward
/// difference `(theta[k] - theta[k-1])/T`. The difference is the exact mean velocity over
/// the period; the filter (cut-off g_v) trades encoder-quantisation noise (one count per
/// period is `q/T` rad/s) for lag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityEstimator {
    period_s: f64,
    lpf: LowPass,
    theta_prev_rad: f64,
    raw_prev_rad_s: f64,
    primed: bool,
    /// Sampling periods between the last sample and the next one (> 1 after an overrun
    /// skipped periods): the difference is divided by the time that really passed.
    periods_since_last: u32,
}

/// One velocity sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocitySample {
    /// Mean velocity over the period just ended, unfiltered, rad/s.
    pub raw_rad_s: f64,
    /// Velocity at the start of that period, `(raw[k] + raw[k-1])/2`, rad/s.
    pub previous_instant_rad_s: f64,
    /// Filtered estimate, rad/s.
    pub filtered_rad_s: f64,
}

impl VelocityEstimator {
    pub fn new(cutoff_rad_s: f64, period_s: f64, method: Discretization) -> Self {
        Self {
            period_s,
            lpf: LowPass::new(cutoff_rad_s, period_s, method),
            theta_prev_rad: 0.0,
            raw_prev_rad_s: 0.0,
            primed: false,
            periods_since_last: 1,
        }
    }

    /// The filter's coefficients, so other signals can be delayed by the same amount.
    pub fn coeffs(&self) -> FirstOrderCoeffs {
        self.lpf.coeffs()
    }

    /// Feed the measured position of sample k. The first sample gives zero velocity.
    /// Real-time safe.
    pub fn update(&mut self, theta_rad: f64) -> VelocitySample {
        if !self.primed {
            self.primed = true;
            self.theta_prev_rad = theta_rad;
            self.lpf.reset(0.0);
            return VelocitySample::default();
        }
        let raw = (theta_rad - self.theta_prev_rad)
            / (self.period_s * f64::from(self.periods_since_last));
        self.periods_since_last = 1;
        let previous_instant = 0.5 * (raw + self.raw_prev_rad_s);
        self.theta_prev_rad = theta_rad;
        self.raw_prev_rad_s = raw;
        VelocitySample {
            raw_rad_s: raw,
            previous_instant_rad_s: previous_instant,
            filtered_rad_s: self.lpf.update(raw),
        }
    }

    /// The next sample comes `periods` sampling periods after the last one (the loop
    /// skipped `periods - 1` after an overrun). Without this, a skipped period reads as
    /// twice the speed. Real-time safe.
    pub fn note_elapsed_periods(&mut self, periods: u32) {
        self.periods_since_last = periods.max(1);
    }

    /// Last filtered velocity, rad/s.
    pub fn velocity_rad_s(&self) -> f64 {
        self.lpf.output()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_velocity_is_recovered_through_quantisation() {
        // 10 rad/s sampled at 1 kHz with the paper's encoder (6.2591e-6 rad/count):
        // each raw difference is 10 rad/s +- one count/T = 6.26e-3 rad/s.
        let q = std::f64::consts::TAU / 1_003_846.0;
        let mut v = VelocityEstimator::new(1000.0, 1e-3, Discretization::ZeroOrderHold);
        let mut last = VelocitySample::default();
        for k in 0..2000 {
            let theta = 10.0 * k as f64 * 1e-3 + 0.3;
            last = v.update((theta / q).floor() * q);
        }
        assert!((last.raw_rad_s - 10.0).abs() <= q / 1e-3 + 1e-9);
        assert!((last.filtered_rad_s - 10.0).abs() < q / 1e-3);
    }

    #[test]
    fn skipped_periods_do_not_read_as_speed() {
        // 2 rad/s; the third sample comes three periods after the second.
        let mut v = VelocityEstimator::new(1e6, 1e-3, Discretization::ZeroOrderHold);
        v.update(0.0);
        v.update(0.002);
        v.note_elapsed_periods(3);
        let s = v.update(0.008);
        assert!((s.raw_rad_s - 2.0).abs() < 1e-9, "{}", s.raw_rad_s);
        // And back to one period.
        assert!((v.update(0.010).raw_rad_s - 2.0).abs() < 1e-9);
    }

    #[test]
    fn ramp_in_position_gives_exact_difference() {
        let mut v = VelocityEstimator::new(200.0, 1e-3, Discretization::ZeroOrderHold);
        v.update(1.0);
        let s = v.update(1.002);
        assert!((s.raw_rad_s - 2.0).abs() < 1e-9);
        // previous_instant averages with the (zero) start.
        assert!((s.previous_instant_rad_s - 1.0).abs() < 1e-9);
        // First filtered step: (1 - exp(-0.2))*2.
        assert!((s.filtered_rad_s - (1.0 - (-0.2f64).exp()) * 2.0).abs() < 1e-9);
    }
}
