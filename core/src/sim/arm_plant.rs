//! A simulated arm: the URDF chain's coupled rigid-body dynamics with a geared DC motor at
//! every joint, integrated with RK4.
//!
//! In URDF (link-side) coordinates, with `q = r*theta + offset` per joint:
//!
//! `(M(q) + diag(eta*J_m/r^2))*q_ddot = (eta/r)*(K_t*i - B*theta_dot - tau_f(theta_dot) - tau_ext) - C(q, q_dot)*q_dot - g(q)`
//!
//! which is the single-joint eq. 21 (`J_eff = J_m + r^2*J_L/eta`, eq. 20) multiplied by
//! `eta/r`, with the link's inertia and gravity replaced by the arm's. `tau_ext` is the
//! external load torque at each motor (load convention, as [`Truth`](super::Truth)'s);
//! a [`TipWall`] adds the generalised force `J_v(q)^T F` of its contact force `F` at the
//! tool tip.
//! Friction is kinetic with a `tanh` sign (no stiction state: the single-joint
//! [`Plant`](super::Plant) models sticking; here the arm's coupling is the point).

use super::TipWall;
use crate::model::arm::{ArmModel, JointArray, JointMatrix, MAX_ARM_JOINTS};
use crate::model::{FrictionParams, MotorParams};
use nalgebra::Vector3;

/// The motor and gearbox at one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmMotor {
    pub motor: MotorParams,
    /// Motor-side friction (bearings and gearbox).
    pub friction: FrictionParams,
    /// Gear ratio r, URDF rad per motor rad.
    pub ratio: f64,
    pub efficiency: f64,
    /// URDF angle at motor angle 0, rad.
    pub zero_offset_rad: f64,
}

/// How the arm is simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPlantConfig {
    pub model: ArmModel,
    /// One per chain joint (entries past the joint count unused).
    pub motors: [ArmMotor; MAX_ARM_JOINTS],
    /// RK4 substep, s; a period is split into `ceil(T/substep)` equal steps.
    pub max_substep_s: f64,
    /// `tanh` width of the friction sign, rad/s (motor side).
    pub friction_smoothing_rad_s: f64,
}

/// One joint's ground truth at the end of a period, motor side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmJointTruth {
    pub theta_rad: f64,
    pub omega_rad_s: f64,
    pub accel_rad_s2: f64,
    /// The arm's gravity at this motor, `(r/eta)*g_i(q)`, N*m.
    pub gravity_nm: f64,
    pub friction_nm: f64,
    /// The external load torque that acted, N*m (the joint's own environment plus the
    /// tip contact's share).
    pub external_nm: f64,
    /// The tip contact's share of `external_nm`, `-(r/eta)*(J_v^T F)_i`, N*m.
    pub tip_contact_nm: f64,
}

/// The simulated arm. Real-time safe: fixed-size state, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPlant {
    config: ArmPlantConfig,
    q_rad: JointArray,
    qd_rad_s: JointArray,
    t_s: f64,
    /// Joints held by their brakes: no motion, the rest of the chain moves around them.
    locked: [bool; MAX_ARM_JOINTS],
    tip_wall: Option<TipWall>,
}

/// Solves `a x = b` for the leading `n` x `n` block of a symmetric positive definite `a`
/// by Cholesky, in place (`b` becomes `x`; entries past `n` untouched). False when `a` is
/// not positive definite. Hand-written for the fixed arrays: only the `n` joints of the
/// arm are factored, with no allocation.
// The triangular loops of a factorisation read clearest by index.
#[allow(clippy::needless_range_loop)]
fn cholesky_solve(a: &mut JointMatrix, b: &mut JointArray, n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * b[k];
        }
        b[i] = s / a[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k][i] * b[k];
        }
        b[i] = s / a[i][i];
    }
    true
}

