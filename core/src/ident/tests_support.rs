//! Test helpers: a deterministic Gaussian noise source and textbook standard errors.

use nalgebra::DMatrix;

/// xorshift64* with Box-Muller: reproducible N(0, 1) samples without a rand dependency.
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        // Zero is the one state xorshift never leaves.
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in (0, 1), never exactly 0 (Box-Muller takes its log).
    pub(crate) fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal sample.
    pub(crate) fn normal(&mut self) -> f64 {
        let u1 = self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// `sigma * sqrt(diag((A^T A)^-1))` via the normal equations, an independent path from the
/// SVD under test.
pub(crate) fn normal_equation_std(rows: &[Vec<f64>], sigma: f64) -> Vec<f64> {
    normal_equation_covariance(rows, sigma)
        .diagonal()
        .iter()
        .map(|v| v.sqrt())
        .collect()
}

/// `sigma^2 (A^T A)^-1` via the normal equations.
pub(crate) fn normal_equation_covariance(rows: &[Vec<f64>], sigma: f64) -> DMatrix<f64> {
    let p = rows[0].len();
    let a = DMatrix::from_fn(rows.len(), p, |i, j| rows[i][j]);
    let ata = a.transpose() * &a;
    ata.try_inverse()
        .expect("test regressors must be full rank")
        * (sigma * sigma)
}

#[test]
fn rng_is_standard_normal() {
    // Mean within 4 standard errors (4/sqrt(n)) of 0, variance within 5 % of 1.
    let mut rng = Rng::new(1);
    let n = 20_000;
    let xs: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    assert!(mean.abs() < 4.0 / (n as f64).sqrt());
    assert!((var - 1.0).abs() < 0.05);
}
