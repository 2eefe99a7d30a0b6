//! Joint-space dynamics of an [`ArmModel`]:
//! `tau = M(q)*q_ddot + C(q, q_dot)*q_dot + g(q)`.
//!
//! - g(q) and C(q, q_dot)*q_dot by the recursive Newton-Euler algorithm (RNEA): velocities
//!   and accelerations outward from the base, forces inward from the tip, each body in its
//!   own frame. Gravity enters as an upward acceleration of the base (`-g`), so the RNEA
//!   torque includes it exactly.
//! - M(q) by the composite-rigid-body algorithm (CRBA): the inertia of the subtree beyond
//!   each joint, accumulated from the tip, gives column `i` from a unit acceleration of
//!   joint `i` alone.
//!
//! Formulated with 3-vectors (angular and linear parts side by side) rather than 6-D
//! spatial algebra: the same algorithms, fewer multiplications for a serial chain.

use super::{ArmModel, JointArray, JointMatrix, MAX_ARM_JOINTS};
use nalgebra::{Matrix3, Vector3};

impl ArmModel {
    /// Inverse dynamics (RNEA): the joint torques, N*m, that give accelerations `qdd_rad_s2`
    /// at angles `q_rad` and velocities `qd_rad_s`, gravity included.
    pub fn inverse_dynamics_nm(
        &self,
        q_rad: &JointArray,
        qd_rad_s: &JointArray,
        qdd_rad_s2: &JointArray,
    ) -> JointArray {
        self.rnea(q_rad, qd_rad_s, qdd_rad_s2, self.gravity_base_m_s2)
    }

    /// Gravity torques g(q), N*m: what holds the arm still at `q_rad`.
    pub fn gravity_torques_nm(&self, q_rad: &JointArray) -> JointArray {
        let zero = [0.0; MAX_ARM_JOINTS];
        self.rnea(q_rad, &zero, &zero, self.gravity_base_m_s2)
    }

    /// The bias torques `C(q, q_dot)*q_dot + g(q)`, N*m, in one pass (what forward dynamics
    /// needs besides M(q)).
    pub fn bias_torques_nm(&self, q_rad: &JointArray, qd_rad_s: &JointArray) -> JointArray {
        self.rnea(
            q_rad,
            qd_rad_s,
            &[0.0; MAX_ARM_JOINTS],
            self.gravity_base_m_s2,
        )
    }

    /// Coriolis and centrifugal torques C(q, q_dot)*q_dot, N*m.
    pub fn coriolis_torques_nm(&self, q_rad: &JointArray, qd_rad_s: &JointArray) -> JointArray {
        self.rnea(q_rad, qd_rad_s, &[0.0; MAX_ARM_JOINTS], Vector3::zeros())
    }

    /// Joint-space mass matrix M(q) (CRBA), kg*m^2: symmetric, positive definite for a
    /// chain whose every body has inertia about its joint axis.
    pub fn mass_matrix_kg_m2(&self, q_rad: &JointArray) -> JointMatrix {
        let n = self.joint_count;
        let mut rotation = [Matrix3::identity(); MAX_ARM_JOINTS];
        for (i, r) in rotation.iter_mut().enumerate().take(n) {
            *r = self.body_rotation(i, q_rad[i]);
        }
        let mut m = [[0.0; MAX_ARM_JOINTS]; MAX_ARM_JOINTS];
        // Composite of bodies i..n in frame i: mass, first moment, inertia about origin i.
        let mut mass = 0.0;
        let mut first_moment = Vector3::zeros();
        let mut inertia = Matrix3::zeros();
        for i in (0..n).rev() {
            let body = &self.joints[i].body;
            if i + 1 < n {
                let r = &rotation[i + 1];
                let p = &self.joints[i + 1].placement_translation_m;
                let h = r * first_moment;
                let about_child = r * inertia * r.transpose();
                // Inertia of the child composite about origin i (shifted by p).
                inertia = about_child
                    + Matrix3::identity() * (mass * p.norm_squared() + 2.0 * p.dot(&h))
                    - (p * p.transpose()) * mass
                    - p * h.transpose()
                    - h * p.transpose();
                first_moment = h + p * mass;
            } else {
                inertia = Matrix3::zeros();
                first_moment = Vector3::zeros();
                mass = 0.0;
            }
            mass += body.mass_kg;
            first_moment += body.com_m * body.mass_kg;
            inertia += body.inertia_about(&Vector3::zeros());

            // Unit acceleration of joint i alone: force and moment on the composite.
            let axis = &self.joints[i].axis;
            let mut force = axis.cross(&first_moment);
            let mut moment = inertia * axis;
            m[i][i] = axis.dot(&moment);
            for j in (0..i).rev() {
                let r = &rotation[j + 1];
                force = r * force;
                moment = r * moment + self.joints[j + 1].placement_translation_m.cross(&force);
                let value = self.joints[j].axis.dot(&moment);
                m[j][i] = value;
                m[i][j] = value;
            }
        }
        m
    }