impl ArmPlant {
    /// At rest at motor angles `theta_rad` (chain order).
    pub fn new(config: ArmPlantConfig, theta_rad: &JointArray) -> Self {
        let mut q_rad = [0.0; MAX_ARM_JOINTS];
        for (i, q) in q_rad
            .iter_mut()
            .enumerate()
            .take(config.model.joint_count())
        {
            let m = &config.motors[i];
            *q = m.ratio * theta_rad[i] + m.zero_offset_rad;
        }
        Self {
            config,
            q_rad,
            qd_rad_s: [0.0; MAX_ARM_JOINTS],
            t_s: 0.0,
            locked: [false; MAX_ARM_JOINTS],
            tip_wall: None,
        }
    }

    /// Put a wall in the tool tip's way (or take it away).
    pub fn set_tip_wall(&mut self, wall: Option<TipWall>) {
        self.tip_wall = wall;
    }

    pub fn tip_wall(&self) -> Option<&TipWall> {
        self.tip_wall.as_ref()
    }

    /// The tip wall's force on the tool at state `(q, q_dot)`, base frame, N, and the
    /// URDF joint torques it causes, `J_v^T F` (zero without a wall or contact).
    fn tip_contact(&self, q_rad: &JointArray, qd_rad_s: &JointArray) -> (Vector3<f64>, JointArray) {
        let mut tau = [0.0; MAX_ARM_JOINTS];
        let Some(wall) = &self.tip_wall else {
            return (Vector3::zeros(), tau);
        };
        let model = &self.config.model;
        let tip = model.tool_pose(q_rad).origin_m;
        if wall.depth_m(&tip) <= 0.0 {
            return (Vector3::zeros(), tau);
        }
        let j = model.tool_jacobian(q_rad);
        let n = self.n();
        let mut v = Vector3::zeros();
        for (i, qd) in qd_rad_s.iter().enumerate().take(n) {
            v += j.fixed_view::<3, 1>(0, i) * *qd;
        }
        let f = wall.force_n(&tip, &v);
        for (i, t) in tau.iter_mut().enumerate().take(n) {
            *t = j.fixed_view::<3, 1>(0, i).dot(&f);
        }
        (f, tau)
    }

    /// The force the tip wall applies to the tool now, base frame, N (the true contact
    /// force a tip-force estimate is judged against).
    pub fn tip_force_base_n(&self) -> [f64; 3] {
        let (f, _) = self.tip_contact(&self.q_rad, &self.qd_rad_s);
        [f[0], f[1], f[2]]
    }

    /// Lock joint `i` (its brake engaged: it stops at once and stays) or release it.
    pub fn set_locked(&mut self, i: usize, locked: bool) {
        if i < MAX_ARM_JOINTS {
            if locked {
                self.qd_rad_s[i] = 0.0;
            }
            self.locked[i] = locked;
        }
    }

    pub fn config(&self) -> &ArmPlantConfig {
        &self.config
    }

    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// URDF joint angles, rad.
    pub fn q_rad(&self) -> &JointArray {
        &self.q_rad
    }

    fn n(&self) -> usize {
        self.config.model.joint_count()
    }

    /// URDF accelerations at state `(q, q_dot)` for motor currents `current_a` and external
    /// motor-side load torques `external_nm`, rad/s^2 (zero on locked joints).
    pub fn acceleration(
        &self,
        q_rad: &JointArray,
        qd_rad_s: &JointArray,
        current_a: &JointArray,
        external_nm: &JointArray,
    ) -> JointArray {
        let n = self.n();
        let model = &self.config.model;
        let mut a = model.mass_matrix_kg_m2(q_rad);
        let bias = model.bias_torques_nm(q_rad, qd_rad_s);
        let (_, contact) = self.tip_contact(q_rad, qd_rad_s);
        let mut b = [0.0; MAX_ARM_JOINTS];
        for i in 0..n {
            let mo = &self.config.motors[i];
            let omega_motor = qd_rad_s[i] / mo.ratio;
            let motor_nm = mo.motor.torque_nm(current_a[i])
                - mo.motor.damping_nm_s_per_rad * omega_motor
                - mo.friction
                    .torque_nm(omega_motor, self.config.friction_smoothing_rad_s)
                - external_nm[i];
            b[i] = mo.efficiency / mo.ratio * motor_nm - bias[i] + contact[i];
            a[i][i] += mo.efficiency * mo.motor.inertia_kg_m2 / (mo.ratio * mo.ratio);
        }
        // A locked joint does not accelerate; the others move with it held.
        for i in (0..n).filter(|&i| self.locked[i]) {
            a[i][..n].fill(0.0);
            for row in a.iter_mut().take(n) {
                row[i] = 0.0;
            }
            a[i][i] = 1.0;
            b[i] = 0.0;
        }
        if cholesky_solve(&mut a, &mut b, n) {
            b
        } else {
            [0.0; MAX_ARM_JOINTS]
        }
    }

