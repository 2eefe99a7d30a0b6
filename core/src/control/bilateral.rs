//! Bilateral 4-channel control of one master/slave axis pair.
//!
//! Goals: position tracking `alpha_p*theta_m - theta_s -> 0` (differential mode) and
//! action/reaction `tau_m + alpha_f*tau_s -> 0` (common mode), with `tau_m`, `tau_s` the
//! RTOB reaction torques in the load convention. Each side gets
//! `acc = kp*e + kd*e_dot - kf*(tau_m + alpha_f*tau_s)/J_n`, `e = alpha_p*theta_m - theta_s`,
//! and the acceleration controller with DOB realises it.
//!
//! The symmetric modal design (`acc_m = (acc_c + acc_d)/2`, `acc_s = (acc_c - acc_d)/2`)
//! is [`BilateralGains::four_channel`]. The paper's Table I gains fit this per-side form
//! with e defined from the master: master kp, kd < 0 pull the master back towards the
//! slave, slave kp, kd > 0 pull the slave towards the master; the error dynamics
//! `e_ddot = (kp_m - kp_s)*e + (kd_m - kd_s)*e_dot` are stable. Their units are 1/s^2
//! and 1/s (acceleration per rad and per rad/s), not the "rad/sec" of Table I.

use crate::observer::JointEstimate;

/// Gains of one side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideGains {
    /// Position gain on e, 1/s^2.
    pub kp_per_s2: f64,
    /// Velocity gain on de/dt, 1/s.
    pub kd_per_s: f64,
    /// Force gain on the force sum (dimensionless: 1 turns a torque error into the
    /// acceleration it would give the nominal inertia).
    pub kf: f64,
    /// Nominal inertia of this side J_n, kg*m^2.
    pub inertia_kg_m2: f64,
}

/// Gains and scaling of one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BilateralGains {
    pub master: SideGains,
    pub slave: SideGains,
    /// Motion scaling: the slave follows `alpha_p*theta_m` (e.g. 0.2 scales hand motion
    /// down five times).
    pub position_scale: f64,
    /// Force scaling: the operator feels `alpha_f` times the slave's reaction torque.
    pub force_scale: f64,
}

impl BilateralGains {
    /// Symmetric 4-channel design: differential `e_ddot + kd*e_dot + kp*e = 0`, common
    /// mode force servo with gain kf.
    pub fn four_channel(kp_per_s2: f64, kd_per_s: f64, kf: f64, inertia_kg_m2: f64) -> Self {
        let side = |sign: f64| SideGains {
            kp_per_s2: sign * kp_per_s2 / 2.0,
            kd_per_s: sign * kd_per_s / 2.0,
            kf: kf / 2.0,
            inertia_kg_m2,
        };
        Self {
            master: side(-1.0),
            slave: side(1.0),
            position_scale: 1.0,
            force_scale: 1.0,
        }
    }

    /// The paper's Table I position gains. The paper gives no force gain; kf = 1 per side
    /// is used so the operator can move the master at all (with kf = 0 the master's DOB
    /// rejects the hand as a disturbance).
    pub fn paper_table1(inertia_kg_m2: f64) -> Self {
        Self {
            master: SideGains {
                kp_per_s2: -1.7518366,
                kd_per_s: -12.861871,
                kf: 1.0,
                inertia_kg_m2,
            },
            slave: SideGains {
                kp_per_s2: 3026.43536,
                kd_per_s: 160.230491,
                kf: 1.0,
                inertia_kg_m2,
            },
            position_scale: 1.0,
            force_scale: 1.0,
        }
    }
}

/// Acceleration references and the two residuals of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BilateralOutput {
    pub master_accel_rad_s2: f64,
    pub slave_accel_rad_s2: f64,
    /// `alpha_p*theta_m - theta_s`, rad.
    pub position_error_rad: f64,
    /// `tau_m + alpha_f*tau_s`, N*m.
    pub force_sum_nm: f64,
}

/// One pair's bilateral controller (stateless: all state is in the estimators).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BilateralController {
    pub gains: BilateralGains,
}

impl BilateralController {
    /// Real-time safe.
    pub fn update(&self, master: &JointEstimate, slave: &JointEstimate) -> BilateralOutput {
        let g = &self.gains;
        let e = g.position_scale * master.theta_rad - slave.theta_rad;
        let e_dot = g.position_scale * master.omega_rad_s - slave.omega_rad_s;
        let force_sum = master.rtob_nm + g.force_scale * slave.rtob_nm;
        let side = |s: &SideGains| {
            s.kp_per_s2 * e + s.kd_per_s * e_dot - s.kf * force_sum / s.inertia_kg_m2
        };
        BilateralOutput {
            master_accel_rad_s2: side(&g.master),
            slave_accel_rad_s2: side(&g.slave),
            position_error_rad: e,
            force_sum_nm: force_sum,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(theta: f64, omega: f64, rtob: f64) -> JointEstimate {
        JointEstimate {
            theta_rad: theta,
            omega_rad_s: omega,
            rtob_nm: rtob,
            ..Default::default()
        }
    }

    #[test]
    fn four_channel_modes_decouple() {
        let c = BilateralController {
            gains: BilateralGains::four_channel(2500.0, 100.0, 1.0, 2e-5),
        };
        let out = c.update(&est(0.01, 0.5, -0.003), &est(0.0, 0.0, 0.001));
        // Differential: acc_m - acc_s = -(kp*e + kd*e_dot) = -(25 + 50).
        assert!((out.master_accel_rad_s2 - out.slave_accel_rad_s2 + 75.0).abs() < 1e-9);
        // Common: acc_m + acc_s = -kf*(tau_m + tau_s)/J = 0.002/2e-5 = 100.
        assert!((out.master_accel_rad_s2 + out.slave_accel_rad_s2 - 100.0).abs() < 1e-9);
        assert!((out.force_sum_nm + 0.002).abs() < 1e-15);
    }

    #[test]
    fn table1_error_dynamics_are_stable() {
        let g = BilateralGains::paper_table1(2e-5);
        // e_ddot = (kp_m - kp_s) e + (kd_m - kd_s) e_dot: both coefficients negative.
        let a0 = g.master.kp_per_s2 - g.slave.kp_per_s2;
        let a1 = g.master.kd_per_s - g.slave.kd_per_s;
        assert!(a0 < 0.0 && a1 < 0.0);
        // Natural frequency sqrt(3028.19) = 55.03 rad/s, damping 173.09/(2*55.03) = 1.57.
        assert!(((-a0).sqrt() - 55.029).abs() < 1e-3);
        assert!((-a1 / (2.0 * (-a0).sqrt()) - 1.5727).abs() < 1e-3);
    }

    #[test]
    fn scaling_enters_error_and_force_sum() {
        let mut g = BilateralGains::four_channel(2500.0, 100.0, 1.0, 2e-5);
        g.position_scale = 0.5;
        g.force_scale = 2.0;
        let out = BilateralController { gains: g }
            .update(&est(0.02, 0.0, -0.004), &est(0.01, 0.0, 0.002));
        assert!(out.position_error_rad.abs() < 1e-15);
        assert!(out.force_sum_nm.abs() < 1e-15);
        assert_eq!(out.master_accel_rad_s2, 0.0);
    }
}
