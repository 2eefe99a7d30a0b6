//! A serial arm of revolute joints: the rigid-body chain that a URDF describes, and its
//! joint-space dynamics (gravity g(q), mass matrix M(q), Coriolis/centrifugal C(q, q_dot)q_dot).
//!
//! Conventions (those of URDF and Pinocchio, so the reference data compares one to one):
//! - Body `i` is the link that joint `i` moves. Its frame is the joint frame rotated by
//!   `q_i` about the joint axis; the joint frame sits at the joint's *placement* in the
//!   parent body's frame (URDF `<origin xyz rpy>`).
//! - A body's inertia is given in its own frame: mass, centre of mass, and the rotational
//!   inertia about the centre of mass.
//! - Joint angles and torques are link-side (`q` in rad, `tau` in N*m), as in the URDF;
//!   the axis layer maps them to the motor through the gear ratio.
//! - Gravity is a vector in the base frame (URDF: usually `(0, 0, -9.80665)`).
//!
//! Every function here is allocation-free: joint-space quantities are fixed arrays of
//! [`MAX_ARM_JOINTS`] entries of which the first [`ArmModel::joint_count`] are used, and
//! the rest are written as zero.

mod dynamics;
mod inertia;
mod kinematics;

pub use dynamics::BodyPose;
pub use inertia::{InertiaError, RigidBodyInertia};
pub use kinematics::{TipWrench, ToolJacobian, ToolPose, WRENCH_MIN_SINGULAR_RATIO};

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

/// Most revolute joints one arm may have (a 7-DOF slave plus one spare).
pub const MAX_ARM_JOINTS: usize = 8;

/// A joint-space vector: entry `i` belongs to joint `i` of the chain, entries past the
/// arm's joint count are zero.
pub type JointArray = [f64; MAX_ARM_JOINTS];

/// A joint-space matrix (the mass matrix), row-major, zero outside the arm's joints.
pub type JointMatrix = [[f64; MAX_ARM_JOINTS]; MAX_ARM_JOINTS];

/// One revolute joint and the body it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmJoint {
    /// Rotation from the joint frame to the parent body's frame (URDF `origin rpy`).
    pub placement_rotation: Matrix3<f64>,
    /// Joint frame origin in the parent body's frame, m (URDF `origin xyz`).
    pub placement_translation_m: Vector3<f64>,
    /// Unit rotation axis in the joint frame (URDF `axis xyz`).
    pub axis: Vector3<f64>,
    /// The moved body, in its own frame (including every link welded to it by fixed joints).
    pub body: RigidBodyInertia,
}

/// Why a chain cannot be an [`ArmModel`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ArmModelError {
    #[error("an arm needs 1 to {max} revolute joints, this chain has {count}", max = MAX_ARM_JOINTS)]
    JointCount { count: usize },
    #[error("joint {joint}: the rotation axis is zero or not finite")]
    Axis { joint: usize },
    #[error("joint {joint}: the placement is not a finite rigid transform (rotation must be orthonormal with determinant 1)")]
    Placement { joint: usize },
    #[error("joint {joint}: {problem}")]
    Body { joint: usize, problem: InertiaError },
    #[error("gravity must be a finite vector")]
    Gravity,
}

/// A validated serial chain of revolute joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmModel {
    joints: [ArmJoint; MAX_ARM_JOINTS],
    joint_count: usize,
    gravity_base_m_s2: Vector3<f64>,
    /// The tool frame in the last body's frame (identity: the last body's own frame).
    tip_rotation: Matrix3<f64>,
    tip_translation_m: Vector3<f64>,
}

impl ArmModel {
    /// Checks and stores a chain, base first. Axes are normalised.
    pub fn new(chain: &[ArmJoint], gravity_base_m_s2: Vector3<f64>) -> Result<Self, ArmModelError> {
        if chain.is_empty() || chain.len() > MAX_ARM_JOINTS {
            return Err(ArmModelError::JointCount { count: chain.len() });
        }
        if !gravity_base_m_s2.iter().all(|g| g.is_finite()) {
            return Err(ArmModelError::Gravity);
        }
        let unused = ArmJoint {
            placement_rotation: Matrix3::identity(),
            placement_translation_m: Vector3::zeros(),
            axis: Vector3::z(),
            body: RigidBodyInertia::zero(),
        };
        let mut joints = [unused; MAX_ARM_JOINTS];
        for (index, (slot, joint)) in joints.iter_mut().zip(chain).enumerate() {
            let norm = joint.axis.norm();
            if !norm.is_finite() || norm < 1e-12 {
                return Err(ArmModelError::Axis { joint: index });
            }
            if !is_rotation(&joint.placement_rotation)
                || !joint.placement_translation_m.iter().all(|x| x.is_finite())
            {
                return Err(ArmModelError::Placement { joint: index });
            }
            joint
                .body
                .validate()
                .map_err(|problem| ArmModelError::Body {
                    joint: index,
                    problem,
                })?;
            *slot = ArmJoint {
                axis: joint.axis / norm,
                ..*joint
            };
        }
        Ok(Self {
            joints,
            joint_count: chain.len(),
            gravity_base_m_s2,
            tip_rotation: Matrix3::identity(),
            tip_translation_m: Vector3::zeros(),
        })
    }

    /// The same arm with its tool frame at `translation_m`, turned by `rotation`, in the
    /// last body's frame (a URDF's fixed joints after the last moving one). A rotation
    /// that is not one, or a non-finite translation, leaves the tool frame unchanged.
    pub fn with_tip(mut self, rotation: Matrix3<f64>, translation_m: Vector3<f64>) -> Self {
        if is_rotation(&rotation) && translation_m.iter().all(|x| x.is_finite()) {
            self.tip_rotation = rotation;
            self.tip_translation_m = translation_m;
        }
        self
    }

    /// Number of revolute joints.
    pub fn joint_count(&self) -> usize {
        self.joint_count
    }

    /// The joints, base first.
    pub fn joints(&self) -> &[ArmJoint] {
        &self.joints[..self.joint_count]
    }

    /// Gravity in the base frame, m/s^2.
    pub fn gravity_base_m_s2(&self) -> Vector3<f64> {
        self.gravity_base_m_s2
    }

    /// Total mass of the moving bodies, kg.
    pub fn moving_mass_kg(&self) -> f64 {
        self.joints().iter().map(|j| j.body.mass_kg).sum()
    }

    /// Rotation from body `i`'s frame to its parent's frame at angle `q_rad`.
    fn body_rotation(&self, i: usize, q_rad: f64) -> Matrix3<f64> {
        let joint = &self.joints[i];
        joint.placement_rotation
            * Rotation3::from_axis_angle(&Unit::new_unchecked(joint.axis), q_rad).into_inner()
    }
}

/// Rotation from URDF roll-pitch-yaw (fixed axes X, then Y, then Z: `Rz(yaw)*Ry(pitch)*Rx(roll)`).
pub fn rotation_from_rpy(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Matrix3<f64> {
    Rotation3::from_euler_angles(roll_rad, pitch_rad, yaw_rad).into_inner()
}

fn is_rotation(r: &Matrix3<f64>) -> bool {
    r.iter().all(|x| x.is_finite())
        && (r.transpose() * r - Matrix3::identity()).abs().max() < 1e-9
        && (r.determinant() - 1.0).abs() < 1e-9
}

#[cfg(test)]
mod tests;
