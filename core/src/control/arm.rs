//! A whole arm's model in the per-axis loop: the URDF arm's gravity g(q), computed once per
//! cycle from every joint's angle, replaces the per-joint `K*cos(r*theta + offset)` model of
//! the axes that drive it, in the RTOB and in gravity hold.
//!
//! Why: on a chain, the gravity torque on joint 2 depends on joints 2..n, so the single-joint
//! model is wrong on every joint but the last, and the RTOB would report the error as
//! reaction torque (the paper's eqs. 30-37 are for one joint; docs/arm.md gives the arm form).
//!
//! With [`ArmCoupling::rtob_dynamics`] the RTOB also subtracts the arm's inertia and
//! Coriolis/centrifugal torques `M(q)q_ddot + C(q, q_dot)q_dot` at the measured state
//! (one RNEA pass, gravity included, at the previous sample instant from central
//! differences of the last three angles: [`ArmMotion`]); the RTOB's own pseudo-derivative
//! inertia is then the rotor's alone, since the links' inertia is in the model torque.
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
    /// Rotor (and gearbox input) inertia, motor side, kg*m^2: what the RTOB's own
    /// inertia becomes with [`ArmCoupling::rtob_dynamics`].
    pub rotor_inertia_kg_m2: f64,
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
    /// The RTOB subtracts `M(q)q_ddot + C q_dot` besides g(q) (else gravity only).
    pub rtob_dynamics: bool,
    /// The DOB's and the acceleration controller's nominal inertia follows the posture:
    /// `J_m + (r^2/eta) M_ii(q)` (else the axis's constant `J_n`).
    pub dob_inertia_follows_posture: bool,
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
            rotor_inertia_kg_m2: 0.0,
        }; MAX_ARM_JOINTS];
        all[..joints.len()].copy_from_slice(joints);
        Some(Self {
            model,
            joints: all,
            rtob_dynamics: false,
            dob_inertia_follows_posture: false,
        })
    }

    /// The same coupling with the DOB's nominal inertia following the posture.
    pub fn with_dob_inertia_following_posture(mut self, enabled: bool) -> Self {
        self.dob_inertia_follows_posture = enabled;
        self
    }

    /// Each joint's inertia at its motor, `J_m + (r^2/eta) M_ii(q)`, kg*m^2 (chain order),
    /// for URDF angles `q_rad`. Real-time safe.
    pub fn motor_inertias_kg_m2(&self, q_rad: &JointArray) -> JointArray {
        let m = self.model.mass_matrix_kg_m2(q_rad);
        let mut out = [0.0; MAX_ARM_JOINTS];
        for (k, (o, j)) in out.iter_mut().zip(self.joint_axes()).enumerate() {
            *o = j.rotor_inertia_kg_m2 + j.ratio * j.ratio / j.efficiency * m[k][k];
        }
        out
    }

    /// The same coupling with the RTOB subtracting the arm's inertia and Coriolis torques
    /// too (see the module doc).
    pub fn with_rtob_dynamics(mut self, enabled: bool) -> Self {
        self.rtob_dynamics = enabled;
        self
    }

    /// Whether axis `axis` drives a joint of this arm.
    pub fn drives_axis(&self, axis: usize) -> Option<&ArmJointAxis> {
        self.joint_axes().iter().find(|j| j.axis == axis)
    }

    /// The arm's rigid-body torque `M(q)q_ddot + C(q, q_dot)q_dot + g(q)` at each joint's
    /// motor, N*m (chain order), for URDF state `(q, q_dot, q_ddot)`. Real-time safe.
    pub fn model_motor_nm(
        &self,
        q_rad: &JointArray,
        qd_rad_s: &JointArray,
        qdd_rad_s2: &JointArray,
    ) -> JointArray {
        let mut tau = self.model.inverse_dynamics_nm(q_rad, qd_rad_s, qdd_rad_s2);
        for (t, j) in tau.iter_mut().zip(self.joint_axes()) {
            *t = j.motor_torque_nm(*t);
        }
        tau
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

    /// Gravity torque at each joint's motor, N*m (chain order), for URDF angles `q_rad`
    /// ([`Self::urdf_angles_rad`]). Real-time safe.
    pub fn gravity_motor_nm(&self, q_rad: &JointArray) -> JointArray {
        let mut g = self.model.gravity_torques_nm(q_rad);
        for (gi, j) in g.iter_mut().zip(self.joint_axes()) {
            *gi = j.motor_torque_nm(*gi);
        }
        g
    }
}

