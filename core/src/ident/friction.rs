//! Friction from constant-velocity tests: Coulomb + viscous, optionally with a fixed-velocity
//! Stribeck term, a torque bias, and gravity fitted jointly.
//!
//! `tau = F_c*sgn(w) + (F_s - F_c)*sgn(w)*exp(-(w/w_s)^2) + B_v*w [+ c] [+ a*cos + b*sin]`.
//! Fixing w_s keeps the model linear, so one SVD solves it with no initial guess.

use nalgebra::{DMatrix, DVector};

use super::gravity::{self, GravityFit, GRAVITY_MAX_CONDITION};
use super::{lsq, FitParameter, IdentError, MissingExcitation, IMPLAUSIBLE_SIGMAS, MAX_CONDITION};
use crate::model::FrictionParams;

/// Below this relative spread all speeds count as one (Coulomb and viscous collinear).
const SAME_SPEED_RELATIVE: f64 = 1e-9;
/// Samples slower (faster) than this multiple of w_s see (do not see) the Stribeck term;
/// `exp(-4) = 0.018`.
const STRIBECK_SPLIT: f64 = 2.0;

/// Optional terms of the friction model besides Coulomb and viscous.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrictionFitOptions {
    /// Also fit a constant torque bias c, N*m (a DOB offset, e.g. from a K_t error on a
    /// current offset); otherwise it would be misread as friction.
    pub fit_bias: bool,
    /// Fixed Stribeck velocity w_s, rad/s; `Some` also fits `F_s - F_c`.
    pub stribeck_velocity_rad_s: Option<f64>,
}

/// Identified friction, motor side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionFit {
    /// Fitted parameters. Without Stribeck, `static_nm = coulomb_nm` and
    /// `stribeck_velocity_rad_s = 0`. Values negative by less than [`IMPLAUSIBLE_SIGMAS`]
    /// standard errors are returned unchanged (clamp them if a consumer needs `>= 0`).
    pub params: FrictionParams,
    /// Standard error of F_c, N*m.
    pub coulomb_std_nm: f64,
    /// Standard error of F_s, N*m (equals `coulomb_std_nm` without Stribeck).
    pub static_std_nm: f64,
    /// Standard error of B_v, N*m*s/rad.
    pub viscous_std_nm_s_per_rad: f64,
    /// Fitted constant bias c, N*m, if requested.
    pub bias_nm: Option<f64>,
    /// Standard error of c, N*m, if fitted.
    pub bias_std_nm: Option<f64>,
    /// RMS of the fit residual, N*m.
    pub residual_rms_nm: f64,
    /// Condition number of the column-scaled regressors (viscous column scaled by max |w|).
    pub condition_number: f64,
    /// Samples that entered the fit (zero-velocity samples are dropped: sgn(0) is undefined
    /// for a stuck joint).
    pub samples_used: usize,
}

/// Friction and gravity fitted together; both share one residual and condition number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionGravityFit {
    /// Friction part.
    pub friction: FrictionFit,
    /// Gravity part, `K*cos(theta_L + phi)` at the motor.
    pub gravity: GravityFit,
}

/// Fits friction to `(omega_rad_s, tau_nm)` samples: motor velocity and steady-state DOB
/// output at that constant velocity (motor side, N*m, gravity already removed).
///
/// Needs velocities of both signs (even without a bias term: in one direction any torque
/// offset is indistinguishable from Coulomb friction) and at least two speeds.
pub fn fit_friction(
    samples: &[(f64, f64)],
    options: FrictionFitOptions,
) -> Result<FrictionFit, IdentError> {
    if let Some(index) = samples
        .iter()
        .position(|&(w, tau)| !(w.is_finite() && tau.is_finite()))
    {
        return Err(IdentError::NonFinite { index });
    }
    let rows: Vec<Row> = samples
        .iter()
        .filter(|s| s.0 != 0.0)
        .map(|&(omega, tau)| Row {
            omega,
            tau,
            theta: 0.0,
        })
        .collect();
    fit_rows(&rows, options, false).map(|(friction, _)| friction)
}

