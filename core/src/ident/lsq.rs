//! Overdetermined linear least squares `A x ~ b` by SVD, with the diagnostics every fit
//! needs: residual RMS, covariance, condition number and numerical rank.
//!
//! Columns are divided by caller-given scales before the SVD so that the condition number
//! compares torque contributions (N*m at a typical operating point) rather than units.

use nalgebra::{DMatrix, DVector};

use super::IdentError;

/// Iteration cap for the SVD; hitting it is reported, never looped on forever.
const SVD_MAX_ITERATIONS: usize = 10_000;

/// Solution of `A x ~ b`, in the caller's (unscaled) units.
#[derive(Debug, Clone)]
pub(crate) struct LsqFit {
    /// Least-squares coefficients x.
    pub coefficients: DVector<f64>,
    /// `s^2 (A^T A)^-1` with `s^2 = RSS/(n - p)`; infinite when the rank is deficient.
    pub covariance: DMatrix<f64>,
    /// `sqrt(RSS/n)`, units of b.
    pub residual_rms: f64,
    /// Ratio of largest to smallest singular value of the column-scaled A (inf if singular).
    pub condition: f64,
    /// Singular values above `max(n, p) * eps * s_max`.
    pub rank: usize,
}

impl LsqFit {
    /// Standard error of coefficient `j`, same units as the coefficient.
    pub fn std_error(&self, j: usize) -> f64 {
        self.covariance[(j, j)].max(0.0).sqrt()
    }

    /// Rejects rank-deficient fits and fits whose condition number exceeds `limit`.
    pub fn check_condition(&self, limit: f64) -> Result<(), IdentError> {
        if self.rank < self.coefficients.len() || self.condition > limit {
            Err(IdentError::IllConditioned {
                condition: self.condition,
                limit,
            })
        } else {
            Ok(())
        }
    }
}

