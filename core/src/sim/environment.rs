//! What acts on a simulated joint from outside: disturbances, a wall, an operator's hand.
//!
//! All torques are returned motor side in the load convention (positive opposes positive
//! motor torque). Wall and hand act on the link and are reflected through the gearbox by
//! `r/eta`; disturbances act on the motor, as in the paper's experiments.

use crate::model::JointParams;

/// The paper's three disturbance kinds, applied at the motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Disturbance {
    None,
    /// `A*sin(2*pi*f*t + phase)`.
    Periodic {
        amplitude_nm: f64,
        frequency_hz: f64,
        phase_rad: f64,
    },
    /// Magnitude A along the motion (helps it): `-A*tanh(w/w_s)`.
    Supporting {
        magnitude_nm: f64,
        sign_smoothing_rad_s: f64,
    },
    /// Magnitude A against the motion (resists it): `+A*tanh(w/w_s)`.
    Opposing {
        magnitude_nm: f64,
        sign_smoothing_rad_s: f64,
    },
}

impl Disturbance {
    pub fn torque_nm(&self, t_s: f64, omega_rad_s: f64) -> f64 {
        match *self {
            Self::None => 0.0,
            Self::Periodic {
                amplitude_nm,
                frequency_hz,
                phase_rad,
            } => amplitude_nm * (std::f64::consts::TAU * frequency_hz * t_s + phase_rad).sin(),
            Self::Supporting {
                magnitude_nm,
                sign_smoothing_rad_s,
            } => -magnitude_nm * (omega_rad_s / sign_smoothing_rad_s).tanh(),
            Self::Opposing {
                magnitude_nm,
                sign_smoothing_rad_s,
            } => magnitude_nm * (omega_rad_s / sign_smoothing_rad_s).tanh(),
        }
    }
}

/// A spring-damper wall at link angle `angle_rad`, touched from below: it pushes back
/// only while the link is past it, and never pulls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Contact angle at the link, rad.
    pub angle_rad: f64,
    /// Stiffness at the link, N*m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Damping at the link, N*m*s/rad.
    pub damping_nm_s_per_rad: f64,
}

impl Wall {
    /// Wall torque at the link for link angle and velocity, N*m (>= 0).
    pub fn torque_load_nm(&self, theta_load_rad: f64, omega_load_rad_s: f64) -> f64 {
        let depth = theta_load_rad - self.angle_rad;
        if depth <= 0.0 {
            return 0.0;
        }
        (self.stiffness_nm_per_rad * depth + self.damping_nm_s_per_rad * omega_load_rad_s).max(0.0)
    }
}

/// An operator's hand: an impedance that pulls the link along
/// `theta_ref(t) = offset + A*sin(2*pi*f*t)` (link side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hand {
    pub amplitude_rad: f64,
    pub frequency_hz: f64,
    pub offset_rad: f64,
    /// Hand stiffness at the link, N*m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Hand damping at the link, N*m*s/rad.
    pub damping_nm_s_per_rad: f64,
    /// Plant time the stroke starts at, s: before it the hand holds the link at the
    /// offset (an operator who grips the handle, then moves).
    pub start_s: f64,
}

impl Hand {
    /// Hand torque at the link in the load convention (negative pulls forward), N*m.
    pub fn torque_load_nm(&self, t_s: f64, theta_load_rad: f64, omega_load_rad_s: f64) -> f64 {
        let w = std::f64::consts::TAU * self.frequency_hz;
        let t = (t_s - self.start_s).max(0.0);
        let moving = if t_s >= self.start_s { 1.0 } else { 0.0 };
        let reference = self.offset_rad + self.amplitude_rad * (w * t).sin();
        let reference_rate = moving * self.amplitude_rad * w * (w * t).cos();
        -(self.stiffness_nm_per_rad * (reference - theta_load_rad)
            + self.damping_nm_s_per_rad * (reference_rate - omega_load_rad_s))
    }
}

