//! Controllers (pure, real-time safe): acceleration control with DOB compensation,
//! gravity hold, friction feedforward, bilateral 4-channel control, a whole arm's
//! gravity in the per-axis loop ([`ArmCoupling`]), and the clutch pedal
//! ([`PedalTracker`]).
//!
//! Controllers return an acceleration reference (rad/s^2, motor side) or a torque
//! (N*m); [`AccelerationController`] turns either into a limited current command.

mod acceleration;
mod arm;
mod bilateral;
mod gravity_hold;
mod motion;
mod pedal;

pub use acceleration::{AccelerationController, CurrentCommand, FrictionFeedforward};
pub use arm::{ArmCoupling, ArmJointAxis, ArmMotion, ArmState};
pub use bilateral::{BilateralController, BilateralGains, BilateralOutput, SideGains};
pub use gravity_hold::GravityHold;
pub use motion::{PdAcceleration, VelocityAcceleration};
pub use pedal::{PedalChange, PedalInput, PedalTracker};
