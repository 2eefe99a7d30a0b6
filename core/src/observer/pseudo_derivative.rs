//! The discrete pseudo-derivative torque observer shared by DOB and RTOB.

use crate::filter::{Discretization, FirstOrderCoeffs};

/// `tau_hat = LPF(u + g_d*J*omega) - g_d*J*omega`, discretised so that it equals the
/// low-pass filter applied to `u - J*(omega[k] - omega[k-1])/T`.
///
/// `u` is the torque the observer knows about (N*m, e.g. `Kt_n*i`), `omega` the velocity
/// (rad/s), and `g_d = (1 - pole)/T` the discrete-equivalent bandwidth. Using the
/// continuous g in place of g_d — the naive discretisation of eq. 34 — over-weights
/// acceleration by `g*T/(1 - exp(-g*T))`: 6.3x for a 1000 Hz cut-off at 1 kHz.
///
/// In state form, with `z = tau_hat + g_d*J*omega`:
/// `z[k] = pole*z[k-1] + b0*u[k] + b1*u[k-1] + (1 - pole)*g_d*J*omega[k-1]`.
/// With [`Discretization::ZeroOrderHold`] this is exact when torque and acceleration are
/// constant over each period; with Tustin it is the bilinear image of eq. 34.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PseudoDerivativeObserver {
    coeffs: FirstOrderCoeffs,
    /// g_d*J, N*m*s/rad.
    gain_j: f64,
    z: f64,
    u_prev: f64,
    omega_prev: f64,
    primed: bool,
    cutoff_rad_s: f64,
    inertia_kg_m2: f64,
    period_s: f64,
    method: Discretization,
    /// Sampling periods the next update spans (more than 1 after skipped samples).
    next_periods: u32,
}

impl PseudoDerivativeObserver {
    /// Observer with cut-off `cutoff_rad_s` for inertia `inertia_kg_m2` at period `period_s`.
    pub fn new(
        cutoff_rad_s: f64,
        inertia_kg_m2: f64,
        period_s: f64,
        method: Discretization,
    ) -> Self {
        let coeffs = FirstOrderCoeffs::low_pass(cutoff_rad_s, period_s, method);
        Self {
            coeffs,
            gain_j: coeffs.equivalent_bandwidth_rad_s(period_s) * inertia_kg_m2,
            z: 0.0,
            u_prev: 0.0,
            omega_prev: 0.0,
            primed: false,
            cutoff_rad_s,
            inertia_kg_m2,
            period_s,
            method,
            next_periods: 1,
        }
    }

    /// Change the inertia `J` from the next update on (a nominal inertia that follows an
    /// arm's posture). The estimate carries on from its present value: the state is
    /// re-expressed with the new gain, so a change of `J` alone makes no step. Real-time
    /// safe.
    pub fn set_inertia(&mut self, inertia_kg_m2: f64) {
        let tau = self.z - self.gain_j * self.omega_prev;
        self.inertia_kg_m2 = inertia_kg_m2;
        self.gain_j = self.coeffs.equivalent_bandwidth_rad_s(self.period_s) * inertia_kg_m2;
        self.z = tau + self.gain_j * self.omega_prev;
    }

    pub fn inertia_kg_m2(&self) -> f64 {
        self.inertia_kg_m2
    }

    /// The next sample comes `periods` sampling periods after the last (an overrun or
    /// missing feedback skipped some): that one update uses the filter discretised over
    /// the whole interval, so with [`Discretization::ZeroOrderHold`] a gap changes nothing
    /// for piecewise-constant torque and constant acceleration. Real-time safe.
    pub fn note_elapsed_periods(&mut self, periods: u32) {
        self.next_periods = periods.max(1);
    }

    /// Feed the known torque `u_nm` and velocity `omega_rad_s` of sample k; returns the
    /// estimate, N*m. The first sample initialises the state to `tau_hat = 0` (no
    /// acceleration history yet). Real-time safe.
    pub fn update(&mut self, u_nm: f64, omega_rad_s: f64) -> f64 {
        if !self.primed {
            self.primed = true;
            self.z = self.gain_j * omega_rad_s;
            self.u_prev = u_nm;
            self.omega_prev = omega_rad_s;
            return 0.0;
        }
        let n = std::mem::replace(&mut self.next_periods, 1);
        let (c, gain_j) = if n > 1 {
            let span_s = f64::from(n) * self.period_s;
            let c = FirstOrderCoeffs::low_pass(self.cutoff_rad_s, span_s, self.method);
            (c, c.equivalent_bandwidth_rad_s(span_s) * self.inertia_kg_m2)
        } else {
            (self.coeffs, self.gain_j)
        };
        // z is defined with the one-period gain; re-express it with this update's gain.
        let tau_prev = self.z - self.gain_j * self.omega_prev;
        let z = c.pole * (tau_prev + gain_j * self.omega_prev)
            + c.b0 * u_nm
            + c.b1 * self.u_prev
            + (1.0 - c.pole) * gain_j * self.omega_prev;
        let tau = z - gain_j * omega_rad_s;
        self.z = tau + self.gain_j * omega_rad_s;
        self.u_prev = u_nm;
        self.omega_prev = omega_rad_s;
        tau
    }

    /// Current estimate, N*m.
    pub fn estimate_nm(&self) -> f64 {
        self.z - self.gain_j * self.omega_prev
    }

    /// Forget history (the next sample re-initialises).
    pub fn reset(&mut self) {
        self.primed = false;
        self.z = 0.0;
    }
}