/// The last three fresh angles of an arm's joints, for its state at the middle one by
/// central differences: `q_dot = (q[k] - q[k-2])/2T`, `q_ddot = (q[k] - 2q[k-1] +
/// q[k-2])/T^2`, both centred on sample k-1, where the RTOB evaluates its other model
/// torques. A cycle in which any joint has no fresh angle, or which spans more than one
/// period, restarts the history (the third fresh cycle after it gives the state again).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmMotion {
    /// URDF angles at k-1 and k-2.
    history: [JointArray; 2],
    fresh: u8,
}

/// An arm's URDF state at the previous sample instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState {
    pub q_rad: JointArray,
    pub qd_rad_s: JointArray,
    pub qdd_rad_s2: JointArray,
}

impl ArmMotion {
    /// Feed this cycle's URDF angles (`None`: some joint had no fresh angle or the cycle
    /// spanned more than one period); the state at the previous sample once three
    /// consecutive fresh cycles are known. Real-time safe.
    pub fn update(&mut self, q_now_rad: Option<&JointArray>, period_s: f64) -> Option<ArmState> {
        let Some(q) = q_now_rad else {
            self.fresh = 0;
            return None;
        };
        let [q1, q2] = self.history;
        let known = self.fresh >= 2;
        self.history = [*q, q1];
        self.fresh = self.fresh.saturating_add(1).min(2);
        if !known {
            return None;
        }
        let mut s = ArmState {
            q_rad: q1,
            qd_rad_s: [0.0; MAX_ARM_JOINTS],
            qdd_rad_s2: [0.0; MAX_ARM_JOINTS],
        };
        for i in 0..MAX_ARM_JOINTS {
            s.qd_rad_s[i] = (q[i] - q2[i]) / (2.0 * period_s);
            s.qdd_rad_s2[i] = (q[i] - 2.0 * q1[i] + q2[i]) / (period_s * period_s);
        }
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a quadratic trajectory central differences are exact: `q = a + b t + c t^2`
    /// has `q_dot(t) = b + 2 c t` and `q_ddot = 2 c` at the previous sample. A gap (no
    /// fresh angle) forgets the history: the third fresh cycle after it gives a state again.
    #[test]
    fn arm_motion_gives_the_state_at_the_previous_sample() {
        let period_s = 1e-3;
        let (a, b, c) = (0.3, -1.5, 40.0);
        let q_at = |k: u32| {
            let t = f64::from(k) * period_s;
            let mut q = [0.0; MAX_ARM_JOINTS];
            q[0] = a + b * t + c * t * t;
            q[1] = -2.0 * q[0];
            q
        };
        let mut m = ArmMotion::default();
        assert_eq!(m.update(Some(&q_at(0)), period_s), None);
        assert_eq!(m.update(Some(&q_at(1)), period_s), None);
        for k in 2..6 {
            let s = m.update(Some(&q_at(k)), period_s).unwrap();
            let t = f64::from(k - 1) * period_s;
            assert_eq!(s.q_rad, q_at(k - 1));
            assert!((s.qd_rad_s[0] - (b + 2.0 * c * t)).abs() < 1e-9, "{s:?}");
            assert!((s.qdd_rad_s2[0] - 2.0 * c).abs() < 1e-6, "{s:?}");
            assert!((s.qdd_rad_s2[1] + 4.0 * c).abs() < 1e-6, "{s:?}");
        }
        assert_eq!(m.update(None, period_s), None);
        assert_eq!(m.update(Some(&q_at(7)), period_s), None);
        assert_eq!(m.update(Some(&q_at(8)), period_s), None);
        assert!(m.update(Some(&q_at(9)), period_s).is_some());
    }
}
