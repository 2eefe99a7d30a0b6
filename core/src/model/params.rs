//! A whole joint: motor, gearbox, link, friction, encoder; nominal vs true parameters.

use super::{FrictionParams, GearboxParams, LinkParams, MotorParams};
use crate::units::{rad_per_pulse, STANDARD_GRAVITY_M_S2};

/// Rated torque at the gearbox output from the paper's Table II, N*m.
pub const PAPER_RATED_TORQUE_OUTPUT_NM: f64 = 25.3;
/// Encoder resolution from the paper's Table II, pulses per motor revolution.
pub const PAPER_ENCODER_PULSES_PER_REV: u32 = 1_003_846;

/// The true (physical) parameters of one joint, as the simulator uses them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointParams {
    pub motor: MotorParams,
    pub gearbox: GearboxParams,
    pub link: LinkParams,
    /// Motor-side equivalent friction (motor bearings and gearbox together).
    pub friction: FrictionParams,
    /// Encoder pulses per motor revolution.
    pub encoder_pulses_per_rev: u32,
    /// Rated torque at the gearbox output, N*m (the reference for "% of rated").
    pub rated_torque_output_nm: f64,
}

impl JointParams {
    /// The paper's motor (Tables I and II) behind a 1/80 gearbox with a 1.5 kg link.
    ///
    /// The paper gives no link, gearbox efficiency or friction values; these are chosen so
    /// that gravity (about 8 % of rated at the motor) and friction (about 3 %) are visible
    /// but small, as on a surgical instrument joint.
    pub fn paper_default() -> Self {
        Self {
            motor: MotorParams::paper_default(),
            gearbox: GearboxParams {
                ratio: 1.0 / 80.0,
                efficiency: 0.9,
            },
            link: LinkParams {
                mass_shaft_kg: 0.5,
                mass_load_kg: 1.0,
                com_distance_m: 0.12,
                inertia_zz_kg_m2: 2.0e-4,
                angle_offset_rad: 0.0,
                gravity_m_s2: STANDARD_GRAVITY_M_S2,
            },
            friction: FrictionParams {
                coulomb_nm: 0.008,
                static_nm: 0.011,
                stribeck_velocity_rad_s: 0.5,
                viscous_nm_s_per_rad: 2.0e-5,
            },
            encoder_pulses_per_rev: PAPER_ENCODER_PULSES_PER_REV,
            rated_torque_output_nm: PAPER_RATED_TORQUE_OUTPUT_NM,
        }
    }

    /// Effective inertia at the motor `J_eff = J_m + r^2*J_L/eta` (eq. 20), kg*m^2.
    pub fn effective_inertia_kg_m2(&self) -> f64 {
        let r = self.gearbox.ratio;
        self.motor.inertia_kg_m2
            + r * r * self.link.inertia_about_axis_kg_m2() / self.gearbox.efficiency
    }

    /// Link angle from motor angle, `theta_L = r*theta_m`, rad.
    pub fn load_angle_rad(&self, theta_motor_rad: f64) -> f64 {
        self.gearbox.ratio * theta_motor_rad
    }

    /// Gravity torque reflected to the motor, `(r/eta)*tau_g(theta_L)`, N*m.
    pub fn gravity_motor_nm(&self, theta_motor_rad: f64) -> f64 {
        self.gearbox.load_to_motor_torque()
            * self
                .link
                .gravity_load_nm(self.load_angle_rad(theta_motor_rad))
    }

    /// Rated torque at the motor shaft, `r*tau_rated_out`, N*m (0.316 N*m for the paper's
    /// 25.3 N*m through 1/80; gearbox losses are part of the output rating).
    pub fn rated_torque_motor_nm(&self) -> f64 {
        self.gearbox.ratio * self.rated_torque_output_nm
    }

    /// The exact gravity model of this joint (what perfect identification would return).
    pub fn gravity_model(&self) -> super::GravityModel {
        super::GravityModel::from_link(&self.gearbox, &self.link)
    }

    /// Encoder quantum, rad per pulse at the motor.
    pub fn encoder_rad_per_pulse(&self) -> f64 {
        rad_per_pulse(self.encoder_pulses_per_rev)
    }

    /// The same joint with its true J_m and K_t moved away from these (nominal) values by
    /// `variation` (eqs. 28-29).
    pub fn with_variation(mut self, variation: ParameterVariation) -> Self {
        self.motor.inertia_kg_m2 += variation.delta_inertia_kg_m2;
        self.motor.torque_constant_nm_per_a += variation.delta_torque_constant_nm_per_a;
        self
    }
}

/// Parameter variation: `J_m = J_n + dJ`, `K_t = K_tn + dK_t` (eqs. 28-29).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ParameterVariation {
    pub delta_inertia_kg_m2: f64,
    pub delta_torque_constant_nm_per_a: f64,
}

impl ParameterVariation {
    /// +10 % inertia and -5 % torque constant relative to the paper's nominal motor.
    pub fn paper_default() -> Self {
        let m = MotorParams::paper_default();
        Self {
            delta_inertia_kg_m2: 0.10 * m.inertia_kg_m2,
            delta_torque_constant_nm_per_a: -0.05 * m.torque_constant_nm_per_a,
        }
    }
}

/// What the controller believes: the nominal inertia and torque constant used by the DOB
/// and the acceleration controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalParams {
    /// J_n, kg*m^2.
    pub inertia_kg_m2: f64,
    /// K_tn, N*m/A.
    pub torque_constant_nm_per_a: f64,
}

impl NominalParams {
    /// The paper's Table I: J_n = 0.2 kg*cm^2, K_tn = 24 N*cm/A.
    pub fn paper_default() -> Self {
        let m = MotorParams::paper_default();
        Self {
            inertia_kg_m2: m.inertia_kg_m2,
            torque_constant_nm_per_a: m.torque_constant_nm_per_a,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_default_derived_numbers() {
        let p = JointParams::paper_default();
        // 25.3 N*m / 80 = 0.31625 N*m at the motor.
        assert!((p.rated_torque_motor_nm() - 0.31625).abs() < 1e-12);
        // J_L = 2e-4 + 1.5*0.12^2 = 0.0218; reflected 0.0218/6400/0.9.
        let j = 2.0e-5 + 0.0218 / 6400.0 / 0.9;
        assert!((p.effective_inertia_kg_m2() - j).abs() < 1e-18);
        // Gravity at theta_L = 0: 1.5*9.80665*0.12/80/0.9.
        let g0 = 1.5 * 9.80665 * 0.12 / 80.0 / 0.9;
        assert!((p.gravity_motor_nm(0.0) - g0).abs() < 1e-15);
        // Half a link turn up (theta_m = 80*pi/2) the link is vertical: no gravity torque.
        assert!(p.gravity_motor_nm(40.0 * std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn variation_moves_true_parameters() {
        let p = JointParams::paper_default().with_variation(ParameterVariation::paper_default());
        assert!((p.motor.inertia_kg_m2 - 2.2e-5).abs() < 1e-18);
        assert!((p.motor.torque_constant_nm_per_a - 0.228).abs() < 1e-15);
    }
}
