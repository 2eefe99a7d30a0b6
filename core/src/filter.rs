//! Discrete first-order low-pass filters `g/(s+g)` and cut-off checks (pure, real-time safe).
//!
//! Forward Euler (`y += g*T*(u - y)`) is unstable for `g*T > 2` — a "1000 Hz" cut-off is
//! g = 6283 rad/s, so g*T = 6.3 at 1 kHz — and is therefore not offered. Both forms here
//! are stable for every g > 0:
//! - [`Discretization::ZeroOrderHold`]: the pole is exact, `a = exp(-g*T)`, and
//!   `y[k] = a*y[k-1] + (1 - a)*u[k]`; exact for an input that is constant over the period
//!   that ends at sample k.
//! - [`Discretization::Tustin`]: bilinear, `p = (2 - g*T)/(2 + g*T)`,
//!   `y[k] = p*y[k-1] + q*(u[k] + u[k-1])`, `q = g*T/(2 + g*T)`. Its pole goes negative
//!   (ringing) for g*T > 2 and the frequency axis is warped; it is offered because it is
//!   the textbook choice, not because it is better here.
//!
//! Both have unit DC gain, so a constant input is reproduced exactly in steady state.

use crate::units::{nyquist_rad_s, rad_s_to_hz};

/// How a continuous first-order filter becomes a difference equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Discretization {
    /// Step-invariant with the input sampled at the end of the period (exact pole).
    #[default]
    ZeroOrderHold,
    /// Bilinear (Tustin) transform without pre-warping.
    Tustin,
}

/// Coefficients of `y[k] = pole*y[k-1] + b0*u[k] + b1*u[k-1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderCoeffs {
    pub pole: f64,
    pub b0: f64,
    pub b1: f64,
}

impl FirstOrderCoeffs {
    /// Coefficients of `g/(s+g)` at sampling period `period_s`.
    ///
    /// `cutoff_rad_s` must be positive and finite (checked by [`check_cutoff`] at
    /// configuration time); a non-positive cut-off gives a filter that holds its state.
    pub fn low_pass(cutoff_rad_s: f64, period_s: f64, method: Discretization) -> Self {
        let gt = (cutoff_rad_s * period_s).max(0.0);
        match method {
            Discretization::ZeroOrderHold => {
                let pole = (-gt).exp();
                Self {
                    pole,
                    b0: 1.0 - pole,
                    b1: 0.0,
                }
            }
            Discretization::Tustin => {
                let q = gt / (2.0 + gt);
                Self {
                    pole: (2.0 - gt) / (2.0 + gt),
                    b0: q,
                    b1: q,
                }
            }
        }
    }

    /// Discrete-equivalent bandwidth `(1 - pole)/T`, rad/s: the factor that multiplies
    /// `J*omega` in the discrete pseudo-derivative. Equals g for g*T << 1 and saturates at
    /// 1/T (ZOH) as g grows: no observer sampled at T can be faster than that.
    pub fn equivalent_bandwidth_rad_s(&self, period_s: f64) -> f64 {
        (1.0 - self.pole) / period_s
    }
}

/// A first-order low-pass filter with its state.
///
/// Real-time safe: no allocation, no locks, constant time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    coeffs: FirstOrderCoeffs,
    y: f64,
    u_prev: f64,
}

impl LowPass {
    pub fn new(cutoff_rad_s: f64, period_s: f64, method: Discretization) -> Self {
        Self::from_coeffs(FirstOrderCoeffs::low_pass(cutoff_rad_s, period_s, method))
    }

    pub fn from_coeffs(coeffs: FirstOrderCoeffs) -> Self {
        Self {
            coeffs,
            y: 0.0,
            u_prev: 0.0,
        }
    }

    /// Set output and remembered input to `value` (bumpless start from a known level).
    pub fn reset(&mut self, value: f64) {
        self.y = value;
        self.u_prev = value;
    }

    /// Feed one sample, return the new output. Real-time safe.
    pub fn update(&mut self, u: f64) -> f64 {
        let c = self.coeffs;
        self.y = c.pole * self.y + c.b0 * u + c.b1 * self.u_prev;
        self.u_prev = u;
        self.y
    }

    pub fn output(&self) -> f64 {
        self.y
    }

    pub fn coeffs(&self) -> FirstOrderCoeffs {
        self.coeffs
    }
}

/// What a cut-off means at a given sampling period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CutoffVerdict {
    /// Below `NEAR_NYQUIST_FRACTION` of Nyquist.
    Ok,
    /// Realisable but close to Nyquist: the discrete filter is far from the continuous one.
    NearNyquist { cutoff_hz: f64, nyquist_hz: f64 },
    /// Above Nyquist: the filter degenerates to (almost) no filtering; the effective
    /// bandwidth is limited to about 1/T.
    AboveNyquist {
        cutoff_hz: f64,
        nyquist_hz: f64,
        effective_hz: f64,
    },
}

/// Fraction of Nyquist above which a cut-off is reported as near Nyquist.
pub const NEAR_NYQUIST_FRACTION: f64 = 0.25;

