//! rtobd — sensorless joint-torque estimation and bilateral control for
//! teleoperated surgical robot joints driven by small DC motors.
//!
//! Two crates: the pure core, [`rtobd_core`] (models, observers, controllers, the per-axis
//! step, the safety latch, identification and calibration procedures, CAN codecs,
//! simulated drives, wire types; re-exported here under the same names), whose
//! dependency list keeps it free of I/O, and this one, the I/O around it. Dependency
//! direction: `bin -> daemon -> rt/ipc/bus -> rtobd_core`.
//!
//! | module | what it is for |
//! |---|---|
//! | [`units`], [`model`], [`filter`], [`observer`], [`control`], [`step`], [`ident`], [`drive`], [`sim`], [`wire`] | re-exported from [`rtobd_core`] |
//! | [`calib`] | the core's calibration procedures, run over the real-time cycle on any bus, and their TOML files |
//! | [`config`] | the TOML configuration, validated at start-up (each error names key, value and fix) |
//! | [`urdf`] | URDF files (urdf-rs) -> the core's arm model: the serial chain, fixed links welded |
//! | [`bus`] | CanBus trait: SocketCAN, in-process simulated bus, bus-load arithmetic (I/O) |
//! | [`rt`] | the real-time cycle over a bus, scheduling, start-up of the drives; the core's controller and safety latch |
//! | [`ipc`] | iceoryx2 publishers and subscribers, recorder (CSV, MCAP), Foxglove bridge, ground truth service |
//! | [`daemon`] | the daemon: assembly of the cycle, lifecycle, control protocol and socket, telemetry and its loss counters |
//! | [`monitor`] | `rtobctl top`, the live terminal view |
//! | [`experiment`] | the source paper's Figs. 3-8 reproduced in lockstep simulation |
//! | [`plot`] | PNG line plots for experiments and recordings (I/O, never on the real-time path) |
//! | `testing` | the one test rig builder, child-process harness and logger process (feature `testing`, on for the crate's own tests) |
//!
//! Sign convention used everywhere: every torque that is not the motor's own is a
//! *load torque* on the motor shaft (motor side, N*m), positive when it opposes positive
//! motor torque, as in the paper's eq. 2: `J*theta_ddot = Kt*i - tau_load`.

pub mod bus;
pub mod calib;
pub mod cli;
pub mod config;
pub mod daemon;
pub mod experiment;
pub mod fuzz;
pub mod ipc;
pub mod monitor;
pub mod plot;
pub mod rt;
#[cfg(feature = "testing")]
pub mod testing;
pub mod urdf;

pub use rtobd_core::{control, drive, filter, ident, model, observer, sim, step, units, wire};
