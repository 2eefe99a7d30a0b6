//! The daemon's assembly (configuration time): a validated [`crate::config::Config`] becomes
//! the real-time cycle's parts ([`setup`]); the command protocol spoken over the control
//! socket ([`control`]); the telemetry from the real-time thread to shared memory and the
//! main thread ([`telemetry`]).

pub mod control;
pub mod setup;
pub mod telemetry;
