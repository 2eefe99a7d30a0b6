//! DC motor electro-mechanics (eqs. 4-5, 8-10).

use crate::units::{kg_cm2_to_kg_m2, n_cm_per_a_to_n_m_per_a};

/// Electrical and rotor parameters of a brushed DC motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorParams {
    /// Rotor inertia J_m, kg*m^2.
    pub inertia_kg_m2: f64,
    /// Torque constant K_t, N*m/A.
    pub torque_constant_nm_per_a: f64,
    /// Back-EMF constant K_e, V*s/rad (equals K_t in SI).
    pub back_emf_v_s_per_rad: f64,
    /// Terminal resistance R_m, ohm.
    pub resistance_ohm: f64,
    /// Rotor viscous damping B_m, N*m*s/rad (bearing losses; separate from friction).
    pub damping_nm_s_per_rad: f64,
}

impl MotorParams {
    /// The paper's Table I motor: J_n = 0.2 kg*cm^2, K_t = 24 N*cm/A.
    /// Resistance and damping are not given by the paper; plausible values for a
    /// 0.1 kW motor are used.
    pub fn paper_default() -> Self {
        let kt = n_cm_per_a_to_n_m_per_a(24.0);
        Self {
            inertia_kg_m2: kg_cm2_to_kg_m2(0.2),
            torque_constant_nm_per_a: kt,
            back_emf_v_s_per_rad: kt,
            resistance_ohm: 2.0,
            damping_nm_s_per_rad: 0.0,
        }
    }

    /// Motor torque from armature current (eq. 5), N*m.
    pub fn torque_nm(&self, current_a: f64) -> f64 {
        self.torque_constant_nm_per_a * current_a
    }

    /// Armature current of a voltage-driven motor with negligible inductance (eq. 8):
    /// `i = (u - K_e*omega)/R`, A.
    pub fn current_from_voltage_a(&self, voltage_v: f64, omega_rad_s: f64) -> f64 {
        (voltage_v - self.back_emf_v_s_per_rad * omega_rad_s) / self.resistance_ohm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn back_emf_reduces_current() {
        let m = MotorParams::paper_default();
        // 12 V at 10 rad/s: (12 - 0.24*10)/2 = 4.8 A.
        assert!((m.current_from_voltage_a(12.0, 10.0) - 4.8).abs() < 1e-12);
        assert!((m.torque_nm(2.0) - 0.48).abs() < 1e-12);
    }
}
