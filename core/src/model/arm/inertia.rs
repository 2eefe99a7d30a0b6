//! Rigid-body inertia: mass, centre of mass and rotational inertia about the centre of
//! mass, all in one body frame; moved between frames and welded together (what a URDF
//! fixed joint does to the links on both sides).

use nalgebra::{Matrix3, Vector3};

/// Inertia of one rigid body in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyInertia {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the body frame, m.
    pub com_m: Vector3<f64>,
    /// Rotational inertia about the centre of mass, body-frame axes, kg*m^2.
    pub inertia_com_kg_m2: Matrix3<f64>,
}

/// What makes an inertia physically impossible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum InertiaError {
    #[error("the mass must be finite and >= 0 kg")]
    Mass,
    #[error("the centre of mass must be finite")]
    CentreOfMass,
    #[error("the inertia matrix must be finite and symmetric")]
    NotSymmetric,
    #[error("the inertia matrix must have non-negative principal moments that satisfy the triangle inequality (each <= the sum of the other two)")]
    NotPhysical,
}

impl RigidBodyInertia {
    /// No body at all.
    pub fn zero() -> Self {
        Self {
            mass_kg: 0.0,
            com_m: Vector3::zeros(),
            inertia_com_kg_m2: Matrix3::zeros(),
        }
    }

    /// Checks that a real body could have this inertia.
    pub fn validate(&self) -> Result<(), InertiaError> {
        if !self.mass_kg.is_finite() || self.mass_kg < 0.0 {
            return Err(InertiaError::Mass);
        }
        if !self.com_m.iter().all(|x| x.is_finite()) {
            return Err(InertiaError::CentreOfMass);
        }
        let i = &self.inertia_com_kg_m2;
        let scale = i.abs().max().max(1e-300);
        if !i.iter().all(|x| x.is_finite()) || (i - i.transpose()).abs().max() > 1e-9 * scale {
            return Err(InertiaError::NotSymmetric);
        }
        let moments = i.symmetric_eigenvalues();
        let tolerance = 1e-9 * scale;
        let sum: f64 = moments.iter().sum();
        if moments
            .iter()
            .any(|&m| m < -tolerance || m > sum - m + tolerance)
        {
            return Err(InertiaError::NotPhysical);
        }
        Ok(())
    }

    /// The same body seen from a frame in which this body's frame has rotation `rotation`
    /// and origin `translation_m`.
    pub fn transformed(&self, rotation: &Matrix3<f64>, translation_m: &Vector3<f64>) -> Self {
        Self {
            mass_kg: self.mass_kg,
            com_m: rotation * self.com_m + translation_m,
            inertia_com_kg_m2: rotation * self.inertia_com_kg_m2 * rotation.transpose(),
        }
    }

    /// The two bodies welded into one (both in the same frame).
    pub fn welded(&self, other: &Self) -> Self {
        let mass_kg = self.mass_kg + other.mass_kg;
        if mass_kg <= 0.0 {
            return Self::zero();
        }
        let com_m = (self.com_m * self.mass_kg + other.com_m * other.mass_kg) / mass_kg;
        let inertia_com_kg_m2 = self.inertia_about(&com_m) + other.inertia_about(&com_m);
        Self {
            mass_kg,
            com_m,
            inertia_com_kg_m2,
        }
    }

    /// Rotational inertia about `point_m` (parallel-axis theorem), kg*m^2.
    pub fn inertia_about(&self, point_m: &Vector3<f64>) -> Matrix3<f64> {
        let d = self.com_m - point_m;
        self.inertia_com_kg_m2
            + self.mass_kg * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
    }
}
