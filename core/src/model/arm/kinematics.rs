//! The tool frame: its pose, the geometric Jacobian, and the wrench at the tool that joint
//! torques imply (the force at the instrument tip from the joints' RTOBs).
//!
//! A wrench `W = (F, M)` that the environment applies to the tool (at the tool frame's
//! origin, in the base frame) acts on joint `i` as the torque `(J^T W)_i`; in the load
//! convention the RTOB reports (positive opposing positive motion) that is `-(J^T W)_i`.
//! So from the joints' external load torques `tau`: `J^T W = -tau`, solved in the
//! least-squares sense. Which components can be recovered
//! depends on the chain:
//! - 6 or more joints: the whole wrench, when `J J^T` is well conditioned;
//! - 3 to 5 joints: the force only, assuming no torque at the tip (a point contact at the
//!   instrument tip), when `J_v J_v^T` is well conditioned;
//! - fewer, or near a singularity: nothing, flagged invalid and reported as zero, never as
//!   a huge number.

use super::{ArmModel, JointArray, MAX_ARM_JOINTS};
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

/// Smallest ratio of the smallest to the largest singular value of the Jacobian block
/// used, below which the wrench components it gives are flagged invalid (a singular
/// posture would turn a small joint-torque error into a huge force).
pub const WRENCH_MIN_SINGULAR_RATIO: f64 = 1e-3;

/// Tool-frame pose in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolPose {
    pub rotation: Matrix3<f64>,
    pub origin_m: Vector3<f64>,
}

/// The geometric Jacobian of the tool frame: rows 0..3 the origin's linear velocity, rows
/// 3..6 the angular velocity, both in the base frame; column `i` per rad/s of joint `i`.
pub type ToolJacobian = SMatrix<f64, 6, MAX_ARM_JOINTS>;

/// The wrench the environment applies to the tool, at the tool frame's origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TipWrench {
    /// Base frame, N.
    pub force_base_n: [f64; 3],
    /// Base frame, N*m.
    pub torque_base_nm: [f64; 3],
    /// Tool frame, N.
    pub force_tool_n: [f64; 3],
    /// Tool frame, N*m.
    pub torque_tool_nm: [f64; 3],
    /// The force components are recoverable at this posture (else they are zero).
    pub force_valid: bool,
    /// The torque components are recoverable (needs 6 joints; else they are zero).
    pub torque_valid: bool,
}

impl ArmModel {
    /// The tool frame's pose at `q_rad`.
    pub fn tool_pose(&self, q_rad: &JointArray) -> ToolPose {
        let last = self.body_poses(q_rad)[self.joint_count - 1];
        ToolPose {
            rotation: last.rotation * self.tip_rotation,
            origin_m: last.origin_m + last.rotation * self.tip_translation_m,
        }
    }

    /// The tool frame's geometric Jacobian at `q_rad` (columns past the joint count zero).
    pub fn tool_jacobian(&self, q_rad: &JointArray) -> ToolJacobian {
        let poses = self.body_poses(q_rad);
        let tip = self.tool_pose(q_rad).origin_m;
        let mut j = ToolJacobian::zeros();
        for (i, (joint, pose)) in self.joints().iter().zip(&poses).enumerate() {
            let z = pose.rotation * joint.axis;
            let v = z.cross(&(tip - pose.origin_m));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }

    /// The tool wrench implied by the joints' external load torques `load_nm` (URDF
    /// joint torques, load convention: positive opposing positive joint motion). See the
    /// module doc for which components are recoverable. Real-time safe.
    pub fn tip_wrench(&self, q_rad: &JointArray, load_nm: &JointArray) -> TipWrench {
        let n = self.joint_count;
        let j = self.tool_jacobian(q_rad);
        let mut b = SMatrix::<f64, MAX_ARM_JOINTS, 1>::zeros();
        for i in 0..n {
            b[i] = -load_nm[i];
        }
        let mut out = TipWrench::default();
        if n >= 6 {
            let normal: Matrix6<f64> = j * j.transpose();
            let rhs: Vector6<f64> = j * b;
            if well_conditioned(normal.symmetric_eigenvalues().as_slice()) {
                if let Some(c) = normal.cholesky() {
                    let w = c.solve(&rhs);
                    out.force_base_n = [w[0], w[1], w[2]];
                    out.torque_base_nm = [w[3], w[4], w[5]];
                    out.force_valid = true;
                    out.torque_valid = true;
                }
            }
        } else if n >= 3 {
            let jv = j.fixed_rows::<3>(0);
            let normal: Matrix3<f64> = jv * jv.transpose();
            let rhs: Vector3<f64> = jv * b;
            if well_conditioned(normal.symmetric_eigenvalues().as_slice()) {
                if let Some(c) = normal.cholesky() {
                    let f = c.solve(&rhs);
                    out.force_base_n = [f[0], f[1], f[2]];
                    out.force_valid = true;
                }
            }
        }
        let r_t = self.tool_pose(q_rad).rotation.transpose();
        let f = r_t * Vector3::from(out.force_base_n);
        let m = r_t * Vector3::from(out.torque_base_nm);
        out.force_tool_n = [f[0], f[1], f[2]];
        out.torque_tool_nm = [m[0], m[1], m[2]];
        out
    }
}

/// Eigenvalues of `J J^T` are the squared singular values of `J`.
fn well_conditioned(eigenvalues: &[f64]) -> bool {
    let max = eigenvalues.iter().copied().fold(0.0, f64::max);
    let min = eigenvalues.iter().copied().fold(f64::INFINITY, f64::min);
    max > 0.0 && min.is_finite() && min >= WRENCH_MIN_SINGULAR_RATIO.powi(2) * max
}
