//! The real-time layer: the control law over all axes ([`controller`]), safety
//! supervision ([`safety`]), loop timing ([`histogram`]) and the cycle over a CAN bus
//! ([`cycle`]).
//!
//! Real-time rules: after construction nothing here allocates, locks or logs; commands
//! and events cross to other threads through bounded channels with `try_*` calls.

pub mod bringup;
pub mod controller;
pub mod cycle;
pub mod histogram;
pub mod safety;
pub mod sched;

pub use controller::{
    exact_axis_spec, AxisOutput, AxisSpec, Controller, IdentifyCommand, Mode, PairSpec, StopSpec,
};
pub use cycle::{
    Command, CommandRefusal, Cycle, CycleConfig, Event, LoopStats, NoTelemetry, Telemetry,
};
pub use histogram::Histogram;
pub use safety::{describe_faults, fault, AxisLimits, AxisObservation, AxisSupervisor, FaultLatch};
