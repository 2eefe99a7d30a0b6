//! Velocity estimate, disturbance observer (DOB) and reaction torque observer (RTOB)
//! (pure, real-time safe).
//!
//! The DOB estimates everything that is not nominal motor torque (eq. 33-34):
//! `tau_dis = Kt_n*i - J_n*theta_ddot`, low-pass filtered, in pseudo-derivative form so
//! that no acceleration is differentiated explicitly. The RTOB is the same observer fed
//! with the identified torque constant and inertia, minus the identified internal torques
//! (friction, gravity), so that what remains is the external (reaction) torque
//! (eqs. 35-37). Combining `K_tn + dK_t` and `J_n + dJ` into the identified values is the
//! same as subtracting the paper's parameter-variation terms `dJ*theta_ddot - dK_t*i`.

mod joint;
mod pseudo_derivative;
mod velocity;

pub use joint::{JointEstimate, JointEstimator, ObserverConfig, RtobModel};
pub use pseudo_derivative::PseudoDerivativeObserver;
pub use velocity::VelocityEstimator;
