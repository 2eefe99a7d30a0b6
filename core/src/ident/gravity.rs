//! Gravity amplitude and angle offset from a slow sweep of the link.
//!
//! `tau = a*cos(theta_L) + b*sin(theta_L) = K*cos(theta_L + phi)` with `K = sqrt(a^2 + b^2)`
//! and `phi = atan2(-b, a)`: linear in (a, b), so no iteration and no initial guess.
//! K is motor side, `K = (r/eta)*m*g*l_c`; phi is [`crate::model::LinkParams::angle_offset_rad`].

use nalgebra::{DMatrix, DVector};

use super::{lsq, IdentError};
use crate::model::GearboxParams;

/// Default largest condition number of the `[cos, sin]` regressors (unscaled: both are
/// dimensionless). A uniform sweep of about 0.35 rad (20 deg) meets it; shorter sweeps leave
/// amplitude and offset trading off against each other.
pub const GRAVITY_MAX_CONDITION: f64 = 10.0;

/// Gravity torque fitted as `K*cos(theta_L + phi)`, motor side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityFit {
    /// Amplitude K at the motor shaft, `(r/eta)*m*g*l_c`, N*m (never negative).
    pub amplitude_nm: f64,
    /// Standard error of K (first-order propagation from a and b), N*m.
    pub amplitude_std_nm: f64,
    /// Offset phi in (-pi, pi], rad, as in `cos(theta_L + phi)`.
    pub offset_rad: f64,
    /// Standard error of phi, rad (infinite when K is exactly zero).
    pub offset_std_rad: f64,
    /// Raw coefficient a of `cos(theta_L)`, N*m.
    pub cos_coeff_nm: f64,
    /// Raw coefficient b of `sin(theta_L)`, N*m.
    pub sin_coeff_nm: f64,
    /// RMS of the fit residual, N*m (of the joint fit when fitted with friction).
    pub residual_rms_nm: f64,
    /// Condition number of the (column-scaled) regressors of the fit.
    pub condition_number: f64,
    /// Samples that entered the fit.
    pub samples_used: usize,
}

impl GravityFit {
    /// Fitted gravity torque at the motor for link angle `theta_load_rad`, N*m.
    pub fn torque_nm(&self, theta_load_rad: f64) -> f64 {
        self.amplitude_nm * (theta_load_rad + self.offset_rad).cos()
    }

    /// Link-side amplitude `m*g*l_c = K*eta/r`, N*m (for comparing with
    /// [`crate::model::LinkParams::gravity_amplitude_load_nm`]).
    pub fn amplitude_load_nm(&self, gearbox: &GearboxParams) -> f64 {
        self.amplitude_nm / gearbox.load_to_motor_torque()
    }

    /// Builds the fit from `(a, b)` and their covariance `[var_a, cov_ab, var_b]`, N*m^2.
    pub(crate) fn from_coefficients(
        a: f64,
        b: f64,
        covariance: [f64; 3],
        residual_rms_nm: f64,
        condition_number: f64,
        samples_used: usize,
    ) -> Self {
        let [var_a, cov_ab, var_b] = covariance;
        let k2 = a * a + b * b;
        let k = k2.sqrt();
        // dK = (a da + b db)/K, dphi = (b da - a db)/K^2.
        let (amplitude_std_nm, offset_std_rad) = if k > 0.0 {
            let var_k = (a * a * var_a + 2.0 * a * b * cov_ab + b * b * var_b) / k2;
            let var_phi = (b * b * var_a - 2.0 * a * b * cov_ab + a * a * var_b) / (k2 * k2);
            (var_k.max(0.0).sqrt(), var_phi.max(0.0).sqrt())
        } else {
            ((var_a.max(0.0) + var_b.max(0.0)).sqrt(), f64::INFINITY)
        };
        Self {
            amplitude_nm: k,
            amplitude_std_nm,
            offset_rad: (-b).atan2(a),
            offset_std_rad,
            cos_coeff_nm: a,
            sin_coeff_nm: b,
            residual_rms_nm,
            condition_number,
            samples_used,
        }
    }
}

