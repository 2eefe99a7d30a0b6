//! Simulated joints with ground truth (pure: time is a number that advances in lockstep).
//!
//! [`Plant`] integrates the motor-side joint equation with RK4 at a substep well below
//! the control period, holds the current command over each period (zero-order hold),
//! optionally lags it through a first-order current loop, enforces stiction, quantises
//! the encoder, and applies an [`Environment`]: the paper's periodic, supporting and
//! opposing disturbances, a spring-damper wall and an operator's hand. Every period it
//! returns the [`Truth`] that estimates are judged against. [`SimClock`] gives drives
//! hosted beside a real bus (vcan-sim) their time: the host's, or locked to SYNC.
//! [`ArmPlant`] integrates a whole URDF arm with a geared motor at every joint (the
//! coupled dynamics M(q), C, g(q)); [`SimArm`] puts it behind the joints' simulated drives.

mod arm_plant;
mod arm_sim;
pub mod clock;
pub mod drive;
mod environment;
mod plant;
mod rng;
mod tip_wall;

pub use arm_plant::{ArmJointTruth, ArmMotor, ArmPlant, ArmPlantConfig};
pub use arm_sim::{SimArm, SimArmError, ARM_FRICTION_SMOOTHING_RAD_S, ARM_SUBSTEP_S};
pub use clock::{ClockMode, SimClock};

/// How the in-process simulated bus's time relates to the wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimBusMode {
    /// Time advances only when the loop sleeps; receiving never waits.
    Lockstep,
    /// Time is CLOCK_MONOTONIC; receiving and sleeping really wait. The plants follow
    /// the host's clock, so a late cycle lets them run on the held command meanwhile, as
    /// real joints would.
    RealTime,
    /// The loop is paced by CLOCK_MONOTONIC (sleeping really waits, lateness is real),
    /// but the plants advance exactly one loop period per cycle, as vcan-sim's
    /// SYNC-locked drives do: the simulated physics is the same however loaded the host.
    Paced,
}

pub use environment::{Disturbance, Environment, EnvironmentTorques, Hand, Wall};
pub use plant::{CoupledJointState, Plant, PlantConfig, Truth};
pub use rng::Rng;
pub use tip_wall::TipWall;