/// Fits friction and gravity jointly to `(omega_rad_s, tau_nm, theta_load_rad)` samples of
/// constant-velocity runs during which the link angle moves, with regressors
/// `[sgn(w), w, cos(theta_L), sin(theta_L)]` (plus the optional terms).
pub fn fit_friction_gravity(
    samples: &[(f64, f64, f64)],
    options: FrictionFitOptions,
) -> Result<FrictionGravityFit, IdentError> {
    if let Some(index) = samples
        .iter()
        .position(|&(w, tau, th)| !(w.is_finite() && tau.is_finite() && th.is_finite()))
    {
        return Err(IdentError::NonFinite { index });
    }
    let rows: Vec<Row> = samples
        .iter()
        .filter(|s| s.0 != 0.0)
        .map(|&(omega, tau, theta)| Row { omega, tau, theta })
        .collect();
    let (friction, gravity) = fit_rows(&rows, options, true)?;
    gravity
        .map(|gravity| FrictionGravityFit { friction, gravity })
        .ok_or(IdentError::NumericalFailure)
}

#[derive(Debug, Clone, Copy)]
struct Row {
    omega: f64,
    tau: f64,
    theta: f64,
}

/// One regressor column.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Term {
    Coulomb,
    Viscous,
    /// `sgn(w)*exp(-(w/w_s)^2)` with w_s in rad/s.
    StribeckRise(f64),
    Bias,
    Cos,
    Sin,
}

impl Term {
    fn value(self, row: &Row) -> f64 {
        let sgn = row.omega.signum();
        match self {
            Self::Coulomb => sgn,
            Self::Viscous => row.omega,
            Self::StribeckRise(ws) => sgn * (-(row.omega / ws).powi(2)).exp(),
            Self::Bias => 1.0,
            Self::Cos => gravity::trig(row.theta, 0),
            Self::Sin => gravity::trig(row.theta, 1),
        }
    }
}

fn fit_rows(
    rows: &[Row],
    options: FrictionFitOptions,
    with_gravity: bool,
) -> Result<(FrictionFit, Option<GravityFit>), IdentError> {
    let mut terms = vec![Term::Coulomb, Term::Viscous];
    if let Some(ws) = options.stribeck_velocity_rad_s {
        if !(ws.is_finite() && ws > 0.0) {
            return Err(IdentError::InvalidArgument {
                name: "stribeck_velocity_rad_s",
                requirement: "finite and > 0",
            });
        }
        terms.push(Term::StribeckRise(ws));
    }
    if options.fit_bias {
        terms.push(Term::Bias);
    }
    if with_gravity {
        terms.extend([Term::Cos, Term::Sin]);
    }
    let (n, p) = (rows.len(), terms.len());
    if n <= p {
        return Err(IdentError::TooFewSamples {
            needed: p + 1,
            got: n,
        });
    }
    check_excitation(rows, options.stribeck_velocity_rad_s)?;
    if with_gravity {
        let thetas: Vec<f64> = rows.iter().map(|r| r.theta).collect();
        gravity::check_sweep(&thetas, GRAVITY_MAX_CONDITION)?;
    }

    let max_speed = rows.iter().map(|r| r.omega.abs()).fold(0.0, f64::max);
    let scale: Vec<f64> = terms
        .iter()
        .map(|&t| if t == Term::Viscous { max_speed } else { 1.0 })
        .collect();
    let a = DMatrix::from_fn(n, p, |i, j| terms[j].value(&rows[i]));
    let b = DVector::from_iterator(n, rows.iter().map(|r| r.tau));
    let fit = lsq::solve(&a, &b, &scale)?;
    fit.check_condition(MAX_CONDITION)?;

    let index = |want: fn(&Term) -> bool| terms.iter().position(want);
    let x = |j: usize| fit.coefficients[j];
    let cov = |i: usize, j: usize| fit.covariance[(i, j)];
    let (ic, iv) = (0, 1);
    let coulomb = x(ic);
    let viscous = x(iv);
    implausible_if_negative(FitParameter::Coulomb, coulomb, fit.std_error(ic))?;
    implausible_if_negative(FitParameter::Viscous, viscous, fit.std_error(iv))?;

    let (static_nm, static_std_nm, stribeck_velocity_rad_s) = match (
        index(|t| matches!(t, Term::StribeckRise(_))),
        options.stribeck_velocity_rad_s,
    ) {
        (Some(is), Some(ws)) => {
            implausible_if_negative(FitParameter::StribeckRise, x(is), fit.std_error(is))?;
            let var = cov(ic, ic) + cov(is, is) + 2.0 * cov(ic, is);
            (coulomb + x(is), var.max(0.0).sqrt(), ws)
        }
        _ => (coulomb, fit.std_error(ic), 0.0),
    };
    let ib = index(|t| *t == Term::Bias);
    let friction = FrictionFit {
        params: FrictionParams {
            coulomb_nm: coulomb,
            static_nm,
            stribeck_velocity_rad_s,
            viscous_nm_s_per_rad: viscous,
        },
        coulomb_std_nm: fit.std_error(ic),
        static_std_nm,
        viscous_std_nm_s_per_rad: fit.std_error(iv),
        bias_nm: ib.map(x),
        bias_std_nm: ib.map(|j| fit.std_error(j)),
        residual_rms_nm: fit.residual_rms,
        condition_number: fit.condition,
        samples_used: n,
    };
    let gravity = match (index(|t| *t == Term::Cos), index(|t| *t == Term::Sin)) {
        (Some(ia), Some(ib)) => Some(GravityFit::from_coefficients(
            x(ia),
            x(ib),
            [cov(ia, ia), cov(ia, ib), cov(ib, ib)],
            fit.residual_rms,
            fit.condition,
            n,
        )),
        _ => None,
    };
    Ok((friction, gravity))
}