/// Fits gravity to `(theta_load_rad, tau_motor_nm)` samples of a slow sweep, with friction
/// already removed (e.g. the average of an up and a down sweep), using
/// [`GRAVITY_MAX_CONDITION`].
pub fn fit_gravity(samples: &[(f64, f64)]) -> Result<GravityFit, IdentError> {
    fit_gravity_with_max_condition(samples, GRAVITY_MAX_CONDITION)
}

/// [`fit_gravity`] with a caller-chosen condition limit `max_condition >= 1` (dimensionless),
/// for joints whose range is shorter than the default demands.
pub fn fit_gravity_with_max_condition(
    samples: &[(f64, f64)],
    max_condition: f64,
) -> Result<GravityFit, IdentError> {
    check_max_condition(max_condition)?;
    if let Some(index) = samples
        .iter()
        .position(|&(th, tau)| !(th.is_finite() && tau.is_finite()))
    {
        return Err(IdentError::NonFinite { index });
    }
    let n = samples.len();
    if n < 3 {
        return Err(IdentError::TooFewSamples { needed: 3, got: n });
    }
    let a = DMatrix::from_fn(n, 2, |i, j| trig(samples[i].0, j));
    let b = DVector::from_iterator(n, samples.iter().map(|s| s.1));
    let fit = lsq::solve(&a, &b, &[1.0, 1.0])?;
    if fit.rank < 2 || fit.condition > max_condition {
        return Err(sweep_too_short(
            samples.iter().map(|s| s.0),
            fit.condition,
            max_condition,
        ));
    }
    let c = &fit.covariance;
    Ok(GravityFit::from_coefficients(
        fit.coefficients[0],
        fit.coefficients[1],
        [c[(0, 0)], c[(0, 1)], c[(1, 1)]],
        fit.residual_rms,
        fit.condition,
        n,
    ))
}

/// `cos(theta)` for column 0, `sin(theta)` for column 1.
pub(crate) fn trig(theta_rad: f64, column: usize) -> f64 {
    if column == 0 {
        theta_rad.cos()
    } else {
        theta_rad.sin()
    }
}

/// Checks that the angles alone separate cos and sin (used inside joint fits).
pub(crate) fn check_sweep(theta_load_rad: &[f64], max_condition: f64) -> Result<(), IdentError> {
    let a = DMatrix::from_fn(theta_load_rad.len(), 2, |i, j| trig(theta_load_rad[i], j));
    let condition = lsq::condition_number(&a, &[1.0, 1.0])?;
    if condition > max_condition {
        Err(sweep_too_short(
            theta_load_rad.iter().copied(),
            condition,
            max_condition,
        ))
    } else {
        Ok(())
    }
}

pub(crate) fn check_max_condition(max_condition: f64) -> Result<(), IdentError> {
    if max_condition >= 1.0 {
        Ok(())
    } else {
        Err(IdentError::InvalidArgument {
            name: "max_condition",
            requirement: ">= 1 (a condition number)",
        })
    }
}

fn sweep_too_short(
    theta_load_rad: impl Iterator<Item = f64>,
    condition: f64,
    max_condition: f64,
) -> IdentError {
    let (lo, hi) = theta_load_rad.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
        (lo.min(t), hi.max(t))
    });
    IdentError::SweepTooShort {
        span_rad: (hi - lo).max(0.0),
        needed_rad: uniform_sweep_span_rad(max_condition),
        condition,
    }
}