/// Error for a cut-off that cannot be used at all.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CutoffCheckError {
    /// Zero, negative, NaN or infinite.
    #[error("cut-off {cutoff_rad_s} rad/s is not a positive finite number; give a value > 0")]
    NotPositiveFinite { cutoff_rad_s: f64 },
    /// Sampling period zero, negative or not finite.
    #[error("sampling period {period_s} s must be positive and finite")]
    BadPeriod { period_s: f64 },
}

/// Classify a cut-off against the sampling period, with the numbers for a message.
pub fn check_cutoff(cutoff_rad_s: f64, period_s: f64) -> Result<CutoffVerdict, CutoffCheckError> {
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(CutoffCheckError::BadPeriod { period_s });
    }
    if !(cutoff_rad_s.is_finite() && cutoff_rad_s > 0.0) {
        return Err(CutoffCheckError::NotPositiveFinite { cutoff_rad_s });
    }
    let nyquist = nyquist_rad_s(period_s);
    let cutoff_hz = rad_s_to_hz(cutoff_rad_s);
    let nyquist_hz = rad_s_to_hz(nyquist);
    Ok(if cutoff_rad_s > nyquist {
        let c = FirstOrderCoeffs::low_pass(cutoff_rad_s, period_s, Discretization::ZeroOrderHold);
        CutoffVerdict::AboveNyquist {
            cutoff_hz,
            nyquist_hz,
            effective_hz: rad_s_to_hz(c.equivalent_bandwidth_rad_s(period_s)),
        }
    } else if cutoff_rad_s > NEAR_NYQUIST_FRACTION * nyquist {
        CutoffVerdict::NearNyquist {
            cutoff_hz,
            nyquist_hz,
        }
    } else {
        CutoffVerdict::Ok
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::hz_to_rad_s;

    #[test]
    fn zoh_step_response_is_exact_exponential() {
        // g = 100 rad/s, T = 1 ms: y[k] = 1 - exp(-0.1*k) for a unit step.
        let mut f = LowPass::new(100.0, 1e-3, Discretization::ZeroOrderHold);
        for k in 1..=50 {
            let y = f.update(1.0);
            let expect = 1.0 - (-0.1 * k as f64).exp();
            assert!((y - expect).abs() < 1e-12, "k={k}: {y} vs {expect}");
        }
    }

    #[test]
    fn zoh_impulse_response_decays_by_pole() {
        let mut f = LowPass::new(100.0, 1e-3, Discretization::ZeroOrderHold);
        let a = (-0.1f64).exp();
        assert!((f.update(1.0) - (1.0 - a)).abs() < 1e-15);
        assert!((f.update(0.0) - a * (1.0 - a)).abs() < 1e-15);
        assert!((f.update(0.0) - a * a * (1.0 - a)).abs() < 1e-15);
    }

    #[test]
    fn tustin_step_response_closed_form() {
        // gT = 0.5: p = 1.5/2.5 = 0.6, q = 0.2; y1 = 0.2, y2 = 0.6*0.2 + 0.4 = 0.52.
        let mut f = LowPass::new(500.0, 1e-3, Discretization::Tustin);
        assert!((f.update(1.0) - 0.2).abs() < 1e-15);
        assert!((f.update(1.0) - 0.52).abs() < 1e-15);
        for _ in 0..200 {
            f.update(1.0);
        }
        assert!((f.output() - 1.0).abs() < 1e-12, "unit DC gain");
    }

    #[test]
    fn stable_where_forward_euler_is_not() {
        // 1000 Hz at 1 kHz sampling: gT = 6.28. Forward Euler would multiply the error by
        // |1 - gT| = 5.28 per step; both forms here converge.
        for m in [Discretization::ZeroOrderHold, Discretization::Tustin] {
            let mut f = LowPass::new(hz_to_rad_s(1000.0), 1e-3, m);
            let c = f.coeffs();
            assert!(c.pole.abs() < 1.0, "{m:?} pole {}", c.pole);
            for _ in 0..100 {
                f.update(2.5);
            }
            assert!((f.output() - 2.5).abs() < 1e-9);
        }
    }

    #[test]
    fn cutoff_verdicts_carry_numbers() {
        assert_eq!(check_cutoff(hz_to_rad_s(30.0), 1e-3), Ok(CutoffVerdict::Ok));
        match check_cutoff(hz_to_rad_s(1000.0), 1e-3).unwrap() {
            CutoffVerdict::AboveNyquist {
                cutoff_hz,
                nyquist_hz,
                effective_hz,
            } => {
                assert!((cutoff_hz - 1000.0).abs() < 1e-9);
                assert!((nyquist_hz - 500.0).abs() < 1e-9);
                // (1 - exp(-2*pi))/T/(2*pi) = 158.86 Hz.
                let expect =
                    (1.0 - (-std::f64::consts::TAU).exp()) * 1000.0 / std::f64::consts::TAU;
                assert!((effective_hz - expect).abs() < 1e-9);
            }
            v => panic!("expected AboveNyquist, got {v:?}"),
        }
        assert!(matches!(
            check_cutoff(hz_to_rad_s(200.0), 1e-3),
            Ok(CutoffVerdict::NearNyquist { .. })
        ));
        assert!(check_cutoff(f64::NAN, 1e-3).is_err());
        assert!(check_cutoff(10.0, 0.0).is_err());
    }
}
