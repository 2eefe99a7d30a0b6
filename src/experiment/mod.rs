//! The source paper's experiments, reproduced in lockstep simulation (pure: returns data;
//! the binary writes files).
//!
//! A master/slave pair under bilateral control; the operator's hand pulls the master,
//! disturbances act on both motors, the slave may touch a wall. Every cycle records the
//! estimates next to the simulated truth so that errors are measured, not eyeballed.

mod arm;
mod metrics;
mod paper;
mod report;
mod runner;

pub use arm::{
    arm_case_config, arm_case_config_edited, arm_markdown_table, arm_suite, run_arm_case,
    run_arm_case_with, ArmCase, ArmExperimentError, ArmKind, ArmMetrics, ArmModelChoice,
    ArmScenario, ArmTrace, ARM_RATE_HZ,
};
pub use metrics::{rms_and_peak, AxisMetrics, PairMetrics};
pub use paper::{paper_suite, Case, DisturbanceKind, VELOCITY_CUTOFF_HZ};
pub use report::markdown_table;
pub use runner::{
    run_pair, AxisSetup, AxisTrace, PairLoop, PairSample, PairScenario, PairTrace, SideSample,
};
