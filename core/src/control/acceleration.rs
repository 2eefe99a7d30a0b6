//! Acceleration control with disturbance compensation and the current limit.

use crate::model::{FrictionParams, NominalParams};

/// A current command after limiting.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CurrentCommand {
    /// Current to send, A (within the limit).
    pub current_a: f64,
    /// The unlimited command exceeded the limit (or was not finite and was zeroed).
    pub saturated: bool,
}

impl CurrentCommand {
    /// Clamp `current_a` to +-`limit_a`; a non-finite request becomes 0 A, saturated.
    pub fn limited(current_a: f64, limit_a: f64) -> Self {
        if !current_a.is_finite() {
            return Self {
                current_a: 0.0,
                saturated: true,
            };
        }
        let c = current_a.clamp(-limit_a, limit_a);
        Self {
            current_a: c,
            saturated: c != current_a,
        }
    }
}

/// `i_ref = (J_n*acc_ref + tau_dis_hat + tau_ff)/K_tn`, limited.
///
/// `tau_dis_hat` must be the DOB estimate of what the feedforward `tau_ff` does not
/// already cover ([`crate::observer::JointEstimate::dob_residual_nm`]); otherwise the
/// feedforward is compensated twice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelerationController {
    pub nominal: NominalParams,
    /// Current limit, A.
    pub current_limit_a: f64,
}

impl AccelerationController {
    /// Real-time safe.
    pub fn current(
        &self,
        accel_ref_rad_s2: f64,
        dob_nm: f64,
        feedforward_nm: f64,
    ) -> CurrentCommand {
        self.torque_to_current(self.torque_nm(accel_ref_rad_s2, dob_nm, feedforward_nm))
    }

    /// The torque before limiting, `J_n*acc_ref + tau_dis_hat + tau_ff`, N*m.
    /// Real-time safe.
    pub fn torque_nm(&self, accel_ref_rad_s2: f64, dob_nm: f64, feedforward_nm: f64) -> f64 {
        self.nominal.inertia_kg_m2 * accel_ref_rad_s2 + dob_nm + feedforward_nm
    }

    /// Direct torque command (gravity hold, idle) through the same limit. Real-time safe.
    pub fn torque_to_current(&self, torque_nm: f64) -> CurrentCommand {
        CurrentCommand::limited(
            torque_nm / self.nominal.torque_constant_nm_per_a,
            self.current_limit_a,
        )
    }
}

/// Friction compensation feedforward from identified parameters (on/off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionFeedforward {
    pub enabled: bool,
    pub model: FrictionParams,
    /// `tanh` sign smoothing, rad/s: no chatter when the joint stands still.
    pub sign_smoothing_rad_s: f64,
}

impl FrictionFeedforward {
    /// Friction torque to add at velocity `omega_rad_s`, N*m (0 when disabled).
    /// Real-time safe.
    pub fn torque_nm(&self, omega_rad_s: f64) -> f64 {
        if self.enabled {
            self.model.torque_nm(omega_rad_s, self.sign_smoothing_rad_s)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn current_law_and_limit() {
        let c = AccelerationController {
            nominal: NominalParams::paper_default(),
            current_limit_a: 2.0,
        };
        // (2e-5*1000 + 0.004 + 0.002)/0.24 = 0.026/0.24 A.
        let cmd = c.current(1000.0, 0.004, 0.002);
        assert!((cmd.current_a - 0.026 / 0.24).abs() < 1e-15 && !cmd.saturated);
        let cmd = c.current(1.0e6, 0.0, 0.0);
        assert_eq!(
            cmd,
            CurrentCommand {
                current_a: 2.0,
                saturated: true
            }
        );
        let cmd = c.current(f64::NAN, 0.0, 0.0);
        assert_eq!(
            cmd,
            CurrentCommand {
                current_a: 0.0,
                saturated: true
            }
        );
    }

    #[test]
    fn feedforward_off_is_zero() {
        let mut ff = FrictionFeedforward {
            enabled: true,
            model: FrictionParams::coulomb_viscous(0.01, 1e-5),
            sign_smoothing_rad_s: 0.0,
        };
        assert!((ff.torque_nm(100.0) - 0.011).abs() < 1e-15);
        ff.enabled = false;
        assert_eq!(ff.torque_nm(100.0), 0.0);
    }
}
