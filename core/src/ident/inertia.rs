//! Rotor-side inertia from an acceleration test (`tau = J*a [+ c]`) or from the velocity
//! ramp of a constant-torque run (`J = tau / slope`).

use nalgebra::{DMatrix, DVector};

use super::{lsq, FitParameter, IdentError, MissingExcitation, IMPLAUSIBLE_SIGMAS, MAX_CONDITION};

/// Below this relative spread all accelerations count as one (inertia and bias collinear).
const SAME_ACCEL_RELATIVE: f64 = 1e-9;

/// Inertia fitted from `(accel, tau)` samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaFit {
    /// Effective inertia at the motor J, kg*m^2.
    pub inertia_kg_m2: f64,
    /// Standard error of J, kg*m^2.
    pub inertia_std_kg_m2: f64,
    /// Fitted constant torque bias, N*m, if requested.
    pub bias_nm: Option<f64>,
    /// Standard error of the bias, N*m, if fitted.
    pub bias_std_nm: Option<f64>,
    /// RMS of the fit residual, N*m.
    pub residual_rms_nm: f64,
    /// Condition number of the column-scaled regressors (1 without bias).
    pub condition_number: f64,
    /// Samples that entered the fit.
    pub samples_used: usize,
}

/// Inertia fitted from the velocity ramp of a constant-torque run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampInertiaFit {
    /// Effective inertia at the motor `J = tau/slope`, kg*m^2.
    pub inertia_kg_m2: f64,
    /// Standard error of J (first order, `J*std(slope)/|slope|`), kg*m^2.
    pub inertia_std_kg_m2: f64,
    /// Fitted velocity slope, rad/s^2.
    pub accel_rad_s2: f64,
    /// Standard error of the slope, rad/s^2.
    pub accel_std_rad_s2: f64,
    /// RMS of the velocity residual, rad/s.
    pub residual_rms_rad_s: f64,
    /// Samples that entered the fit.
    pub samples_used: usize,
}

/// Fits `tau = J*a` to `(accel_rad_s2, tau_nm)` samples, tau being motor torque minus known
/// friction and gravity (motor side, N*m).
pub fn fit_inertia(samples: &[(f64, f64)]) -> Result<InertiaFit, IdentError> {
    fit_accel(samples, false)
}

/// Fits `tau = J*a + c`: the bias c (N*m) absorbs a friction or gravity residual that the
/// subtraction missed. Needs at least two different accelerations.
pub fn fit_inertia_with_bias(samples: &[(f64, f64)]) -> Result<InertiaFit, IdentError> {
    fit_accel(samples, true)
}

fn fit_accel(samples: &[(f64, f64)], with_bias: bool) -> Result<InertiaFit, IdentError> {
    if let Some(index) = samples
        .iter()
        .position(|&(a, tau)| !(a.is_finite() && tau.is_finite()))
    {
        return Err(IdentError::NonFinite { index });
    }
    let (n, p) = (samples.len(), 1 + usize::from(with_bias));
    if n <= p {
        return Err(IdentError::TooFewSamples {
            needed: p + 1,
            got: n,
        });
    }
    let (lo, hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s.0), hi.max(s.0))
        });
    let max_accel = lo.abs().max(hi.abs());
    if max_accel == 0.0 {
        return Err(IdentError::NotExcited(MissingExcitation::Acceleration));
    }
    if with_bias && hi - lo <= SAME_ACCEL_RELATIVE * max_accel {
        return Err(IdentError::NotExcited(
            MissingExcitation::DistinctAccelerations,
        ));
    }
    let a = DMatrix::from_fn(n, p, |i, j| if j == 0 { samples[i].0 } else { 1.0 });
    let b = DVector::from_iterator(n, samples.iter().map(|s| s.1));
    let fit = lsq::solve(&a, &b, &[max_accel, 1.0])?;
    fit.check_condition(MAX_CONDITION)?;
    let (j, j_std) = (fit.coefficients[0], fit.std_error(0));
    check_inertia(j, j_std, MissingExcitation::Acceleration)?;
    Ok(InertiaFit {
        inertia_kg_m2: j,
        inertia_std_kg_m2: j_std,
        bias_nm: with_bias.then(|| fit.coefficients[1]),
        bias_std_nm: with_bias.then(|| fit.std_error(1)),
        residual_rms_nm: fit.residual_rms,
        condition_number: fit.condition,
        samples_used: n,
    })
}

