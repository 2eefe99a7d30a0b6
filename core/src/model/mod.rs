//! Plant physics of one joint: DC motor, gearbox, gravity link, friction (pure); and of a
//! whole serial arm ([`arm`]: URDF chain, g(q), M(q), C(q, q_dot)q_dot).
//!
//! The joint is modelled on the motor side (the paper's eq. 21):
//! `J_eff*theta_ddot + B*theta_dot + tau_f(theta_dot) + (r/eta)*tau_g(theta_L) + tau_ext = Kt*i`
//! with `theta_L = r*theta_m`, `J_eff = J_m + r^2*J_L/eta` (eq. 20) and
//! `tau_g = m*g*l_c*cos(theta_L + offset)` (eq. 22). All torques here are motor-side N*m
//! unless a name says `_load_`.

pub mod arm;
mod friction;
mod link;
mod motor;
mod params;

pub use friction::FrictionParams;
pub use link::{GearboxParams, GravityModel, LinkParams};
pub use motor::MotorParams;
pub use params::{JointParams, NominalParams, ParameterVariation};