    fn rnea(
        &self,
        q_rad: &JointArray,
        qd_rad_s: &JointArray,
        qdd_rad_s2: &JointArray,
        gravity_base_m_s2: Vector3<f64>,
    ) -> JointArray {
        let n = self.joint_count;
        let mut rotation = [Matrix3::identity(); MAX_ARM_JOINTS];
        let mut force = [Vector3::zeros(); MAX_ARM_JOINTS];
        let mut moment = [Vector3::zeros(); MAX_ARM_JOINTS];

        // Outward: angular velocity and acceleration, linear acceleration of the origin.
        let mut omega = Vector3::zeros();
        let mut omega_dot = Vector3::zeros();
        let mut accel = -gravity_base_m_s2;
        for i in 0..n {
            let joint = &self.joints[i];
            let r = self.body_rotation(i, q_rad[i]);
            let rt = r.transpose();
            let p = &joint.placement_translation_m;
            accel = rt * (accel + omega_dot.cross(p) + omega.cross(&omega.cross(p)));
            let omega_parent = rt * omega;
            let joint_rate = joint.axis * qd_rad_s[i];
            omega = omega_parent + joint_rate;
            omega_dot =
                rt * omega_dot + joint.axis * qdd_rad_s2[i] + omega_parent.cross(&joint_rate);

            let body = &joint.body;
            let c = &body.com_m;
            let accel_com = accel + omega_dot.cross(c) + omega.cross(&omega.cross(c));
            let i_com = &body.inertia_com_kg_m2;
            force[i] = accel_com * body.mass_kg;
            moment[i] = i_com * omega_dot + omega.cross(&(i_com * omega)) + c.cross(&force[i]);
            rotation[i] = r;
        }

        // Inward: each body carries its child's force and moment, about its own origin.
        let mut tau = [0.0; MAX_ARM_JOINTS];
        for i in (0..n).rev() {
            if i + 1 < n {
                let r = &rotation[i + 1];
                let child_force = r * force[i + 1];
                let child_moment = r * moment[i + 1]
                    + self.joints[i + 1]
                        .placement_translation_m
                        .cross(&child_force);
                force[i] += child_force;
                moment[i] += child_moment;
            }
            tau[i] = self.joints[i].axis.dot(&moment[i]);
        }
        tau
    }
}

/// Pose of one body in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// Rotation from the body's frame to the base frame.
    pub rotation: Matrix3<f64>,
    /// The body frame's origin in the base frame, m.
    pub origin_m: Vector3<f64>,
}

impl ArmModel {
    /// Forward kinematics: every body's pose in the base frame at `q_rad` (entries past
    /// the joint count are the identity).
    pub fn body_poses(&self, q_rad: &JointArray) -> [BodyPose; MAX_ARM_JOINTS] {
        let mut out = [BodyPose {
            rotation: Matrix3::identity(),
            origin_m: Vector3::zeros(),
        }; MAX_ARM_JOINTS];
        let mut rotation = Matrix3::identity();
        let mut origin = Vector3::zeros();
        for (i, pose) in out.iter_mut().enumerate().take(self.joint_count) {
            origin += rotation * self.joints[i].placement_translation_m;
            rotation *= self.body_rotation(i, q_rad[i]);
            *pose = BodyPose {
                rotation,
                origin_m: origin,
            };
        }
        out
    }

    /// Potential energy of the moving bodies in the gravity field, J (zero with every
    /// centre of mass at the base origin's height along gravity).
    pub fn potential_energy_j(&self, q_rad: &JointArray) -> f64 {
        let poses = self.body_poses(q_rad);
        self.joints()
            .iter()
            .zip(&poses)
            .map(|(j, p)| {
                let com = p.origin_m + p.rotation * j.body.com_m;
                -j.body.mass_kg * self.gravity_base_m_s2.dot(&com)
            })
            .sum()
    }
}
