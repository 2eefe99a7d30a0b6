//! Calibration procedures (pure): move one axis, fit friction, gravity and inertia with
//! [`crate::ident`], verify the result with the RTOB.
//!
//! They work on any [`CalibAxis`]: the lockstep plant [`SimCalibAxis`] (unit tests) or
//! the daemon's real-time cycle over a bus (`rtobd::calib::CycleCalibAxis`, the
//! `rtobd calibrate` tool). Identified torques are in the DOB's units: the DOB knows only
//! `K_tn`, so a fitted torque is the true one times `K_tn/K_t` (and inertia likewise).
//! Use them with `torque-constant = K_tn` in the RTOB.

mod procedure;

pub use procedure::{
    describe_plan, run_friction, run_gravity, run_inertia, verify, CalibAxis, FrictionPlan,
    FrictionPoint, FrictionResult, FrictionSample, GravityPlan, GravityResult, GravitySample,
    Guard, InertiaPlan, InertiaResult, InertiaRun, RampSample, SimCalibAxis, SoftLimits,
    VerifyPlan, VerifyResult,
};

use crate::ident::IdentError;

/// Why a calibration procedure stopped; each message says what to change.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CalibError {
    /// The axis is (or a plan would take it) outside the soft position range.
    #[error(
        "position {position_rad:.3} rad (motor) is outside the soft range [{min_rad:.3}, \
         {max_rad:.3}] rad; narrow the plan (range, speeds or times) or move the axis towards \
         the middle of its range first"
    )]
    PositionLimit {
        /// Position reached or planned, motor side, rad.
        position_rad: f64,
        min_rad: f64,
        max_rad: f64,
    },
    /// The commanded torque exceeded the torque limit.
    #[error(
        "commanded torque {torque_nm:.4} N*m exceeds the limit {limit_nm:.4} N*m; use lower \
         speeds or torque steps, or check for a blocked joint"
    )]
    TorqueSaturated { torque_nm: f64, limit_nm: f64 },
    /// The axis did not move as commanded (stuck, blocked or torque too small).
    #[error(
        "{what}: reached {reached:.4} but needed {needed:.4}; the joint may be blocked or the \
         command too small: check the joint moves freely, raise the torque or lengthen the run"
    )]
    TooLittleMotion {
        /// Which run.
        what: &'static str,
        /// Reached value (rad/s or rad, see `what`).
        reached: f64,
        /// Needed value.
        needed: f64,
    },
    /// The least-squares fit refused the data.
    #[error("fit refused the data: {0}")]
    Fit(IdentError),
    /// The fit succeeded but explains the data poorly.
    #[error(
        "{what}: residual RMS {rms_nm:.3e} N*m exceeds {limit_nm:.3e} N*m; the model does not \
         explain the data: check for contact with the environment, a loose coupling or noise, \
         and repeat"
    )]
    ResidualTooHigh {
        what: &'static str,
        rms_nm: f64,
        limit_nm: f64,
    },
    /// Stopped by the operator (Ctrl-C) or the axis stopped answering.
    #[error(
        "aborted (operator or axis stopped); the axis was left stopped, nothing was written; \
         run the procedure again"
    )]
    Aborted,
    /// The real-time cycle latched a fault (flags and axes as in the status wire format).
    #[error(
        "the real-time loop latched a fault: {} (flags {flags:#x}, axes mask {axis_mask:#x}); \
         the drives were stopped and disabled, nothing was written; fix the cause and run the \
         procedure again",
        crate::safety::describe_faults(*flags)
    )]
    AxisFault { flags: u32, axis_mask: u64 },
}

impl From<IdentError> for CalibError {
    fn from(e: IdentError) -> Self {
        Self::Fit(e)
    }
}
