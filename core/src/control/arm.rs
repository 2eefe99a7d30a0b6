//! A whole arm's model in the per-axis loop: the URDF arm's gravity g(q), computed once per
//! cycle from every joint's angle, replaces the per-joint `K*cos(r*theta + offset)` model of
//! the axes that drive it, in the RTOB and in gravity hold.
//!
//! Why: on a chain, the gravity torque on joint 2 depends on joints 2..n, so the single-joint
//! model is wrong on every joint but the last, and the RTOB would report the error as
//! reaction torque (the paper's eqs. 30-37 are for one joint; docs/arm.md gives the arm form).
//!
//! Mapping (as the configuration's `[[arm]]` states it): URDF angle `q = r*theta + offset`,
//! motor-side torque `(r/eta)*tau` for a URDF joint torque `tau`.

use crate::model::arm::{ArmModel, JointArray, TipWrench, MAX_ARM_JOINTS};

/// How one arm joint maps to its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmJointAxis {
    /// Index of the driving axis in the controller.
    pub axis: usize,
    /// Gear ratio r (URDF rad per motor rad).
    pub ratio: f64,
    /// Efficiency eta of the gearbox.
    pub efficiency: f64,
    /// URDF angle at motor angle 0, rad.
    pub zero_offset_rad: f64,
}

impl ArmJointAxis {
    /// URDF angle at motor angle `theta_rad`.
    pub fn urdf_angle_rad(&self, theta_rad: f64) -> f64 {
        self.ratio * theta_rad + self.zero_offset_rad
    }

    /// A URDF joint torque seen at the motor, `(r/eta)*tau`, N*m.
    pub fn motor_torque_nm(&self, urdf_torque_nm: f64) -> f64 {
        self.ratio / self.efficiency * urdf_torque_nm
    }

    /// A motor-side load torque as the URDF joint torque behind it, `(eta/r)*tau`, N*m.
    pub fn urdf_torque_nm(&self, motor_torque_nm: f64) -> f64 {
        self.efficiency / self.ratio * motor_torque_nm
    }
}

/// An arm and the axes that drive its joints (chain order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCoupling {
    pub model: ArmModel,
    /// Entry `i` drives chain joint `i`; entries past the model's joint count are unused.
    pub joints: [ArmJointAxis; MAX_ARM_JOINTS],
}

impl ArmCoupling {
    /// `joints` in chain order, one per joint of `model`.
    pub fn new(model: ArmModel, joints: &[ArmJointAxis]) -> Option<Self> {
        if joints.len() != model.joint_count() {
            return None;
        }
        let mut all = [ArmJointAxis {
            axis: 0,
            ratio: 1.0,
            efficiency: 1.0,
            zero_offset_rad: 0.0,
        }; MAX_ARM_JOINTS];
        all[..joints.len()].copy_from_slice(joints);
        Some(Self { model, joints: all })
    }

    /// The chain's joints with their axes.
    pub fn joint_axes(&self) -> &[ArmJointAxis] {
        &self.joints[..self.model.joint_count()]
    }

    /// The URDF angles for motor angles given per axis by `theta_of_axis`.
    pub fn urdf_angles_rad(&self, theta_of_axis: impl Fn(usize) -> f64) -> JointArray {
        let mut q = [0.0; MAX_ARM_JOINTS];
        for (qi, j) in q.iter_mut().zip(self.joint_axes()) {
            *qi = j.urdf_angle_rad(theta_of_axis(j.axis));
        }
        q
    }

    /// The wrench at the tool from the joints' external load torques at the motors
    /// (their RTOBs), N and N*m ([`ArmModel::tip_wrench`]). Real-time safe.
    pub fn tip_wrench(
        &self,
        theta_of_axis: impl Fn(usize) -> f64,
        load_motor_nm_of_axis: impl Fn(usize) -> f64,
    ) -> TipWrench {
        let q = self.urdf_angles_rad(theta_of_axis);
        let mut load = [0.0; MAX_ARM_JOINTS];
        for (l, j) in load.iter_mut().zip(self.joint_axes()) {
            *l = j.urdf_torque_nm(load_motor_nm_of_axis(j.axis));
        }
        self.model.tip_wrench(&q, &load)
    }

    /// Gravity torque at each joint's motor, N*m (chain order), for motor angles given
    /// per axis by `theta_of_axis`. Real-time safe.
    pub fn gravity_motor_nm(&self, theta_of_axis: impl Fn(usize) -> f64) -> JointArray {
        let q = self.urdf_angles_rad(theta_of_axis);
        let mut g = self.model.gravity_torques_nm(&q);
        for (gi, j) in g.iter_mut().zip(self.joint_axes()) {
            *gi = j.motor_torque_nm(*gi);
        }
        g
    }
}
