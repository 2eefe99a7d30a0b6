//! "Stop anywhere" gravity hold (eq. 27): `u = -K_D*theta_dot + (r/eta)*tau_g(theta)`.

use crate::model::GravityModel;

/// Gravity compensation with viscous braking: the arm stays where it is left and moves
/// freely (against K_D) when pushed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityHold {
    /// Damping K_D, N*m*s/rad (motor side).
    pub damping_nm_s_per_rad: f64,
    /// Identified gravity (its amplitude already includes r/eta).
    pub gravity: GravityModel,
}

impl GravityHold {
    /// Motor torque to command, N*m. Real-time safe.
    pub fn torque_nm(&self, theta_rad: f64, omega_rad_s: f64) -> f64 {
        -self.damping_nm_s_per_rad * omega_rad_s + self.gravity.torque_motor_nm(theta_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq27_closed_form() {
        let h = GravityHold {
            damping_nm_s_per_rad: 1e-4,
            gravity: GravityModel {
                amplitude_motor_nm: 0.02,
                ratio: 0.0125,
                offset_rad: 0.0,
            },
        };
        // theta_m = 80*pi/3 -> theta_L = pi/3 -> 0.01 N*m of gravity; minus 1e-4*20.
        let u = h.torque_nm(80.0 * std::f64::consts::FRAC_PI_3, 20.0);
        assert!((u - (0.01 - 0.002)).abs() < 1e-15);
    }
}
