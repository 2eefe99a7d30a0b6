//! The real-time layer: the cycle over a CAN bus ([`cycle`]), loop timing
//! ([`histogram`]), scheduling ([`sched`]) and the drives' start-up ([`bringup`]); the
//! control law over all axes ([`controller`]) and safety supervision ([`safety`]) are the
//! pure core's, re-exported here.
//!
//! Real-time rules: after construction nothing here allocates, locks or logs; commands
//! and events cross to other threads through bounded channels with `try_*` calls.

pub mod bringup;
pub mod cycle;
pub mod estop;
pub mod histogram;
pub mod sched;

pub use rtobd_core::{controller, safety};

pub use controller::{
    exact_axis_spec, AxisOutput, AxisSpec, Controller, HandOff, IdentifyCommand, Mode, PairSpec,
    StopSpec,
};
pub use cycle::{
    BusCounters, Command, CommandRefusal, CommandRequest, ControlState, Cycle, CycleConfig, Event,
    LoopStats, NoTelemetry, Telemetry,
};
pub use estop::EStopLine;
pub use histogram::Histogram;
pub use safety::{describe_faults, fault, AxisLimits, AxisObservation, AxisSupervisor, FaultLatch};
