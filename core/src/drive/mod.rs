//! Pure CAN protocol codecs for the motor drives: frames in, frames out. No I/O, no
//! sockets, no clocks, no logging; malformed input yields a typed error, never a panic.
//!
//! | module | content |
//! |---|---|
//! | [`frame`] | [`CanFrame`], the crate's own 11-bit CAN frame (classic or FD), and the shared errors |
//! | [`cia402`] | CANopen CiA 301 services and the CiA 402 profile in CST mode |
//! | [`mit`] | MIT mode of CubeMars AK / Damiao DM motors |
//! | [`protocol`] | [`DriveProtocol`], the trait the cycle code uses |
//! | [`config`] | [`AxisConfig`] and [`AnyDrive`] |
//!
//! Units: rad, rad/s, N*m at the drive output unless a name says otherwise (`_mnm`
//! mN*m, `_us` microseconds, `_ms` milliseconds, `per_mille` of rated torque).

#![warn(missing_docs)]

pub mod cia402;
pub mod config;
pub mod frame;
pub mod mit;
pub mod protocol;

pub use config::{AnyDrive, AxisConfig, AxisConfigBuildError, AxisScaling};
pub use frame::{CanFrame, FrameBuildError, FrameDecodeError, FrameKind};
pub use protocol::{
    AxisStatus, CanIdList, CommandEncodeError, Consumed, CycleFrames, DriveClock, DriveProtocol,
    Feedback, PowerRequest, ProtocolKind, TorqueRange,
};

#[cfg(test)]
mod tests_robustness;
