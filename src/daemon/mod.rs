//! The daemon, in one place: a validated [`crate::config::Config`] becomes the real-time
//! cycle's parts ([`setup`]); the lifecycle around a bus, shared with calibration and
//! the tests ([`lifecycle`]); the run itself, threads, signals and systemd
//! ([`run`], [`notify`]); the command protocol ([`control`]) and the socket that serves it
//! ([`server`]); the telemetry from the real-time thread to shared memory and the main
//! thread ([`telemetry`]). The `rtobd` binary only parses arguments.

pub mod control;
pub mod instance;
pub mod lifecycle;
pub mod notify;
pub mod run;
pub mod server;
pub mod setup;
pub mod telemetry;