/// The checks that name the missing test, before the generic condition-number check.
fn check_excitation(rows: &[Row], stribeck_velocity_rad_s: Option<f64>) -> Result<(), IdentError> {
    let not_excited = |m| Err(IdentError::NotExcited(m));
    if !(rows.iter().any(|r| r.omega > 0.0) && rows.iter().any(|r| r.omega < 0.0)) {
        return not_excited(MissingExcitation::VelocitySigns);
    }
    let (lo, hi) = rows.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), r| {
        (lo.min(r.omega.abs()), hi.max(r.omega.abs()))
    });
    if hi - lo <= SAME_SPEED_RELATIVE * hi {
        return not_excited(MissingExcitation::DistinctSpeeds);
    }
    if let Some(ws) = stribeck_velocity_rad_s {
        let split = STRIBECK_SPLIT * ws;
        if lo >= split {
            return not_excited(MissingExcitation::StribeckLowSpeed);
        }
        if hi <= split {
            return not_excited(MissingExcitation::StribeckHighSpeed);
        }
    }
    Ok(())
}

/// Negative beyond noise is an error; negative within noise is a parameter that is ~0.
fn implausible_if_negative(
    parameter: FitParameter,
    value: f64,
    std: f64,
) -> Result<(), IdentError> {
    if value < 0.0 && value + IMPLAUSIBLE_SIGMAS * std < 0.0 {
        Err(IdentError::PhysicallyImplausible { parameter, value })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::tests_support::{normal_equation_covariance, normal_equation_std, Rng};
    use crate::model::JointParams;

    const SPEEDS: [f64; 5] = [10.0, 25.0, 50.0, 100.0, 200.0];
    const STRIBECK_SPEEDS: [f64; 8] = [0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 20.0, 100.0];

    fn both_directions(speeds: &[f64]) -> Vec<f64> {
        speeds.iter().flat_map(|&w| [w, -w]).collect()
    }

    fn rel_close(got: f64, want: f64, rel: f64) -> bool {
        (got - want).abs() <= rel * want.abs()
    }

    #[test]
    fn exact_coulomb_viscous_and_zero_velocity_dropped() {
        let truth = FrictionParams::coulomb_viscous(0.008, 2.0e-5);
        let mut samples: Vec<(f64, f64)> = both_directions(&SPEEDS)
            .into_iter()
            .map(|w| (w, truth.torque_nm(w, 0.0)))
            .collect();
        samples.push((0.0, 0.005)); // stuck joint: any torque inside stiction; not used
        let fit = fit_friction(&samples, FrictionFitOptions::default()).unwrap();
        // 1e-12 relative on noise-free data.
        assert!(rel_close(fit.params.coulomb_nm, 0.008, 1e-12));
        assert!(rel_close(fit.params.viscous_nm_s_per_rad, 2.0e-5, 1e-12));
        assert_eq!(fit.params.static_nm, fit.params.coulomb_nm);
        assert_eq!(fit.params.stribeck_velocity_rad_s, 0.0);
        assert_eq!(fit.bias_nm, None);
        assert_eq!(fit.samples_used, 10);
        assert!(fit.residual_rms_nm < 1e-15);
    }

    #[test]
    fn exact_with_bias() {
        let truth = FrictionParams::coulomb_viscous(0.008, 2.0e-5);
        let samples: Vec<(f64, f64)> = both_directions(&SPEEDS)
            .into_iter()
            .map(|w| (w, truth.torque_nm(w, 0.0) - 0.003))
            .collect();
        let options = FrictionFitOptions {
            fit_bias: true,
            ..Default::default()
        };
        let fit = fit_friction(&samples, options).unwrap();
        assert!(rel_close(fit.params.coulomb_nm, 0.008, 1e-12));
        assert!(rel_close(fit.params.viscous_nm_s_per_rad, 2.0e-5, 1e-12));
        assert!(rel_close(fit.bias_nm.unwrap(), -0.003, 1e-12));
        assert!(fit.bias_std_nm.unwrap() < 1e-15);
    }

    #[test]
    fn exact_stribeck_of_paper_joint() {
        let truth = JointParams::paper_default().friction;
        let samples: Vec<(f64, f64)> = both_directions(&STRIBECK_SPEEDS)
            .into_iter()
            .map(|w| (w, truth.torque_nm(w, 0.0)))
            .collect();
        let options = FrictionFitOptions {
            stribeck_velocity_rad_s: Some(truth.stribeck_velocity_rad_s),
            ..Default::default()
        };
        let fit = fit_friction(&samples, options).unwrap();
        assert!(rel_close(fit.params.coulomb_nm, truth.coulomb_nm, 1e-12));
        assert!(rel_close(fit.params.static_nm, truth.static_nm, 1e-12));
        assert!(rel_close(
            fit.params.viscous_nm_s_per_rad,
            truth.viscous_nm_s_per_rad,
            1e-12
        ));
        assert_eq!(
            fit.params.stribeck_velocity_rad_s,
            truth.stribeck_velocity_rad_s
        );
    }

    /// Constant-velocity runs at +-SPEEDS; the link angle wanders over [-1.2, 1.2] rad.
    fn joint_samples(noise: Option<(&mut Rng, f64)>) -> (Vec<(f64, f64, f64)>, f64, f64) {
        let p = JointParams::paper_default();
        let friction = FrictionParams::coulomb_viscous(0.008, 2.0e-5);
        let k = p.gearbox.load_to_motor_torque() * p.link.gravity_amplitude_load_nm();
        let phi = -0.2;
        let mut noise = noise;
        let samples = (0..400)
            .map(|i| {
                let w = both_directions(&SPEEDS)[i % 10];
                let th = 1.2 * (0.37 * i as f64).sin();
                let e = noise.as_mut().map_or(0.0, |(rng, s)| *s * rng.normal());
                (w, friction.torque_nm(w, 0.0) + k * (th + phi).cos() + e, th)
            })
            .collect();
        (samples, k, phi)
    }

    #[test]
    fn exact_joint_friction_and_gravity() {
        let (samples, k, phi) = joint_samples(None);
        let fit = fit_friction_gravity(&samples, FrictionFitOptions::default()).unwrap();
        assert!(rel_close(fit.friction.params.coulomb_nm, 0.008, 1e-12));
        assert!(rel_close(
            fit.friction.params.viscous_nm_s_per_rad,
            2.0e-5,
            1e-12
        ));
        assert!(rel_close(fit.gravity.amplitude_nm, k, 1e-12));
        assert!((fit.gravity.offset_rad - phi).abs() < 1e-12);
        assert_eq!(fit.gravity.samples_used, 400);
    }

    // Noisy tests. Tolerances: |fit - true| < 4 reported standard errors, and each
    // reported standard error within a factor of 2 of sigma*sqrt(diag((A^T A)^-1)) computed
    // from the true noise sigma via the normal equations.

    fn assert_recovered(name: &str, got: f64, got_std: f64, truth: f64, theory_std: f64) {
        assert!(
            (got - truth).abs() < 4.0 * got_std,
            "{name}: {got} vs {truth}, std {got_std}"
        );
        let ratio = got_std / theory_std;
        assert!((0.5..2.0).contains(&ratio), "{name}: std ratio {ratio}");
    }

    #[test]
    fn noisy_coulomb_viscous() {
        let sigma = 5e-4;
        let mut rng = Rng::new(3);
        let truth = FrictionParams::coulomb_viscous(0.008, 2.0e-5);
        let omegas: Vec<f64> = (0..200).map(|i| both_directions(&SPEEDS)[i % 10]).collect();
        let samples: Vec<(f64, f64)> = omegas
            .iter()
            .map(|&w| (w, truth.torque_nm(w, 0.0) + sigma * rng.normal()))
            .collect();
        let fit = fit_friction(&samples, FrictionFitOptions::default()).unwrap();
        let rows: Vec<Vec<f64>> = omegas.iter().map(|&w| vec![w.signum(), w]).collect();
        let theory = normal_equation_std(&rows, sigma);
        assert_recovered(
            "F_c",
            fit.params.coulomb_nm,
            fit.coulomb_std_nm,
            0.008,
            theory[0],
        );
        assert_recovered(
            "B_v",
            fit.params.viscous_nm_s_per_rad,
            fit.viscous_std_nm_s_per_rad,
            2.0e-5,
            theory[1],
        );
    }

    #[test]
    fn noisy_stribeck() {
        let sigma = 2e-4;
        let mut rng = Rng::new(11);
        let truth = JointParams::paper_default().friction;
        let ws = truth.stribeck_velocity_rad_s;
        let omegas: Vec<f64> = (0..320)
            .map(|i| both_directions(&STRIBECK_SPEEDS)[i % 16])
            .collect();
        let samples: Vec<(f64, f64)> = omegas
            .iter()
            .map(|&w| (w, truth.torque_nm(w, 0.0) + sigma * rng.normal()))
            .collect();
        let options = FrictionFitOptions {
            stribeck_velocity_rad_s: Some(ws),
            ..Default::default()
        };
        let fit = fit_friction(&samples, options).unwrap();
        let rows: Vec<Vec<f64>> = omegas
            .iter()
            .map(|&w| vec![w.signum(), w, w.signum() * (-(w / ws).powi(2)).exp()])
            .collect();
        let cov = normal_equation_covariance(&rows, sigma);
        let static_theory = (cov[(0, 0)] + cov[(2, 2)] + 2.0 * cov[(0, 2)]).sqrt();
        assert_recovered(
            "F_c",
            fit.params.coulomb_nm,
            fit.coulomb_std_nm,
            truth.coulomb_nm,
            cov[(0, 0)].sqrt(),
        );
        assert_recovered(
            "F_s",
            fit.params.static_nm,
            fit.static_std_nm,
            truth.static_nm,
            static_theory,
        );
        // F_s = F_c + (F_s - F_c): its std includes the covariance term, exactly (1e-9).
        let s = fit.residual_rms_nm * (320.0 / 317.0_f64).sqrt();
        let c = normal_equation_covariance(&rows, s);
        let static_std = (c[(0, 0)] + c[(2, 2)] + 2.0 * c[(0, 2)]).sqrt();
        assert!((fit.static_std_nm / static_std - 1.0).abs() < 1e-9);
        assert_recovered(
            "B_v",
            fit.params.viscous_nm_s_per_rad,
            fit.viscous_std_nm_s_per_rad,
            truth.viscous_nm_s_per_rad,
            cov[(1, 1)].sqrt(),
        );
    }

    #[test]
    fn noisy_joint_friction_and_gravity() {
        let sigma = 1e-3;
        let mut rng = Rng::new(5);
        let (samples, k, phi) = joint_samples(Some((&mut rng, sigma)));
        let fit = fit_friction_gravity(&samples, FrictionFitOptions::default()).unwrap();
        let rows: Vec<Vec<f64>> = samples
            .iter()
            .map(|&(w, _, th)| vec![w.signum(), w, th.cos(), th.sin()])
            .collect();
        let cov = normal_equation_covariance(&rows, sigma);
        // K std by the delta method with the true a = K cos(phi), b = -K sin(phi).
        let (a, b) = (k * phi.cos(), -k * phi.sin());
        let var_k =
            (a * a * cov[(2, 2)] + 2.0 * a * b * cov[(2, 3)] + b * b * cov[(3, 3)]) / (k * k);
        let f = &fit.friction;
        assert_recovered(
            "F_c",
            f.params.coulomb_nm,
            f.coulomb_std_nm,
            0.008,
            cov[(0, 0)].sqrt(),
        );
        assert_recovered(
            "B_v",
            f.params.viscous_nm_s_per_rad,
            f.viscous_std_nm_s_per_rad,
            2.0e-5,
            cov[(1, 1)].sqrt(),
        );
        assert_recovered(
            "K",
            fit.gravity.amplitude_nm,
            fit.gravity.amplitude_std_nm,
            k,
            var_k.sqrt(),
        );
    }

    fn exact(speeds: &[f64], fc: f64, bv: f64) -> Vec<(f64, f64)> {
        speeds
            .iter()
            .map(|&w| (w, fc * w.signum() + bv * w))
            .collect()
    }

    #[test]
    fn one_sign_is_not_excited() {
        let samples = exact(&SPEEDS, 0.008, 2e-5);
        let err = fit_friction(&samples, FrictionFitOptions::default()).unwrap_err();
        assert_eq!(
            err,
            IdentError::NotExcited(MissingExcitation::VelocitySigns)
        );
        assert!(err.to_string().contains("both directions"));
    }

    #[test]
    fn one_speed_is_not_excited() {
        let samples = exact(&[50.0, -50.0, 50.0, -50.0], 0.008, 2e-5);
        let err = fit_friction(&samples, FrictionFitOptions::default()).unwrap_err();
        assert_eq!(
            err,
            IdentError::NotExcited(MissingExcitation::DistinctSpeeds)
        );
        assert!(err.to_string().contains("two or more speeds"));
    }

    #[test]
    fn nearly_one_speed_is_ill_conditioned() {
        let w2 = 50.0 * (1.0 + 1e-7);
        let samples = exact(&[50.0, -50.0, w2, -w2], 0.008, 2e-5);
        assert!(matches!(
            fit_friction(&samples, FrictionFitOptions::default()),
            Err(IdentError::IllConditioned { condition, limit })
                if condition > limit && limit == MAX_CONDITION
        ));
    }

    #[test]
    fn too_few_samples() {
        let samples = exact(&[10.0, -20.0, 0.0], 0.008, 2e-5);
        assert_eq!(
            fit_friction(&samples, FrictionFitOptions::default()).unwrap_err(),
            IdentError::TooFewSamples { needed: 3, got: 2 }
        );
    }

    #[test]
    fn nan_sample_is_non_finite() {
        let mut samples = exact(&both_directions(&SPEEDS), 0.008, 2e-5);
        samples[3].1 = f64::NAN;
        assert_eq!(
            fit_friction(&samples, FrictionFitOptions::default()).unwrap_err(),
            IdentError::NonFinite { index: 3 }
        );
        let mut joint: Vec<(f64, f64, f64)> = samples.iter().map(|s| (s.0, 0.0, 0.1)).collect();
        joint[7].2 = f64::INFINITY;
        assert_eq!(
            fit_friction_gravity(&joint, FrictionFitOptions::default()).unwrap_err(),
            IdentError::NonFinite { index: 7 }
        );
    }

    #[test]
    fn negative_parameters_are_implausible() {
        let speeds = both_directions(&SPEEDS);
        let err = fit_friction(&exact(&speeds, -0.008, 2e-5), FrictionFitOptions::default());
        assert!(matches!(
            err,
            Err(IdentError::PhysicallyImplausible { parameter: FitParameter::Coulomb, value })
                if rel_close(value, -0.008, 1e-9)
        ));
        let err = fit_friction(&exact(&speeds, 0.008, -2e-5), FrictionFitOptions::default());
        assert!(matches!(
            err,
            Err(IdentError::PhysicallyImplausible {
                parameter: FitParameter::Viscous,
                ..
            })
        ));
        // Static below Coulomb.
        let truth = FrictionParams {
            coulomb_nm: 0.008,
            static_nm: 0.005,
            stribeck_velocity_rad_s: 0.5,
            viscous_nm_s_per_rad: 2e-5,
        };
        let samples: Vec<(f64, f64)> = both_directions(&STRIBECK_SPEEDS)
            .into_iter()
            .map(|w| (w, truth.torque_nm(w, 0.0)))
            .collect();
        let options = FrictionFitOptions {
            stribeck_velocity_rad_s: Some(0.5),
            ..Default::default()
        };
        assert!(matches!(
            fit_friction(&samples, options),
            Err(IdentError::PhysicallyImplausible {
                parameter: FitParameter::StribeckRise,
                ..
            })
        ));
    }

    #[test]
    fn negative_within_noise_is_returned() {
        // True B_v = 0; noise makes the estimate +-; a tiny negative value is not an error.
        let mut rng = Rng::new(9);
        let samples: Vec<(f64, f64)> = (0..100)
            .map(|i| {
                let w = both_directions(&SPEEDS)[i % 10];
                (w, 0.008 * w.signum() + 1e-4 * rng.normal())
            })
            .collect();
        let fit = fit_friction(&samples, FrictionFitOptions::default()).unwrap();
        assert!(fit.params.viscous_nm_s_per_rad.abs() < 4.0 * fit.viscous_std_nm_s_per_rad);
    }

    #[test]
    fn stribeck_needs_slow_and_fast_samples() {
        let options = FrictionFitOptions {
            stribeck_velocity_rad_s: Some(0.5),
            ..Default::default()
        };
        let fast = exact(&both_directions(&SPEEDS), 0.008, 2e-5);
        assert_eq!(
            fit_friction(&fast, options).unwrap_err(),
            IdentError::NotExcited(MissingExcitation::StribeckLowSpeed)
        );
        let slow = exact(&both_directions(&[0.1, 0.3, 0.6]), 0.008, 2e-5);
        assert_eq!(
            fit_friction(&slow, options).unwrap_err(),
            IdentError::NotExcited(MissingExcitation::StribeckHighSpeed)
        );
        let bad = FrictionFitOptions {
            stribeck_velocity_rad_s: Some(0.0),
            ..Default::default()
        };
        assert!(matches!(
            fit_friction(&fast, bad),
            Err(IdentError::InvalidArgument {
                name: "stribeck_velocity_rad_s",
                ..
            })
        ));
    }

    #[test]
    fn joint_fit_with_tiny_angle_span_is_too_short() {
        let samples: Vec<(f64, f64, f64)> = (0..40)
            .map(|i| {
                let w = both_directions(&SPEEDS)[i % 10];
                (w, 0.008 * w.signum(), 0.3 + 0.001 * i as f64)
            })
            .collect();
        assert!(matches!(
            fit_friction_gravity(&samples, FrictionFitOptions::default()),
            Err(IdentError::SweepTooShort { span_rad, .. }) if (span_rad - 0.039).abs() < 1e-12
        ));
    }
}
