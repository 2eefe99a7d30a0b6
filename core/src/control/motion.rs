//! Motion controllers that produce acceleration references (for identification moves
//! and single-axis tests).

/// PD position control: `acc = kp*(theta_ref - theta) + kd*(omega_ref - omega) + acc_ff`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdAcceleration {
    /// 1/s^2.
    pub kp_per_s2: f64,
    /// 1/s.
    pub kd_per_s: f64,
}

impl PdAcceleration {
    /// Real-time safe.
    pub fn accel_rad_s2(
        &self,
        theta_ref: f64,
        omega_ref: f64,
        accel_ff: f64,
        theta: f64,
        omega: f64,
    ) -> f64 {
        self.kp_per_s2 * (theta_ref - theta) + self.kd_per_s * (omega_ref - omega) + accel_ff
    }
}

/// Proportional velocity control: `acc = kv*(omega_ref - omega)`; with DOB compensation
/// the steady-state velocity error is zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityAcceleration {
    /// 1/s.
    pub kv_per_s: f64,
}

impl VelocityAcceleration {
    /// Real-time safe.
    pub fn accel_rad_s2(&self, omega_ref: f64, omega: f64) -> f64 {
        self.kv_per_s * (omega_ref - omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_and_velocity_laws() {
        let pd = PdAcceleration {
            kp_per_s2: 100.0,
            kd_per_s: 20.0,
        };
        assert_eq!(
            pd.accel_rad_s2(1.0, 0.0, 5.0, 0.5, 1.0),
            100.0 * 0.5 - 20.0 + 5.0
        );
        let v = VelocityAcceleration { kv_per_s: 50.0 };
        assert_eq!(v.accel_rad_s2(10.0, 8.0), 100.0);
    }
}
