//! Bringing drives onto the bus and taking them off (configuration time, not real time).

use crate::bus::{run_sdo_plan, BusEvent, CanBus, SdoTransferError};
use crate::drive::cia402::heartbeat::NmtState;
use crate::drive::cia402::nmt::{encode_nmt, NmtCommand, NmtTarget};
use crate::drive::cia402::startup::{cst_startup_plan, CstStartupConfig, StartupPlanBuildError};
use crate::drive::cia402::NodeId;

/// Why a drive could not be brought up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BringupError {
    #[error("start-up plan: {0:?}")]
    Plan(StartupPlanBuildError),
    #[error("{0}")]
    Sdo(SdoTransferError),
    #[error("NMT command could not be sent")]
    NmtNotSent,
    /// No boot-up message within the bound after NMT reset communication.
    #[error(
        "no boot-up message within {0} ms of NMT reset communication: check the drive's power \
         and node id, or raise [bus] boot-timeout-ms for a drive that boots slowly"
    )]
    NoBootUp(u32),
}

/// Configure a CiA 402 drive for cyclic synchronous torque and start it: NMT reset
/// communication (every communication object back to its power-on value, whatever an
/// earlier master left), wait for the boot-up message as CANopen masters do (bounded by
/// `boot_timeout_ms`: a drive is deaf while it initialises), the SDO start-up plan (mode,
/// PDO mapping, heartbeats, host-loss reaction, cycle period), NMT start. The power stage
/// stays off: enabling is the cycle's job, so that torque can only follow a live loop.
pub fn bring_up_cia402(
    bus: &mut dyn CanBus,
    cfg: &CstStartupConfig,
    sdo_timeout_ns: u64,
) -> Result<(), BringupError> {
    let plan = cst_startup_plan(cfg).map_err(BringupError::Plan)?;
    let node = NmtTarget::Node(cfg.node);
    // Frames from before the reset (an earlier boot-up, heartbeats) prove nothing.
    while let Ok(Some(_)) = bus.receive(0) {}
    bus.send(&[encode_nmt(NmtCommand::ResetCommunication, node)])
        .1
        .map_err(|_| BringupError::NmtNotSent)?;
    wait_for_boot_up(bus, cfg.node, cfg.boot_timeout_ms)?;
    run_sdo_plan(bus, cfg.node, &plan, sdo_timeout_ns).map_err(BringupError::Sdo)?;
    bus.send(&[encode_nmt(NmtCommand::Start, node)])
        .1
        .map_err(|_| BringupError::NmtNotSent)?;
    Ok(())
}

/// Poll the bus until `node`'s boot-up message (0x700 + node, one byte 0x00).
fn wait_for_boot_up(
    bus: &mut dyn CanBus,
    node: NodeId,
    timeout_ms: u32,
) -> Result<(), BringupError> {
    const POLL_NS: u64 = 1_000_000;
    let deadline = bus.now_ns() + u64::from(timeout_ms) * 1_000_000;
    let id = 0x700 + u32::from(node.get());
    loop {
        while let Ok(Some(ev)) = bus.receive(0) {
            if let BusEvent::Frame(rx) = ev {
                if rx.frame.id() == id && rx.frame.data() == [NmtState::BootUp as u8] {
                    return Ok(());
                }
            }
        }
        let now = bus.now_ns();
        if now >= deadline {
            return Err(BringupError::NoBootUp(timeout_ms));
        }
        bus.sleep_until((now + POLL_NS).min(deadline));
    }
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