/// Everything outside the joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Environment {
    pub disturbance: Disturbance,
    pub wall: Option<Wall>,
    pub hand: Option<Hand>,
}

impl Default for Environment {
    fn default() -> Self {
        Self {
            disturbance: Disturbance::None,
            wall: None,
            hand: None,
        }
    }
}

/// External torques at one instant, motor side, load convention, N*m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnvironmentTorques {
    pub disturbance_nm: f64,
    pub wall_nm: f64,
    pub hand_nm: f64,
    /// A simulated arm's tip contact ([`TipWall`](super::TipWall)), this joint's share
    /// (0 on joints outside an arm).
    pub tip_contact_nm: f64,
}

impl EnvironmentTorques {
    pub fn total_nm(&self) -> f64 {
        self.disturbance_nm + self.wall_nm + self.hand_nm + self.tip_contact_nm
    }
}

impl Environment {
    /// External torques on a joint at motor angle/velocity and time.
    pub fn torques(
        &self,
        joint: &JointParams,
        t_s: f64,
        theta_rad: f64,
        omega_rad_s: f64,
    ) -> EnvironmentTorques {
        let r = joint.gearbox.ratio;
        let reflect = joint.gearbox.load_to_motor_torque();
        let (theta_l, omega_l) = (r * theta_rad, r * omega_rad_s);
        EnvironmentTorques {
            disturbance_nm: self.disturbance.torque_nm(t_s, omega_rad_s),
            wall_nm: self
                .wall
                .map_or(0.0, |w| reflect * w.torque_load_nm(theta_l, omega_l)),
            hand_nm: self
                .hand
                .map_or(0.0, |h| reflect * h.torque_load_nm(t_s, theta_l, omega_l)),
            tip_contact_nm: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disturbance_kinds_have_the_paper_signs() {
        let p = Disturbance::Periodic {
            amplitude_nm: 0.02,
            frequency_hz: 2.0,
            phase_rad: 0.0,
        };
        assert!((p.torque_nm(0.125, 0.0) - 0.02).abs() < 1e-15); // sin(pi/2)
        let s = Disturbance::Supporting {
            magnitude_nm: 0.02,
            sign_smoothing_rad_s: 0.5,
        };
        let o = Disturbance::Opposing {
            magnitude_nm: 0.02,
            sign_smoothing_rad_s: 0.5,
        };
        // Moving forward fast: supporting pushes forward (negative load), opposing resists.
        assert!((s.torque_nm(0.0, 100.0) + 0.02).abs() < 1e-15);
        assert!((o.torque_nm(0.0, 100.0) - 0.02).abs() < 1e-15);
        assert_eq!(s.torque_nm(0.0, 0.0), 0.0);
    }

    #[test]
    fn wall_pushes_only_when_penetrated() {
        let w = Wall {
            angle_rad: 0.5,
            stiffness_nm_per_rad: 100.0,
            damping_nm_s_per_rad: 1.0,
        };
        assert_eq!(w.torque_load_nm(0.4, 1.0), 0.0);
        assert!((w.torque_load_nm(0.51, 0.2) - 1.2).abs() < 1e-12);
        // Leaving fast: damping would pull, the wall does not.
        assert_eq!(w.torque_load_nm(0.501, -5.0), 0.0);
    }

    #[test]
    fn environment_reflects_link_torques_through_gearbox() {
        let j = JointParams::paper_default();
        let env = Environment {
            disturbance: Disturbance::None,
            wall: Some(Wall {
                angle_rad: 0.0,
                stiffness_nm_per_rad: 10.0,
                damping_nm_s_per_rad: 0.0,
            }),
            hand: None,
        };
        // theta_m = 8 rad -> theta_L = 0.1 rad -> 1 N*m at the link -> 1/72 N*m at the motor.
        let t = env.torques(&j, 0.0, 8.0, 0.0);
        assert!((t.wall_nm - 1.0 / 72.0).abs() < 1e-15);
    }
}