/// Span delta of a uniform sweep whose `[cos, sin]` condition number equals `condition`, rad.
///
/// For angles uniform over any interval of length delta <= pi the condition number is
/// `sqrt((delta + sin delta)/(delta - sin delta))` (independent of where the interval lies),
/// falling from infinity to 1 at pi; solved here by bisection.
pub(crate) fn uniform_sweep_span_rad(condition: f64) -> f64 {
    if condition.is_nan() || condition <= 1.0 {
        return std::f64::consts::PI;
    }
    let cond_of = |d: f64| {
        let s = d.sin();
        if d - s > 0.0 {
            ((d + s) / (d - s)).sqrt()
        } else {
            f64::INFINITY
        }
    };
    let (mut lo, mut hi) = (0.0_f64, std::f64::consts::PI);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cond_of(mid) > condition {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::tests_support::{normal_equation_covariance, Rng};
    use crate::model::JointParams;

    /// n angles uniform over [start, start + span].
    fn sweep(start: f64, span: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| start + span * k as f64 / (n - 1) as f64)
            .collect()
    }

    #[test]
    fn exact_recovery_of_paper_joint_gravity() {
        let mut p = JointParams::paper_default();
        p.link.angle_offset_rad = 0.3;
        let samples: Vec<(f64, f64)> = sweep(-1.5, 3.0, 61)
            .into_iter()
            .map(|th| (th, p.gravity_motor_nm(th / p.gearbox.ratio)))
            .collect();
        let fit = fit_gravity(&samples).unwrap();
        let k = p.gearbox.load_to_motor_torque() * p.link.gravity_amplitude_load_nm();
        // 1e-12 relative on noise-free data.
        assert!((fit.amplitude_nm - k).abs() < 1e-12 * k);
        assert!((fit.offset_rad - 0.3).abs() < 1e-12);
        let mgl = p.link.gravity_amplitude_load_nm();
        assert!((fit.amplitude_load_nm(&p.gearbox) - mgl).abs() < 1e-12 * mgl);
        assert!((fit.torque_nm(0.7) - samples_at(&p, 0.7)).abs() < 1e-12 * k);
        assert!(fit.residual_rms_nm < 1e-12 * k);
        assert_eq!(fit.samples_used, 61);
    }

    fn samples_at(p: &JointParams, theta_load_rad: f64) -> f64 {
        p.gravity_motor_nm(theta_load_rad / p.gearbox.ratio)
    }

    #[test]
    fn offset_wraps_to_negative_half_turn() {
        // K*cos(theta - 2.5): phi = -2.5 must come back as -2.5, not 2*pi - 2.5.
        let samples: Vec<(f64, f64)> = sweep(0.0, 6.0, 40)
            .into_iter()
            .map(|th| (th, 0.02 * (th - 2.5).cos()))
            .collect();
        let fit = fit_gravity(&samples).unwrap();
        assert!((fit.offset_rad + 2.5).abs() < 1e-12);
        assert!((fit.amplitude_nm - 0.02).abs() < 1e-12 * 0.02);
    }

    #[test]
    fn noisy_sweep_within_four_standard_errors() {
        // K = 0.0245 N*m, phi = 0.4 rad, noise 1e-3 N*m, 400 samples over [-0.5, 1.5] rad
        // (asymmetric, so cov(a, b) != 0 and the cross terms matter).
        // Tolerances: |fit - true| < 4 reported std errors; reported std error within a
        // factor of 2 of sigma*sqrt((A^T A)^-1) propagated with the true a, b.
        let (k, phi, sigma) = (0.0245, 0.4, 1e-3);
        let mut rng = Rng::new(42);
        let thetas = sweep(-0.5, 2.0, 400);
        let samples: Vec<(f64, f64)> = thetas
            .iter()
            .map(|&th| (th, k * (th + phi).cos() + sigma * rng.normal()))
            .collect();
        let fit = fit_gravity(&samples).unwrap();
        let rows: Vec<Vec<f64>> = thetas.iter().map(|&t| vec![t.cos(), t.sin()]).collect();
        let cov = normal_equation_covariance(&rows, sigma);
        // Delta method written out here, independently of `from_coefficients`:
        // K = sqrt(a^2 + b^2), phi = atan2(-b, a) with a = K cos(phi), b = -K sin(phi).
        let (a, b) = (k * phi.cos(), -k * phi.sin());
        let (vaa, vab, vbb) = (cov[(0, 0)], cov[(0, 1)], cov[(1, 1)]);
        let theory_k = ((a * a * vaa + 2.0 * a * b * vab + b * b * vbb) / (k * k)).sqrt();
        let theory_phi = ((b * b * vaa - 2.0 * a * b * vab + a * a * vbb) / k.powi(4)).sqrt();
        assert!((fit.amplitude_nm - k).abs() < 4.0 * fit.amplitude_std_nm);
        assert!((fit.offset_rad - phi).abs() < 4.0 * fit.offset_std_rad);
        let ratio_k = fit.amplitude_std_nm / theory_k;
        let ratio_phi = fit.offset_std_rad / theory_phi;
        assert!((0.5..2.0).contains(&ratio_k), "{ratio_k}");
        assert!((0.5..2.0).contains(&ratio_phi), "{ratio_phi}");
        // Residual RMS is the noise level (within 20 % for 400 samples).
        assert!((fit.residual_rms_nm / sigma - 1.0).abs() < 0.2);
        // Propagation itself, exactly (1e-9 relative): the same formulas evaluated with the
        // fitted a, b and the residual-based s = rms*sqrt(n/(n-2)).
        let s = fit.residual_rms_nm * (400.0 / 398.0_f64).sqrt();
        let c = normal_equation_covariance(&rows, s);
        let (a, b, k2) = (fit.cos_coeff_nm, fit.sin_coeff_nm, fit.amplitude_nm.powi(2));
        let k_std = ((a * a * c[(0, 0)] + 2.0 * a * b * c[(0, 1)] + b * b * c[(1, 1)]) / k2).sqrt();
        let phi_std =
            ((b * b * c[(0, 0)] - 2.0 * a * b * c[(0, 1)] + a * a * c[(1, 1)]) / (k2 * k2)).sqrt();
        assert!((fit.amplitude_std_nm / k_std - 1.0).abs() < 1e-9);
        assert!((fit.offset_std_rad / phi_std - 1.0).abs() < 1e-9);
        assert!(c[(0, 1)].abs() > 0.1 * (c[(0, 0)] * c[(1, 1)]).sqrt());
    }

    #[test]
    fn tiny_sweep_is_too_short_and_says_the_span() {
        let samples: Vec<(f64, f64)> = sweep(0.8, 0.05, 50)
            .into_iter()
            .map(|th| (th, 0.02 * th.cos()))
            .collect();
        match fit_gravity(&samples) {
            Err(IdentError::SweepTooShort {
                span_rad,
                needed_rad,
                condition,
            }) => {
                assert!((span_rad - 0.05).abs() < 1e-12);
                assert!(condition > GRAVITY_MAX_CONDITION);
                assert!(needed_rad > 0.3 && needed_rad < 0.4, "{needed_rad}");
            }
            other => panic!("expected SweepTooShort, got {other:?}"),
        }
        // A looser limit accepts the same data.
        assert!(fit_gravity_with_max_condition(&samples, 1e3).is_ok());
    }

    #[test]
    fn needed_span_is_the_threshold_of_a_uniform_sweep() {
        // 5 % above the advertised span passes, 5 % below fails, wherever the sweep starts.
        let needed = uniform_sweep_span_rad(GRAVITY_MAX_CONDITION);
        for start in [-2.0, 0.0, 0.9] {
            let make = |span: f64| -> Vec<(f64, f64)> {
                sweep(start, span, 2001)
                    .into_iter()
                    .map(|th| (th, th.sin()))
                    .collect()
            };
            assert!(fit_gravity(&make(1.05 * needed)).is_ok());
            assert!(matches!(
                fit_gravity(&make(0.95 * needed)),
                Err(IdentError::SweepTooShort { .. })
            ));
        }
    }

    #[test]
    fn bad_inputs_are_reported() {
        let mut samples: Vec<(f64, f64)> =
            sweep(0.0, 3.0, 10).into_iter().map(|t| (t, 0.0)).collect();
        assert_eq!(
            fit_gravity(&samples[..2]).unwrap_err(),
            IdentError::TooFewSamples { needed: 3, got: 2 }
        );
        samples[6].1 = f64::NAN;
        assert_eq!(
            fit_gravity(&samples).unwrap_err(),
            IdentError::NonFinite { index: 6 }
        );
        assert!(matches!(
            fit_gravity_with_max_condition(&samples, f64::NAN),
            Err(IdentError::InvalidArgument { .. })
        ));
        // One angle repeated: cos and sin are collinear.
        let same = vec![(0.5, 0.01); 5];
        assert!(matches!(
            fit_gravity(&same),
            Err(IdentError::SweepTooShort { span_rad, .. }) if span_rad == 0.0
        ));
    }

    #[test]
    fn zero_gravity_has_infinite_offset_uncertainty() {
        let samples: Vec<(f64, f64)> = sweep(0.0, 3.0, 10).into_iter().map(|t| (t, 0.0)).collect();
        let fit = fit_gravity(&samples).unwrap();
        assert_eq!(fit.amplitude_nm, 0.0);
        assert!(fit.offset_std_rad.is_infinite());
    }
}