/// Fits `omega = omega_0 + slope*t` to `(t_s, omega_rad_s)` samples of a run under the
/// constant net torque `tau_nm` (motor torque minus friction and gravity, N*m) and returns
/// `J = tau_nm/slope`. Viscous friction bends the ramp; keep the run short or include it in
/// `tau_nm`.
pub fn fit_inertia_from_ramp(
    samples: &[(f64, f64)],
    tau_nm: f64,
) -> Result<RampInertiaFit, IdentError> {
    if !(tau_nm.is_finite() && tau_nm != 0.0) {
        return Err(IdentError::InvalidArgument {
            name: "tau_nm",
            requirement: "finite and nonzero (the net torque driving the ramp)",
        });
    }
    if let Some(index) = samples
        .iter()
        .position(|&(t, w)| !(t.is_finite() && w.is_finite()))
    {
        return Err(IdentError::NonFinite { index });
    }
    let n = samples.len();
    if n < 3 {
        return Err(IdentError::TooFewSamples { needed: 3, got: n });
    }
    // Centre time so that absolute time stamps (t = 1000 s ...) do not make the constant
    // and the slope columns collinear; the slope is unchanged.
    let t_mean = samples.iter().map(|s| s.0).sum::<f64>() / n as f64;
    let t_half_span = samples
        .iter()
        .map(|s| (s.0 - t_mean).abs())
        .fold(0.0, f64::max);
    if t_half_span == 0.0 {
        return Err(IdentError::NotExcited(MissingExcitation::TimeSpan));
    }
    let a = DMatrix::from_fn(
        n,
        2,
        |i, j| {
            if j == 0 {
                1.0
            } else {
                samples[i].0 - t_mean
            }
        },
    );
    let b = DVector::from_iterator(n, samples.iter().map(|s| s.1));
    let fit = lsq::solve(&a, &b, &[1.0, t_half_span])?;
    fit.check_condition(MAX_CONDITION)?;
    let (slope, slope_std) = (fit.coefficients[1], fit.std_error(1));
    if slope.abs() <= IMPLAUSIBLE_SIGMAS * slope_std {
        return Err(IdentError::NotExcited(MissingExcitation::VelocityChange));
    }
    let j = tau_nm / slope;
    let j_std = (j * slope_std / slope).abs();
    check_inertia(j, j_std, MissingExcitation::VelocityChange)?;
    Ok(RampInertiaFit {
        inertia_kg_m2: j,
        inertia_std_kg_m2: j_std,
        accel_rad_s2: slope,
        accel_std_rad_s2: slope_std,
        residual_rms_rad_s: fit.residual_rms,
        samples_used: n,
    })
}