    /// Hold `current_a` and `external_nm` for `period_s`, integrate (RK4), return each
    /// joint's truth at the end.
    pub fn advance(
        &mut self,
        current_a: &JointArray,
        external_nm: &JointArray,
        period_s: f64,
    ) -> [ArmJointTruth; MAX_ARM_JOINTS] {
        let steps = (period_s / self.config.max_substep_s).ceil().max(1.0) as usize;
        let h = period_s / steps as f64;
        let n = self.n();
        let add = |x: &JointArray, k: &JointArray, s: f64| -> JointArray {
            let mut y = *x;
            for i in 0..n {
                y[i] += s * k[i];
            }
            y
        };
        for _ in 0..steps {
            let (q0, v0) = (self.q_rad, self.qd_rad_s);
            let acc =
                |q: &JointArray, v: &JointArray| self.acceleration(q, v, current_a, external_nm);
            let a1 = acc(&q0, &v0);
            let (q2, v2) = (add(&q0, &v0, h / 2.0), add(&v0, &a1, h / 2.0));
            let a2 = acc(&q2, &v2);
            let (q3, v3) = (add(&q0, &v2, h / 2.0), add(&v0, &a2, h / 2.0));
            let a3 = acc(&q3, &v3);
            let (q4, v4) = (add(&q0, &v3, h), add(&v0, &a3, h));
            let a4 = acc(&q4, &v4);
            for i in 0..n {
                self.q_rad[i] += h / 6.0 * (v0[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
                self.qd_rad_s[i] += h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
            }
            self.t_s += h;
        }
        self.truth(current_a, external_nm)
    }

    /// Each joint's truth at the present state.
    pub fn truth(
        &self,
        current_a: &JointArray,
        external_nm: &JointArray,
    ) -> [ArmJointTruth; MAX_ARM_JOINTS] {
        let accel = self.acceleration(&self.q_rad, &self.qd_rad_s, current_a, external_nm);
        let g = self.config.model.gravity_torques_nm(&self.q_rad);
        let (_, contact) = self.tip_contact(&self.q_rad, &self.qd_rad_s);
        let mut out = [ArmJointTruth::default(); MAX_ARM_JOINTS];
        for (i, t) in out.iter_mut().enumerate().take(self.n()) {
            let mo = &self.config.motors[i];
            let omega = self.qd_rad_s[i] / mo.ratio;
            let tip_contact_nm = -mo.ratio / mo.efficiency * contact[i];
            *t = ArmJointTruth {
                theta_rad: (self.q_rad[i] - mo.zero_offset_rad) / mo.ratio,
                omega_rad_s: omega,
                accel_rad_s2: accel[i] / mo.ratio,
                gravity_nm: mo.ratio / mo.efficiency * g[i],
                friction_nm: mo
                    .friction
                    .torque_nm(omega, self.config.friction_smoothing_rad_s),
                external_nm: external_nm[i] + tip_contact_nm,
                tip_contact_nm,
            };
        }
        out
    }

    /// Kinetic plus potential energy of links and rotors, J (the potential relative to
    /// the base origin): constant when no current, friction or damping acts.
    pub fn energy_j(&self) -> f64 {
        let n = self.n();
        let model = &self.config.model;
        let m = model.mass_matrix_kg_m2(&self.q_rad);
        let qd = &self.qd_rad_s[..n];
        let mut kinetic = 0.0;
        for ((row, qd_i), mo) in m.iter().zip(qd).zip(&self.config.motors) {
            let m_qd: f64 = row.iter().zip(qd).map(|(m_ij, qd_j)| m_ij * qd_j).sum();
            let omega = qd_i / mo.ratio;
            kinetic += 0.5 * qd_i * m_qd + 0.5 * mo.motor.inertia_kg_m2 * omega * omega;
        }
        kinetic + model.potential_energy_j(&self.q_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::arm::{rotation_from_rpy, ArmJoint, RigidBodyInertia};
    use nalgebra::{Matrix3, Vector3};

    fn three_link() -> ArmModel {
        let body = |m: f64, c: [f64; 3], d: [f64; 3]| RigidBodyInertia {
            mass_kg: m,
            com_m: Vector3::from(c),
            inertia_com_kg_m2: Matrix3::from_diagonal(&Vector3::from(d)),
        };
        let joint = |rpy: [f64; 3], xyz: [f64; 3], axis: [f64; 3], b| ArmJoint {
            placement_rotation: rotation_from_rpy(rpy[0], rpy[1], rpy[2]),
            placement_translation_m: Vector3::from(xyz),
            axis: Vector3::from(axis),
            body: b,
        };
        ArmModel::new(
            &[
                joint(
                    [0.0; 3],
                    [0.0, 0.0, 0.1],
                    [0.0, 0.0, 1.0],
                    body(0.9, [0.01, 0.0, 0.03], [1e-3, 1e-3, 1.2e-3]),
                ),
                joint(
                    [0.3, 0.0, 0.0],
                    [0.0, 0.0, 0.08],
                    [0.0, 1.0, 0.0],
                    body(0.6, [0.14, 0.0, 0.0], [1e-4, 4e-3, 4e-3]),
                ),
                joint(
                    [0.0, 0.4, 0.0],
                    [0.28, 0.0, 0.0],
                    [0.0, 1.0, 0.0],
                    body(0.4, [0.15, 0.01, 0.0], [1e-4, 3e-3, 3e-3]),
                ),
            ],
            Vector3::new(0.0, 0.0, -9.80665),
        )
        .unwrap()
    }

    fn plant(friction: FrictionParams, efficiency: f64) -> ArmPlant {
        let motor = ArmMotor {
            motor: MotorParams {
                damping_nm_s_per_rad: 0.0,
                ..MotorParams::paper_default()
            },
            friction,
            ratio: 1.0 / 20.0,
            efficiency,
            zero_offset_rad: 0.2,
        };
        ArmPlant::new(
            ArmPlantConfig {
                model: three_link(),
                motors: [motor; MAX_ARM_JOINTS],
                max_substep_s: 1e-4,
                friction_smoothing_rad_s: 0.01,
            },
            &[4.0, -10.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    /// Released with no current, friction or damping, the arm swings under gravity and
    /// its energy (links and rotors, kinetic and potential) stays what it was.
    #[test]
    fn a_free_swing_conserves_energy() {
        let mut p = plant(FrictionParams::NONE, 1.0);
        let zero = [0.0; MAX_ARM_JOINTS];
        let e0 = p.energy_j();
        let mut travelled = 0.0_f64;
        let q0 = *p.q_rad();
        for _ in 0..2000 {
            p.advance(&zero, &zero, 1e-3);
            travelled = travelled.max((p.q_rad()[1] - q0[1]).abs());
        }
        let drift = (p.energy_j() - e0).abs();
        assert!(travelled > 0.5, "the arm fell: {travelled} rad");
        assert!(drift < 1e-7, "energy {e0} J drifted by {drift} J in 2 s");
    }

    /// Released onto an undamped wall below the tip, the arm bounces on it: the energy of
    /// links, rotors and the wall's spring, `E + k*depth^2/2`, stays what it was, which
    /// holds only if the contact acts on the joints as exactly `J_v^T F` (its power is
    /// `F . v_tip`); the truth reports that torque at the motors.
    #[test]
    fn bouncing_on_an_undamped_tip_wall_conserves_energy() {
        let mut p = plant(FrictionParams::NONE, 1.0);
        let zero = [0.0; MAX_ARM_JOINTS];
        let tip0 = p.config().model.tool_pose(p.q_rad()).origin_m;
        let k = 3000.0;
        let wall = TipWall::new([0.0, 0.0, tip0[2] - 0.02], [0.0, 0.0, 1.0], k, 0.0).unwrap();
        p.set_tip_wall(Some(wall));
        let energy = |p: &ArmPlant| {
            let tip = p.config().model.tool_pose(p.q_rad()).origin_m;
            p.energy_j() + 0.5 * k * wall.depth_m(&tip).max(0.0).powi(2)
        };
        let e0 = energy(&p);
        let (mut deepest, mut peak_force, mut drift) = (0.0_f64, 0.0_f64, 0.0_f64);
        for _ in 0..3000 {
            let truth = p.advance(&zero, &zero, 1e-3);
            let tip = p.config().model.tool_pose(p.q_rad()).origin_m;
            deepest = deepest.max(wall.depth_m(&tip));
            let f = p.tip_force_base_n();
            peak_force = peak_force.max(f[2]);
            assert_eq!([f[0], f[1]], [0.0, 0.0]);
            // The truth's contact torques are the force through the Jacobian, at the motor.
            let j = p.config().model.tool_jacobian(p.q_rad());
            for (i, t) in truth.iter().enumerate().take(3) {
                let expect = -j[(2, i)] * f[2] / 20.0;
                assert!((t.tip_contact_nm - expect).abs() < 1e-12 * (1.0 + expect.abs()));
                assert_eq!(t.external_nm, t.tip_contact_nm);
            }
            drift = drift.max((energy(&p) - e0).abs());
        }
        eprintln!("deepest {deepest} m, peak force {peak_force} N, energy drift {drift} J");
        assert!(
            deepest > 1e-3 && peak_force > 3.0,
            "the tip reached the wall"
        );
        assert!(
            drift < 1e-6 * e0.abs().max(1.0),
            "energy {e0} J drifted by {drift} J"
        );
    }

    /// The motors' gravity torque `(r/eta)*g(q)`, commanded as current, holds the arm
    /// still wherever it is; the truth reports that same torque.
    #[test]
    fn commanding_the_arms_gravity_holds_it() {
        let friction = FrictionParams {
            coulomb_nm: 1e-3,
            static_nm: 1.5e-3,
            stribeck_velocity_rad_s: 0.5,
            viscous_nm_s_per_rad: 1e-6,
        };
        let mut p = plant(friction, 0.9);
        let zero = [0.0; MAX_ARM_JOINTS];
        let truth = p.truth(&zero, &zero);
        let kt = MotorParams::paper_default().torque_constant_nm_per_a;
        let current: JointArray = std::array::from_fn(|i| truth[i].gravity_nm / kt);
        let q0 = *p.q_rad();
        for _ in 0..500 {
            p.advance(&current, &zero, 1e-3);
        }
        for (i, (q, q_start)) in p.q_rad().iter().zip(&q0).enumerate() {
            assert!((q - q_start).abs() < 1e-12, "joint {i} moved");
        }
        // Without it the arm falls.
        let mut fall = plant(friction, 0.9);
        for _ in 0..500 {
            fall.advance(&zero, &zero, 1e-3);
        }
        assert!((fall.q_rad()[1] - q0[1]).abs() > 0.1);
    }
}
