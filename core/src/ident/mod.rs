//! Least-squares identification of friction, gravity and inertia from test data (pure).
//!
//! Every model here is linear in its unknowns, so each fit is one SVD solve of `A x ~ b`
//! (`lsq.rs`) with no initial guess. Each fit reports its residual RMS, the standard error
//! of every parameter (`s^2 (A^T A)^-1`, `s^2` the residual variance) and the condition
//! number, and refuses data that cannot determine the parameters with an [`IdentError`]
//! that names the missing test. Torques are motor side, N*m (DOB output); link angles are
//! `theta_L`, rad; velocities and accelerations are motor side.

mod error;
mod friction;
mod gravity;
mod inertia;
mod lsq;
#[cfg(test)]
mod tests_support;

pub use error::{FitParameter, IdentError, MissingExcitation};
pub use friction::{
    fit_friction, fit_friction_gravity, FrictionFit, FrictionFitOptions, FrictionGravityFit,
};
pub use gravity::{fit_gravity, fit_gravity_with_max_condition, GravityFit, GRAVITY_MAX_CONDITION};
pub use inertia::{
    fit_inertia, fit_inertia_from_ramp, fit_inertia_with_bias, InertiaFit, RampInertiaFit,
};

/// Largest condition number accepted for friction and inertia fits (dimensionless).
///
/// Columns are scaled to torque at the largest sample (e.g. `B_v*max|w|`), so this bounds
/// how much noise the least-squares solution can amplify between torque contributions.
pub const MAX_CONDITION: f64 = 1e4;

/// A parameter that must be non-negative is rejected only when it is this many standard
/// errors below zero: a truly ~0 coefficient must not fail on noise.
pub const IMPLAUSIBLE_SIGMAS: f64 = 3.0;
