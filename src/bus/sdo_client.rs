//! Expedited SDO transfers over a [`CanBus`] (configuration time, not real time: it waits
//! for each answer up to a timeout).

use super::{BusEvent, BusReceiveError, BusSendError, CanBus};
use crate::drive::cia402::sdo::{
    match_response_frame, ObjectAddr, SdoAbortCode, SdoData, SdoMatchError, SdoRequest,
};
use crate::drive::cia402::{NodeId, COB_SDO_TX};

/// Why an SDO transfer failed; names the object so the message says what was being set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SdoTransferError {
    /// No answer within the timeout.
    #[error(
        "drive {node}: no SDO answer for object {:04X}h sub {} (is the drive powered, on this \
         bus, with this node id?)",
        object.index,
        object.subindex
    )]
    Timeout { node: u8, object: ObjectAddr },
    /// The drive refused.
    #[error(
        "drive {node} refused object {:04X}h sub {}: abort {:08X}h, {code}",
        object.index,
        object.subindex,
        code.0
    )]
    Aborted {
        node: u8,
        object: ObjectAddr,
        code: SdoAbortCode,
    },
    /// An answer that does not fit the request.
    #[error(
        "drive {node}: malformed or mismatched SDO answer for object {:04X}h sub {}",
        object.index,
        object.subindex
    )]
    BadResponse { node: u8, object: ObjectAddr },
    #[error("SDO request not sent: {0}")]
    Send(BusSendError),
    #[error("SDO answer not received: {0}")]
    Receive(BusReceiveError),
}

/// One expedited transfer: send `request` to `node`, wait up to `timeout_ns` for its
/// answer (other frames are skipped). Returns the uploaded data for a read.
pub fn sdo_transfer(
    bus: &mut dyn CanBus,
    node: NodeId,
    request: &SdoRequest,
    timeout_ns: u64,
) -> Result<Option<SdoData>, SdoTransferError> {
    let object = request.addr();
    let id = node.get();
    bus.send(&[request.to_frame(node)])
        .1
        .map_err(SdoTransferError::Send)?;
    let deadline = bus.now_ns() + timeout_ns;
    loop {
        match bus.receive(deadline).map_err(SdoTransferError::Receive)? {
            None => {
                if bus.now_ns() >= deadline {
                    return Err(SdoTransferError::Timeout { node: id, object });
                }
                // Lockstep bus: nothing more will come without time passing.
                let next = (bus.now_ns() + 100_000).min(deadline);
                bus.sleep_until(next);
            }
            Some(BusEvent::Frame(rx)) if rx.frame.id() == u32::from(node.cob_id(COB_SDO_TX)) => {
                return match match_response_frame(request, &rx.frame, node) {
                    Ok(data) => Ok(data),
                    Err(SdoMatchError::Aborted(code)) => Err(SdoTransferError::Aborted {
                        node: id,
                        object,
                        code,
                    }),
                    Err(_) => Err(SdoTransferError::BadResponse { node: id, object }),
                };
            }
            Some(_) => {}
        }
    }
}

/// Run a list of transfers in order, stopping at the first failure.
pub fn run_sdo_plan(
    bus: &mut dyn CanBus,
    node: NodeId,
    plan: &[SdoRequest],
    timeout_ns: u64,
) -> Result<(), SdoTransferError> {
    for request in plan {
        sdo_transfer(bus, node, request, timeout_ns)?;
    }
    Ok(())
}
