//! Bringing drives onto the bus and taking them off (configuration time, not real time).

use crate::bus::{run_sdo_plan, CanBus, SdoTransferError};
use crate::drive::cia402::nmt::{encode_nmt, NmtCommand, NmtTarget};
use crate::drive::cia402::startup::{cst_startup_plan, CstStartupConfig, StartupPlanBuildError};

/// Why a drive could not be brought up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BringupError {
    #[error("start-up plan: {0:?}")]
    Plan(StartupPlanBuildError),
    #[error("{0}")]
    Sdo(SdoTransferError),
    #[error("NMT command could not be sent")]
    NmtNotSent,
}

/// Configure a CiA 402 drive for cyclic synchronous torque and start it: NMT
/// pre-operational, the SDO start-up plan (mode, PDO mapping, heartbeats, host-loss
/// reaction, cycle period), NMT start. The power stage stays off: enabling is the
/// cycle's job, so that torque can only follow a live loop.
pub fn bring_up_cia402(
    bus: &mut dyn CanBus,
    cfg: &CstStartupConfig,
    sdo_timeout_ns: u64,
) -> Result<(), BringupError> {
    let plan = cst_startup_plan(cfg).map_err(BringupError::Plan)?;
    let node = NmtTarget::Node(cfg.node);
    bus.send(&[encode_nmt(NmtCommand::EnterPreOperational, node)])
        .1
        .map_err(|_| BringupError::NmtNotSent)?;
    run_sdo_plan(bus, cfg.node, &plan, sdo_timeout_ns).map_err(BringupError::Sdo)?;
    bus.send(&[encode_nmt(NmtCommand::Start, node)])
        .1
        .map_err(|_| BringupError::NmtNotSent)?;
    Ok(())
}

/// Take a (disabled) CiA 402 drive back to pre-operational: no PDOs, no watchdog on SYNC.
pub fn take_down_cia402(bus: &mut dyn CanBus, cfg: &CstStartupConfig) -> Result<(), BringupError> {
    bus.send(&[encode_nmt(
        NmtCommand::EnterPreOperational,
        NmtTarget::Node(cfg.node),
    )])
    .1
    .map_err(|_| BringupError::NmtNotSent)
}
