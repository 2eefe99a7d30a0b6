//! Calibration over a bus and its files: the pure procedures are `rtobd_core::calib`
//! (re-exported here); [`CycleCalibAxis`] runs them through the daemon's real-time cycle
//! on any bus, and [`file`] reads and writes the calibration TOML.

mod bus_axis;
pub mod file;

pub use bus_axis::CycleCalibAxis;
pub use rtobd_core::calib::*;
