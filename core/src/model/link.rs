//! Gearbox (eqs. 11-12) and the gravity-loaded link behind it (eqs. 14-22).

use crate::units::STANDARD_GRAVITY_M_S2;

/// Gearbox between motor and link: `theta_dot_L = r*theta_dot_m`,
/// `tau_L = (eta/r)*tau_l`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearboxParams {
    /// Reduction ratio r in (0, 1] (1/80 for the paper's rated figures).
    pub ratio: f64,
    /// Efficiency eta in (0, 1].
    pub efficiency: f64,
}

impl GearboxParams {
    /// Factor that reflects a load-side torque to the motor shaft, `r/eta`.
    pub fn load_to_motor_torque(&self) -> f64 {
        self.ratio / self.efficiency
    }
}

/// Rigid link rotating about the joint axis under gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkParams {
    /// Mass of the shaft m_s, kg.
    pub mass_shaft_kg: f64,
    /// Mass of the load m_L, kg.
    pub mass_load_kg: f64,
    /// Distance from the axis to the centre of mass l_c, m.
    pub com_distance_m: f64,
    /// Inertia about the centre of mass I_zz, kg*m^2.
    pub inertia_zz_kg_m2: f64,
    /// Angle between the link's zero and the horizontal, rad (`cos(theta_L + offset)`).
    pub angle_offset_rad: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
}

impl LinkParams {
    /// Total mass `m = m_s + m_L`, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_shaft_kg + self.mass_load_kg
    }

    /// Link inertia about the joint axis `J_L = I_zz + m*l_c^2` (eq. 19), kg*m^2.
    pub fn inertia_about_axis_kg_m2(&self) -> f64 {
        self.inertia_zz_kg_m2 + self.mass_kg() * self.com_distance_m * self.com_distance_m
    }

    /// Peak gravity torque `m*g*l_c` at the link, N*m.
    pub fn gravity_amplitude_load_nm(&self) -> f64 {
        self.mass_kg() * self.gravity_m_s2 * self.com_distance_m
    }

    /// Gravity torque at the link `m*g*l_c*cos(theta_L + offset)` (eq. 22), N*m.
    pub fn gravity_load_nm(&self, theta_load_rad: f64) -> f64 {
        self.gravity_amplitude_load_nm() * (theta_load_rad + self.angle_offset_rad).cos()
    }

    /// A link with no mass (a bare motor, or a joint whose axis is vertical).
    pub fn massless() -> Self {
        Self {
            mass_shaft_kg: 0.0,
            mass_load_kg: 0.0,
            com_distance_m: 0.0,
            inertia_zz_kg_m2: 0.0,
            angle_offset_rad: 0.0,
            gravity_m_s2: STANDARD_GRAVITY_M_S2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_inertia_and_gravity_closed_form() {
        let l = LinkParams {
            mass_shaft_kg: 0.5,
            mass_load_kg: 1.0,
            com_distance_m: 0.12,
            inertia_zz_kg_m2: 2.0e-4,
            angle_offset_rad: 0.0,
            gravity_m_s2: 9.81,
        };
        // J_L = 2e-4 + 1.5*0.0144 = 0.0218.
        assert!((l.inertia_about_axis_kg_m2() - 0.0218).abs() < 1e-15);
        // m*g*l_c = 1.5*9.81*0.12 = 1.7658; at 60 deg: half of it.
        assert!((l.gravity_load_nm(std::f64::consts::FRAC_PI_3) - 0.8829).abs() < 1e-12);
        let g = GearboxParams {
            ratio: 1.0 / 80.0,
            efficiency: 0.8,
        };
        assert!((g.load_to_motor_torque() - 0.015625).abs() < 1e-15);
    }
}

/// Gravity as the observers and controllers know it: `K*cos(r*theta_m + offset)` at the
/// motor, with `K = (r/eta)*m*g*l_c`. This is the form identification returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityModel {
    /// Peak gravity torque at the motor K, N*m.
    pub amplitude_motor_nm: f64,
    /// Gear ratio r (link angle per motor angle).
    pub ratio: f64,
    /// Angle offset at the link, rad.
    pub offset_rad: f64,
}

impl GravityModel {
    /// Exact model of a known gearbox and link.
    pub fn from_link(gearbox: &GearboxParams, link: &LinkParams) -> Self {
        Self {
            amplitude_motor_nm: gearbox.load_to_motor_torque() * link.gravity_amplitude_load_nm(),
            ratio: gearbox.ratio,
            offset_rad: link.angle_offset_rad,
        }
    }

    /// The same model in nominal-`K_t` units, what gravity hold commands (the drive turns
    /// a torque into current with `K_tn`), from physical N*m with the identified `K_t`.
    pub fn in_nominal_units(&self, nominal_nm_per_a: f64, identified_nm_per_a: f64) -> Self {
        Self {
            amplitude_motor_nm: self.amplitude_motor_nm * nominal_nm_per_a / identified_nm_per_a,
            ..*self
        }
    }

    /// Gravity torque at the motor for motor angle `theta_motor_rad`, N*m. Real-time safe.
    pub fn torque_motor_nm(&self, theta_motor_rad: f64) -> f64 {
        self.amplitude_motor_nm * (self.ratio * theta_motor_rad + self.offset_rad).cos()
    }
}