/// J within noise of zero means the test did not excite inertia; J <= 0 beyond noise is a
/// sign error (an inertia is never ~0, unlike a friction coefficient).
fn check_inertia(j: f64, j_std: f64, missing: MissingExcitation) -> Result<(), IdentError> {
    if j_std > 0.0 && j.abs() <= IMPLAUSIBLE_SIGMAS * j_std {
        Err(IdentError::NotExcited(missing))
    } else if j.is_nan() || j <= 0.0 {
        Err(IdentError::PhysicallyImplausible {
            parameter: FitParameter::Inertia,
            value: j,
        })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::tests_support::Rng;
    use crate::model::JointParams;

    fn j_paper() -> f64 {
        JointParams::paper_default().effective_inertia_kg_m2()
    }

    fn accels(n: usize) -> Vec<f64> {
        // -2000 .. 2000 rad/s^2, a typical acceleration-test range.
        (0..n)
            .map(|i| -2000.0 + 4000.0 * i as f64 / (n - 1) as f64)
            .collect()
    }

    #[test]
    fn exact_inertia_with_and_without_bias() {
        let j = j_paper();
        let s: Vec<(f64, f64)> = accels(21).into_iter().map(|a| (a, j * a)).collect();
        let fit = fit_inertia(&s).unwrap();
        // 1e-12 relative on noise-free data.
        assert!((fit.inertia_kg_m2 - j).abs() < 1e-12 * j);
        assert_eq!(fit.bias_nm, None);
        assert!((fit.condition_number - 1.0).abs() < 1e-12);
        let s: Vec<(f64, f64)> = accels(21).into_iter().map(|a| (a, j * a + 0.002)).collect();
        let fit = fit_inertia_with_bias(&s).unwrap();
        assert!((fit.inertia_kg_m2 - j).abs() < 1e-12 * j);
        assert!((fit.bias_nm.unwrap() - 0.002).abs() < 1e-12 * 0.002);
    }

    #[test]
    fn exact_ramp_with_absolute_time_stamps() {
        // J = tau/slope with tau = 0.02 N*m, starting at t = 1000 s (absolute clock).
        let j = j_paper();
        let tau = 0.02;
        let s: Vec<(f64, f64)> = (0..101)
            .map(|k| {
                let t = 1000.0 + 1e-3 * k as f64;
                (t, -5.0 + tau / j * (t - 1000.0))
            })
            .collect();
        let fit = fit_inertia_from_ramp(&s, tau).unwrap();
        // Time stamps near 1000 s carry ~1e-13 s rounding: 1e-9 relative.
        assert!((fit.inertia_kg_m2 - j).abs() < 1e-9 * j);
        assert!((fit.accel_rad_s2 - tau / j).abs() < 1e-9 * tau / j);
        // Exact time stamps: 1e-12 relative.
        let s: Vec<(f64, f64)> = (0..101)
            .map(|k| {
                let t = k as f64 / 64.0;
                (t, 3.0 + tau / j * t)
            })
            .collect();
        let fit = fit_inertia_from_ramp(&s, tau).unwrap();
        assert!((fit.inertia_kg_m2 - j).abs() < 1e-12 * j);
    }

    // Noisy tests. Tolerances: |fit - true| < 4 reported standard errors; reported standard
    // error within a factor of 2 of the closed form sigma/sqrt(sum a^2) (no bias) or
    // sigma/sqrt(sum (t - t_mean)^2) (slope).

    #[test]
    fn noisy_inertia() {
        let (j, sigma) = (j_paper(), 2e-3);
        let mut rng = Rng::new(17);
        let a = accels(300);
        let s: Vec<(f64, f64)> = a
            .iter()
            .map(|&x| (x, j * x + sigma * rng.normal()))
            .collect();
        let fit = fit_inertia(&s).unwrap();
        let theory = sigma / a.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((fit.inertia_kg_m2 - j).abs() < 4.0 * fit.inertia_std_kg_m2);
        let ratio = fit.inertia_std_kg_m2 / theory;
        assert!((0.5..2.0).contains(&ratio), "{ratio}");
    }

    #[test]
    fn noisy_ramp() {
        let (j, tau, sigma) = (j_paper(), 0.02, 0.05);
        let mut rng = Rng::new(23);
        let t: Vec<f64> = (0..500).map(|k| 1e-3 * k as f64).collect();
        let s: Vec<(f64, f64)> = t
            .iter()
            .map(|&ti| (ti, 1.0 + tau / j * ti + sigma * rng.normal()))
            .collect();
        let fit = fit_inertia_from_ramp(&s, tau).unwrap();
        let t_mean = t.iter().sum::<f64>() / t.len() as f64;
        let slope_theory = sigma / t.iter().map(|x| (x - t_mean).powi(2)).sum::<f64>().sqrt();
        let slope = tau / j;
        let j_theory = j * slope_theory / slope;
        assert!((fit.accel_rad_s2 - slope).abs() < 4.0 * fit.accel_std_rad_s2);
        assert!((fit.inertia_kg_m2 - j).abs() < 4.0 * fit.inertia_std_kg_m2);
        let ratio = fit.accel_std_rad_s2 / slope_theory;
        assert!((0.5..2.0).contains(&ratio), "{ratio}");
        let ratio = fit.inertia_std_kg_m2 / j_theory;
        assert!((0.5..2.0).contains(&ratio), "{ratio}");
    }

    #[test]
    fn no_acceleration_is_not_excited() {
        let s = vec![(0.0, 0.01); 10];
        assert_eq!(
            fit_inertia(&s).unwrap_err(),
            IdentError::NotExcited(MissingExcitation::Acceleration)
        );
        // Accelerations too small for the torque noise: J not distinguishable from 0.
        let mut rng = Rng::new(2);
        let s: Vec<(f64, f64)> = accels(100)
            .into_iter()
            .map(|a| (a * 1e-6, j_paper() * a * 1e-6 + 1e-3 * rng.normal()))
            .collect();
        assert_eq!(
            fit_inertia(&s).unwrap_err(),
            IdentError::NotExcited(MissingExcitation::Acceleration)
        );
    }

    #[test]
    fn one_acceleration_cannot_separate_bias() {
        let s = vec![(500.0, 0.01); 10];
        assert_eq!(
            fit_inertia_with_bias(&s).unwrap_err(),
            IdentError::NotExcited(MissingExcitation::DistinctAccelerations)
        );
        // Without bias a single acceleration is enough.
        assert!((fit_inertia(&s).unwrap().inertia_kg_m2 - 2e-5).abs() < 1e-17);
    }

    #[test]
    fn bad_inertia_inputs() {
        assert_eq!(
            fit_inertia(&[(1.0, 1.0)]).unwrap_err(),
            IdentError::TooFewSamples { needed: 2, got: 1 }
        );
        assert_eq!(
            fit_inertia_with_bias(&[(1.0, 1.0), (2.0, 2.0)]).unwrap_err(),
            IdentError::TooFewSamples { needed: 3, got: 2 }
        );
        assert_eq!(
            fit_inertia(&[(1.0, 1.0), (f64::NAN, 2.0)]).unwrap_err(),
            IdentError::NonFinite { index: 1 }
        );
        let negative: Vec<(f64, f64)> = accels(10).into_iter().map(|a| (a, -1e-5 * a)).collect();
        assert!(matches!(
            fit_inertia(&negative),
            Err(IdentError::PhysicallyImplausible { parameter: FitParameter::Inertia, value })
                if (value + 1e-5).abs() < 1e-15
        ));
    }

    #[test]
    fn bad_ramp_inputs() {
        let ramp: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 2.0 * k as f64)).collect();
        assert!(matches!(
            fit_inertia_from_ramp(&ramp, 0.0),
            Err(IdentError::InvalidArgument { name: "tau_nm", .. })
        ));
        assert_eq!(
            fit_inertia_from_ramp(&ramp[..2], 1.0).unwrap_err(),
            IdentError::TooFewSamples { needed: 3, got: 2 }
        );
        let same_time = vec![(1.0, 1.0), (1.0, 2.0), (1.0, 3.0)];
        assert_eq!(
            fit_inertia_from_ramp(&same_time, 1.0).unwrap_err(),
            IdentError::NotExcited(MissingExcitation::TimeSpan)
        );
        let flat: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 3.0)).collect();
        assert_eq!(
            fit_inertia_from_ramp(&flat, 1.0).unwrap_err(),
            IdentError::NotExcited(MissingExcitation::VelocityChange)
        );
        // Torque and slope of opposite sign: negative inertia.
        assert!(matches!(
            fit_inertia_from_ramp(&ramp, -1.0),
            Err(IdentError::PhysicallyImplausible {
                parameter: FitParameter::Inertia,
                ..
            })
        ));
        let mut nan = ramp.clone();
        nan[4].0 = f64::NAN;
        assert_eq!(
            fit_inertia_from_ramp(&nan, 1.0).unwrap_err(),
            IdentError::NonFinite { index: 4 }
        );
    }
}