/// Condition number of `a` with its columns divided by `column_scale`.
pub(crate) fn condition_number(a: &DMatrix<f64>, column_scale: &[f64]) -> Result<f64, IdentError> {
    let scaled = scale_columns(a, column_scale)?;
    let svd = nalgebra::SVD::try_new(scaled, false, false, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or(IdentError::NumericalFailure)?;
    Ok(condition_of(svd.singular_values.as_slice()))
}

/// Solves `a x ~ b` in the least-squares sense.
///
/// Needs `n > p` rows so that the residual variance (and thus the standard errors) exists.
pub(crate) fn solve(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    column_scale: &[f64],
) -> Result<LsqFit, IdentError> {
    let (n, p) = a.shape();
    if p == 0 || b.len() != n {
        return Err(IdentError::NumericalFailure);
    }
    if n <= p {
        return Err(IdentError::TooFewSamples {
            needed: p + 1,
            got: n,
        });
    }
    if !b.iter().all(|v| v.is_finite()) {
        return Err(IdentError::NumericalFailure);
    }
    let scaled = scale_columns(a, column_scale)?;
    let scale: Vec<f64> = (0..p).map(|j| effective_scale(column_scale, j)).collect();
    let svd = nalgebra::SVD::try_new(scaled, true, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or(IdentError::NumericalFailure)?;
    let (u, v_t) = match (&svd.u, &svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(IdentError::NumericalFailure),
    };
    let s = &svd.singular_values;
    let s_max = s.iter().copied().fold(0.0_f64, f64::max);
    let tol = s_max * (n.max(p) as f64) * f64::EPSILON;
    let rank = s.iter().filter(|&&si| si > tol).count();
    let condition = condition_of(s.as_slice());

    // x_s = V S^+ U^T b, truncating singular values at `tol` (pseudo-inverse).
    let utb = u.transpose() * b;
    let mut x_scaled = DVector::zeros(p);
    for (i, &si) in s.iter().enumerate() {
        if si > tol {
            x_scaled += v_t.row(i).transpose() * (utb[i] / si);
        }
    }
    let coefficients = DVector::from_iterator(p, (0..p).map(|j| x_scaled[j] / scale[j]));

    let residual = b - a * &coefficients;
    let rss = residual.norm_squared();
    let residual_rms = (rss / n as f64).sqrt();
    let variance = rss / (n - p) as f64;

    let covariance = if rank < p {
        DMatrix::from_element(p, p, f64::INFINITY)
    } else {
        // cov_s = s^2 V S^-2 V^T, then undo the column scaling on both sides.
        let mut cov = DMatrix::zeros(p, p);
        for (i, &si) in s.iter().enumerate() {
            let vi = v_t.row(i).transpose();
            cov += &vi * vi.transpose() * (variance / (si * si));
        }
        for i in 0..p {
            for j in 0..p {
                cov[(i, j)] /= scale[i] * scale[j];
            }
        }
        cov
    };

    let all_finite = coefficients.iter().all(|v| v.is_finite())
        && residual_rms.is_finite()
        && (rank < p || covariance.iter().all(|v| v.is_finite()));
    if !all_finite {
        return Err(IdentError::NumericalFailure);
    }
    Ok(LsqFit {
        coefficients,
        covariance,
        residual_rms,
        condition,
        rank,
    })
}

/// Column scale `j`, or 1 when the caller's value is unusable (zero, negative, non-finite).
fn effective_scale(column_scale: &[f64], j: usize) -> f64 {
    match column_scale.get(j) {
        Some(&s) if s.is_finite() && s > 0.0 => s,
        _ => 1.0,
    }
}

fn scale_columns(a: &DMatrix<f64>, column_scale: &[f64]) -> Result<DMatrix<f64>, IdentError> {
    if a.is_empty() || !a.iter().all(|v| v.is_finite()) {
        return Err(IdentError::NumericalFailure);
    }
    let mut scaled = a.clone();
    for j in 0..a.ncols() {
        let s = effective_scale(column_scale, j);
        scaled.column_mut(j).unscale_mut(s);
    }
    Ok(scaled)
}

fn condition_of(singular_values: &[f64]) -> f64 {
    let s_max = singular_values.iter().copied().fold(0.0_f64, f64::max);
    let s_min = singular_values
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    if s_min > 0.0 {
        s_max / s_min
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::tests_support::{normal_equation_std, Rng};

    fn matrix(rows: &[[f64; 2]]) -> DMatrix<f64> {
        DMatrix::from_fn(rows.len(), 2, |i, j| rows[i][j])
    }

    #[test]
    fn exact_line_is_recovered() {
        // b = 3 - 0.5*t exactly: coefficients to 1e-12 relative, zero residual.
        let rows: Vec<[f64; 2]> = (0..10).map(|k| [1.0, k as f64]).collect();
        let a = matrix(&rows);
        let b = DVector::from_iterator(10, (0..10).map(|k| 3.0 - 0.5 * k as f64));
        let fit = solve(&a, &b, &[1.0, 9.0]).unwrap();
        assert!((fit.coefficients[0] - 3.0).abs() < 1e-12 * 3.0);
        assert!((fit.coefficients[1] + 0.5).abs() < 1e-12 * 0.5);
        assert!(fit.residual_rms < 1e-12);
        assert_eq!(fit.rank, 2);
        assert!(fit.condition.is_finite() && fit.condition >= 1.0);
    }

    #[test]
    fn orthonormal_columns_have_condition_one() {
        let a = matrix(&[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]);
        let b = DVector::from_vec(vec![1.0, 2.0, 0.0]);
        let fit = solve(&a, &b, &[1.0, 1.0]).unwrap();
        assert!((fit.condition - 1.0).abs() < 1e-12);
    }

    #[test]
    fn duplicate_column_is_rank_deficient() {
        let a = matrix(&[[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]);
        let b = DVector::from_vec(vec![1.0, 2.0, 3.0]);
        let fit = solve(&a, &b, &[1.0, 1.0]).unwrap();
        assert_eq!(fit.rank, 1);
        assert!(fit.condition > 1e12);
        assert!(matches!(
            fit.check_condition(1e4),
            Err(IdentError::IllConditioned { .. })
        ));
        // The pseudo-inverse still gives a finite minimum-norm solution: x = (0.5, 0.5).
        assert!((fit.coefficients[0] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn square_system_is_too_few_samples() {
        let a = matrix(&[[1.0, 0.0], [0.0, 1.0]]);
        let b = DVector::from_vec(vec![1.0, 2.0]);
        assert_eq!(
            solve(&a, &b, &[1.0, 1.0]).unwrap_err(),
            IdentError::TooFewSamples { needed: 3, got: 2 }
        );
    }

    #[test]
    fn non_finite_matrix_is_numerical_failure() {
        let a = matrix(&[[1.0, 0.0], [0.0, f64::NAN], [1.0, 1.0]]);
        let b = DVector::from_vec(vec![1.0, 2.0, 3.0]);
        assert_eq!(
            solve(&a, &b, &[1.0, 1.0]).unwrap_err(),
            IdentError::NumericalFailure
        );
    }

    #[test]
    fn covariance_matches_normal_equations_and_scaling_is_invisible() {
        // Badly scaled columns (1 and ~1e3): the covariance must be the same whatever the
        // column scaling, and equal to s^2 (A^T A)^-1 computed via the normal equations.
        let mut rng = Rng::new(7);
        let rows: Vec<[f64; 2]> = (0..50).map(|k| [1.0, 1e3 * (k as f64 / 49.0)]).collect();
        let a = matrix(&rows);
        let b = DVector::from_iterator(50, rows.iter().map(|r| 2.0 + 1e-3 * r[1] + rng.normal()));
        let scaled = solve(&a, &b, &[1.0, 1e3]).unwrap();
        let unscaled = solve(&a, &b, &[1.0, 1.0]).unwrap();
        let s = (scaled.residual_rms.powi(2) * 50.0 / 48.0).sqrt();
        let rows_vec: Vec<Vec<f64>> = rows.iter().map(|r| r.to_vec()).collect();
        let theory = normal_equation_std(&rows_vec, s);
        for (j, &th) in theory.iter().enumerate() {
            // 1e-9 relative: both are exact formulas, only rounding differs.
            assert!((scaled.std_error(j) - th).abs() < 1e-9 * th);
            assert!((unscaled.std_error(j) - th).abs() < 1e-9 * th);
            let dx = scaled.coefficients[j] - unscaled.coefficients[j];
            assert!(dx.abs() < 1e-9 * scaled.coefficients[j].abs());
        }
        // Scaling exists to make the condition number unit-free: it must shrink here.
        assert!(scaled.condition < unscaled.condition / 100.0);
    }
}
