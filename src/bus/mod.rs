//! CAN bus access (I/O): the [`CanBus`] trait (one bus), the [`BusSet`] trait (the
//! buses one cycle serves), SocketCAN, and an in-process simulated bus.
//!
//! The buses are also the cycle's time source: on real hardware that is CLOCK_MONOTONIC;
//! on the simulated bus in lockstep mode it is simulated time, which advances only when
//! the cycle sleeps. The real-time loop therefore runs unchanged against either.
//!
//! One thread serves every bus (docs/can.md, "Several buses"): the cycle sends on each
//! in turn and then reads each in turn against one absolute deadline. The kernel queues
//! one bus's frames while another is read, so the exchange ends when the slowest bus has
//! answered, as it would with `poll` over all sockets or a reader thread per bus, without
//! their wake-ups and hand-offs. (A sample is stamped with its SYNC's time, not its
//! receive time, so the reading order does not change what the estimators see.)

mod clock;
mod error_frame;
mod load;
mod sdo_client;
mod sim;
mod socketcan;

pub use clock::{monotonic_now_ns, sleep_until_ns};
pub use error_frame::{
    class as error_class, decode_error_frame, BusErrorFrame, ControllerState, ProtocolViolation,
    CAN_ERR_FLAG, DATA_PHASE_LOCATIONS,
};
pub use load::{
    fd_frame_bits_worst_case, frame_bits_worst_case, BusLoad, BusLoadError, FdFrameBits,
    FrameFormat, LoadVerdict,
};
pub use sdo_client::{run_sdo_plan, sdo_transfer, SdoTransferError};
pub use sim::{SimBus, SimBusMode, SimPort, SimTiming};
pub use socketcan::{
    restart_interface, wait_any_readable, SocketCanBus, SocketCanConfig, SocketCanStats,
};

use crate::drive::CanFrame;
pub use rtobd_core::wire::MAX_BUSES;

/// A received frame with its receive time on the bus clock, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxFrame {
    pub frame: CanFrame,
    pub timestamp_ns: u64,
}

/// What a receive call can return.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusEvent {
    Frame(RxFrame),
    /// An error frame from the controller (bus-off, error-passive, no-ack, ...).
    Error(BusErrorFrame),
}

/// Why a send failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BusSendError {
    /// The transmit queue is full; the frame was not sent. Retry next cycle.
    #[error("CAN transmit queue full (retry next cycle)")]
    QueueFull,
    /// The controller is bus-off; nothing can be sent until it recovers.
    #[error("CAN controller is bus-off")]
    BusOff,
    /// The interface is down or gone.
    #[error("CAN interface is down")]
    InterfaceDown,
    /// A CAN FD frame on a bus opened without FD (`bus.fd = false`).
    #[error("CAN FD frame on a classic CAN socket (set bus.fd = true)")]
    FdNotEnabled,
    /// The interface refused a CAN FD frame: it is not FD-capable or not configured for FD
    /// (MTU 16; `ip link set IF type can ... fd on`, for vcan `ip link set IF mtu 72`).
    #[error("the CAN interface does not accept CAN FD frames (MTU 16: enable FD on it)")]
    FdNotSupported,
    /// Any other OS error (errno).
    #[error("CAN send failed: errno {0}")]
    Os(i32),
}

/// Why a receive failed (a deadline that passes without a frame is not an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BusReceiveError {
    #[error("CAN interface is down")]
    InterfaceDown,
    #[error("CAN receive failed: errno {0}")]
    Os(i32),
}

/// A CAN bus as the cycle sees it. Real-time safe in every implementation: no
/// allocation and no locks after construction; `receive` blocks at most until its deadline.
pub trait CanBus {
    /// Send frames in order; stops at the first failure and returns how many were sent.
    fn send(&mut self, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>);

    /// Next frame or error frame, waiting at most until `deadline_ns` on the bus clock;
    /// `Ok(None)` when the deadline passed.
    fn receive(&mut self, deadline_ns: u64) -> Result<Option<BusEvent>, BusReceiveError>;

    /// Bus clock, ns.
    fn now_ns(&self) -> u64;

    /// Sleep until `t_ns` on the bus clock (absolute; returns at once if it has passed).
    fn sleep_until(&mut self, t_ns: u64);
}

/// The CAN buses one real-time cycle serves, numbered `0..bus_count()`, on one clock.
/// Real-time safe in every implementation, as [`CanBus`]. Frames on different buses
/// never meet: the same CAN id on two buses is two different nodes.
pub trait BusSet {
    /// How many buses (at least 1, at most [`MAX_BUSES`]).
    fn bus_count(&self) -> usize;

    /// Send frames on bus `bus` in order; as [`CanBus::send`].
    fn send(&mut self, bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>);

    /// Next frame or error frame of bus `bus`, waiting at most until `deadline_ns`; as
    /// [`CanBus::receive`]. Frames of the other buses queue meanwhile.
    fn receive(
        &mut self,
        bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError>;

    /// The common clock, ns.
    fn now_ns(&self) -> u64;

    /// Sleep until `t_ns` on the common clock (absolute).
    fn sleep_until(&mut self, t_ns: u64);

    /// Run `job` with bus `bus` as a single [`CanBus`] (configuration time: SDO bring-up).
    fn with_bus(&mut self, bus: usize, job: &mut dyn FnMut(&mut dyn CanBus));

    /// The socket's own counters of bus `bus` (FD frames, error classes, refusals); None
    /// where there is no socket (the simulated bus). Real-time safe (a copy).
    fn socket_stats(&self, _bus: usize) -> Option<SocketCanStats> {
        None
    }
}

/// One bus is a set of one.
impl BusSet for SocketCanBus {
    fn bus_count(&self) -> usize {
        1
    }
    fn send(&mut self, _bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        CanBus::send(self, frames)
    }
    fn receive(
        &mut self,
        _bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError> {
        CanBus::receive(self, deadline_ns)
    }
    fn now_ns(&self) -> u64 {
        CanBus::now_ns(self)
    }
    fn sleep_until(&mut self, t_ns: u64) {
        CanBus::sleep_until(self, t_ns)
    }
    fn with_bus(&mut self, _bus: usize, job: &mut dyn FnMut(&mut dyn CanBus)) {
        job(self)
    }
    fn socket_stats(&self, _bus: usize) -> Option<SocketCanStats> {
        Some(self.stats())
    }
}

/// Several real buses: bus `k` is element `k`; the clock is the first bus's (every
/// SocketCAN bus reads CLOCK_MONOTONIC).
impl BusSet for Vec<SocketCanBus> {
    fn bus_count(&self) -> usize {
        self.len()
    }
    fn send(&mut self, bus: usize, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        CanBus::send(&mut self[bus], frames)
    }
    fn receive(
        &mut self,
        bus: usize,
        deadline_ns: u64,
    ) -> Result<Option<BusEvent>, BusReceiveError> {
        CanBus::receive(&mut self[bus], deadline_ns)
    }
    fn now_ns(&self) -> u64 {
        CanBus::now_ns(&self[0])
    }
    fn sleep_until(&mut self, t_ns: u64) {
        CanBus::sleep_until(&mut self[0], t_ns)
    }
    fn with_bus(&mut self, bus: usize, job: &mut dyn FnMut(&mut dyn CanBus)) {
        job(&mut self[bus])
    }
    fn socket_stats(&self, bus: usize) -> Option<SocketCanStats> {
        Some(self[bus].stats())
    }
}
