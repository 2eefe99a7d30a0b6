//! Coulomb + viscous friction with an optional Stribeck term, motor side.
//!
//! `tau_f(w) = sgn(w)*(F_c + (F_s - F_c)*exp(-(w/w_s)^2)) + B_v*w`.
//! Static friction (stiction) is the breakaway torque F_s at zero velocity; the
//! simulator enforces it as a stick state, observers and compensators never see it.

/// Friction parameters, motor side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionParams {
    /// Coulomb (kinetic) friction F_c, N*m.
    pub coulomb_nm: f64,
    /// Breakaway (static) friction F_s >= F_c, N*m.
    pub static_nm: f64,
    /// Stribeck velocity w_s, rad/s; 0 disables the Stribeck term.
    pub stribeck_velocity_rad_s: f64,
    /// Viscous coefficient B_v, N*m*s/rad.
    pub viscous_nm_s_per_rad: f64,
}

impl FrictionParams {
    /// No friction at all.
    pub const NONE: Self = Self {
        coulomb_nm: 0.0,
        static_nm: 0.0,
        stribeck_velocity_rad_s: 0.0,
        viscous_nm_s_per_rad: 0.0,
    };

    /// Plain Coulomb + viscous model (what the constant-velocity test identifies).
    pub fn coulomb_viscous(coulomb_nm: f64, viscous_nm_s_per_rad: f64) -> Self {
        Self {
            coulomb_nm,
            static_nm: coulomb_nm,
            stribeck_velocity_rad_s: 0.0,
            viscous_nm_s_per_rad,
        }
    }

    /// Friction torque at velocity `omega_rad_s`, N*m.
    ///
    /// `sign_smoothing_rad_s` replaces `sgn(w)` by `tanh(w/eps)` when positive (for
    /// integration and for compensation that must not chatter around zero velocity);
    /// 0 gives the exact sign with `sgn(0) = 0`.
    pub fn torque_nm(&self, omega_rad_s: f64, sign_smoothing_rad_s: f64) -> f64 {
        let sign = if sign_smoothing_rad_s > 0.0 {
            (omega_rad_s / sign_smoothing_rad_s).tanh()
        } else if omega_rad_s > 0.0 {
            1.0
        } else if omega_rad_s < 0.0 {
            -1.0
        } else {
            0.0
        };
        sign * self.magnitude_nm(omega_rad_s) + self.viscous_nm_s_per_rad * omega_rad_s
    }

    /// `F_c + (F_s - F_c)*exp(-(w/w_s)^2)`: the velocity-dependent dry-friction level.
    fn magnitude_nm(&self, omega_rad_s: f64) -> f64 {
        if self.stribeck_velocity_rad_s > 0.0 {
            let x = omega_rad_s / self.stribeck_velocity_rad_s;
            self.coulomb_nm + (self.static_nm - self.coulomb_nm) * (-x * x).exp()
        } else {
            self.coulomb_nm
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coulomb_viscous_exact_values() {
        let f = FrictionParams::coulomb_viscous(0.01, 2.0e-5);
        assert_eq!(f.torque_nm(0.0, 0.0), 0.0);
        assert!((f.torque_nm(100.0, 0.0) - 0.012).abs() < 1e-15);
        assert!((f.torque_nm(-100.0, 0.0) + 0.012).abs() < 1e-15);
    }

    #[test]
    fn stribeck_decays_from_static_to_coulomb() {
        let f = FrictionParams {
            coulomb_nm: 0.008,
            static_nm: 0.012,
            stribeck_velocity_rad_s: 0.5,
            viscous_nm_s_per_rad: 0.0,
        };
        // At w = w_s: F_c + (F_s - F_c)/e.
        let expect = 0.008 + 0.004 * (-1.0f64).exp();
        assert!((f.torque_nm(0.5, 0.0) - expect).abs() < 1e-15);
        assert!((f.torque_nm(50.0, 0.0) - 0.008).abs() < 1e-12);
        // Smooth sign: tanh(1) of the level at w = eps.
        let s = f.torque_nm(0.01, 0.01);
        assert!((s - (1.0f64).tanh() * f.torque_nm(0.01, 0.0)).abs() < 1e-15);
    }
}