#[cfg(test)]
mod tests {

    /// Changing J makes no step: the next estimate is what the old J's observer would have
    /// given plus the new J's own response; at constant acceleration the observer settles
    /// on `u - J_new*a` (the new nominal plant's disturbance).
    #[test]
    fn a_new_inertia_continues_the_estimate_without_a_step() {
        let (j0, j1, a, u) = (2e-5, 6e-5, 300.0, 0.01);
        let period_s = 1e-3;
        let obs =
            |j| PseudoDerivativeObserver::new(200.0, j, period_s, Discretization::ZeroOrderHold);
        let (mut changed, mut kept) = (obs(j0), obs(j0));
        let mut omega = 0.0;
        let mut last = 0.0;
        for _ in 0..200 {
            last = changed.update(u, omega);
            kept.update(u, omega);
            omega += a * period_s;
        }
        assert!((last - (u - j0 * a)).abs() < 1e-9, "{last}");
        changed.set_inertia(j1);
        assert_eq!(changed.inertia_kg_m2(), j1);
        let next = changed.update(u, omega);
        // One step of the low-pass towards the new target: between old and new values.
        let pole = (-200.0 * period_s).exp();
        let expect = pole * last + (1.0 - pole) * (u - j1 * a);
        assert!((next - expect).abs() < 1e-9, "{next} vs {expect}");
        for _ in 0..200 {
            omega += a * period_s;
            last = changed.update(u, omega);
        }
        assert!((last - (u - j1 * a)).abs() < 1e-9, "{last}");
    }

    use super::*;

    /// Reference: the same low-pass applied to the explicit difference form.
    fn explicit(c: FirstOrderCoeffs, j: f64, t: f64, u: &[f64], w: &[f64]) -> Vec<f64> {
        let mut y = 0.0;
        let mut x_prev = 0.0;
        let mut out = vec![0.0];
        for k in 1..u.len() {
            let x = u[k] - j * (w[k] - w[k - 1]) / t;
            if k == 1 {
                x_prev = x;
            }
            y = c.pole * y + c.b0 * x + c.b1 * x_prev;
            x_prev = x;
            out.push(y);
        }
        out
    }

    #[test]
    fn zoh_form_equals_filtered_difference() {
        let (t, j, g) = (1e-3, 2e-5, 600.0);
        let u: Vec<f64> = (0..200).map(|k| (k as f64 * 0.05).sin() * 0.1).collect();
        let w: Vec<f64> = (0..200).map(|k| (k as f64 * 0.03).cos() * 20.0).collect();
        let mut obs = PseudoDerivativeObserver::new(g, j, t, Discretization::ZeroOrderHold);
        let got: Vec<f64> = u.iter().zip(&w).map(|(&u, &w)| obs.update(u, w)).collect();
        let c = FirstOrderCoeffs::low_pass(g, t, Discretization::ZeroOrderHold);
        // The explicit form starts its filter at 0 too; compare after the first sample.
        let want = explicit(c, j, t, &u, &w);
        for k in 1..200 {
            assert!(
                (got[k] - want[k]).abs() < 1e-12,
                "k={k}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }

    #[test]
    fn constant_disturbance_under_constant_acceleration_is_exact() {
        // J*alpha = u - d with u = 0.05 N*m, d = 0.02 N*m: alpha = 1500 rad/s^2.
        // omega[k] = alpha*k*T, so the acceleration term is exact and tau_hat -> d.
        let (t, j, d, u) = (1e-3, 2e-5, 0.02, 0.05);
        let alpha = (u - d) / j;
        for m in [Discretization::ZeroOrderHold, Discretization::Tustin] {
            let mut obs = PseudoDerivativeObserver::new(188.5, j, t, m);
            let mut est = 0.0;
            for k in 0..400 {
                est = obs.update(u, alpha * k as f64 * t);
            }
            assert!((est - d).abs() < 1e-12, "{m:?}: {est}");
        }
    }

    #[test]
    fn skipped_samples_change_nothing_under_zoh() {
        // Constant torque and acceleration: sampled every period, or with gaps of 3 and
        // 7 periods, the estimate at the common instants is the same d*(1 - pole^k).
        let (t, j, d, u) = (1e-3, 2e-5, 0.02, 0.05);
        let alpha = (u - d) / j;
        let m = Discretization::ZeroOrderHold;
        let mut every = PseudoDerivativeObserver::new(188.5, j, t, m);
        let full: Vec<f64> = (0..300)
            .map(|k| every.update(u, alpha * k as f64 * t))
            .collect();
        let mut gaps = PseudoDerivativeObserver::new(188.5, j, t, m);
        let mut k = 0usize;
        let mut checked = 0;
        while k < 300 {
            let est = gaps.update(u, alpha * k as f64 * t);
            assert!((est - full[k]).abs() < 1e-12, "k={k}: {est} vs {}", full[k]);
            checked += 1;
            let step = if k == 50 {
                3
            } else if k == 120 {
                7
            } else {
                1
            };
            gaps.note_elapsed_periods(step);
            k += step as usize;
        }
        assert_eq!(checked, 300 - 2 - 6);
        // Without the correction the gap reads as a 3x acceleration.
        let mut naive = PseudoDerivativeObserver::new(188.5, j, t, m);
        let mut last = 0.0;
        for k in (0..=50).chain([53]) {
            last = naive.update(u, alpha * k as f64 * t);
        }
        assert!((last - full[53]).abs() > 1e-3, "{last} vs {}", full[53]);
    }
}
