//! SocketCAN implementation of [`CanBus`] on the `socketcan` crate.
//!
//! Classic and CAN FD: with `fd` the socket is a CAN FD socket (`CAN_RAW_FD_FRAMES`),
//! which sends and receives both formats; each [`CanFrame`] goes out in its own format
//! ([`crate::drive::FrameKind`], `CANFD_BRS` set for BRS) and received FD frames become
//! FD frames. An FD frame on a classic socket is refused ([`BusSendError::FdNotEnabled`]);
//! one the interface refuses (MTU 16: not FD-capable, or a vcan without `mtu 72`) is
//! [`BusSendError::FdNotSupported`].
//!
//! Writes are non-blocking (a full transmit queue is reported, never waited on); reads
//! wait with `ppoll` until the cycle's receive deadline. Kernel receive filters admit
//! only the configured ids, plus all error frames. Receive timestamps are taken on
//! CLOCK_MONOTONIC as the frame is read, the clock the cycle's deadlines use.

use super::error_frame::{class, decode_error_frame, CAN_ERR_FLAG};
use super::{
    monotonic_now_ns, sleep_until_ns, BusEvent, BusReceiveError, BusSendError, CanBus, RxFrame,
};
use crate::drive::{CanFrame, FrameKind};
use socketcan::id::FdFlags;
use socketcan::{
    CanDataFrame, CanFdFrame, CanFdSocket, CanFilter, CanInterface, CanRawFrame, CanSocket,
    EmbeddedFrame, Socket, SocketOptions, StandardId,
};
use std::os::fd::AsRawFd;

const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// `SIOCGSTAMPNS` (linux/sockios.h): receive time of the last packet read, CLOCK_REALTIME.
const SIOCGSTAMPNS: libc::c_ulong = 0x8907;

/// The kernel's receive time of the frame just read, on CLOCK_MONOTONIC: its age on
/// CLOCK_REALTIME subtracted from the monotonic now. None if the kernel has none.
fn kernel_timestamp_ns(fd: std::os::fd::RawFd) -> Option<u64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: SIOCGSTAMPNS writes one timespec to the pointer we pass.
    if unsafe { libc::ioctl(fd, SIOCGSTAMPNS as _, &mut ts) } != 0 {
        return None;
    }
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: writes one timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_REALTIME, &mut now) };
    let ns = |t: &libc::timespec| t.tv_sec as i128 * 1_000_000_000 + t.tv_nsec as i128;
    let age = (ns(&now) - ns(&ts)).clamp(0, i128::from(u64::MAX)) as u64;
    Some(monotonic_now_ns().saturating_sub(age))
}
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_SFF_MASK: u32 = 0x0000_07FF;

/// How to open a SocketCAN interface.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SocketCanConfig {
    /// Interface name, e.g. `can0` or `vcan0`.
    pub interface: String,
    /// Open a CAN FD socket: frames are sent in their own format (classic or FD) and FD
    /// frames are received. Without it, FD frames are refused on send and never received.
    pub fd: bool,
    /// Standard ids to receive; empty receives everything.
    pub receive_ids: Vec<u32>,
    /// Stamp received frames with the kernel's receive time (one `SIOCGSTAMPNS` ioctl
    /// per frame) instead of the time they are read: a simulated drive that was
    /// descheduled then samples at the SYNC's arrival, as real drives do.
    pub kernel_timestamps: bool,
}

enum Sock {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

/// Counters of what the bus layer sent, skipped or could not do, and of the errors the
/// kernel reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SocketCanStats {
    /// Extended-id or remote frames, or frames of a length no format allows, received and
    /// skipped.
    pub unsupported_frames: u64,
    /// Error frames received (every class).
    pub error_frames: u64,
    /// Of those, protocol violations (`CAN_ERR_PROT`: bit, form, stuff or CRC errors; on
    /// an FD bus also those of the data phase, which the kernel reports the same way).
    pub protocol_errors: u64,
    /// Of those, the ones the kernel locates in a field that an FD frame with BRS sends
    /// at the data bitrate (DLC, data, CRC sequence or delimiter,
    /// [`super::error_frame::ProtocolViolation::in_data_phase_field`]).
    pub data_phase_protocol_errors: u64,
    /// Frames not sent because the transmit queue was full.
    pub tx_queue_full: u64,
    /// CAN FD frames sent.
    pub fd_frames_sent: u64,
    /// CAN FD frames received.
    pub fd_frames_received: u64,
    /// CAN FD frames received with the error state indicator (`CANFD_ESI`) set: their
    /// sender is error-passive.
    pub fd_esi_frames: u64,
    /// CAN FD frames not sent: the socket is classic, or the interface refused them.
    pub fd_send_refused: u64,
}

/// One frame as read from the socket.
enum Raw {
    /// Raw id (with flags), length, data.
    Classic(u32, u8, [u8; 8]),
    /// Raw id (with flags), length, `canfd_frame.flags`, data.
    Fd(u32, u8, u8, [u8; 64]),
}

/// A SocketCAN interface.
pub struct SocketCanBus {
    sock: Sock,
    interface: String,
    stats: SocketCanStats,
    kernel_timestamps: bool,
}

/// Why opening failed: which step, and the OS error.
#[derive(Debug, thiserror::Error)]
#[error(
    "CAN interface `{interface}`: {step} failed: {source}{}",
    open_hint(step, interface)
)]
pub struct SocketCanOpenError {
    pub step: &'static str,
    pub interface: String,
    pub source: std::io::Error,
}

/// What to try when the socket itself could not be opened.
fn open_hint(step: &str, interface: &str) -> String {
    if step == "open" {
        format!(
            " (is the interface up? e.g. `ip link set {interface} up`; on a kernel without CAN \
             support, AF_CAN is unavailable)"
        )
    } else {
        String::new()
    }
}

impl SocketCanBus {
    /// Open and configure the socket. Not real-time: call at configuration time.
    pub fn open(config: &SocketCanConfig) -> Result<Self, SocketCanOpenError> {
        let err = |step: &'static str| {
            let interface = config.interface.clone();
            move |source: std::io::Error| SocketCanOpenError {
                step,
                interface,
                source,
            }
        };
        let sock = if config.fd {
            Sock::Fd(CanFdSocket::open(&config.interface).map_err(err("open"))?)
        } else {
            Sock::Classic(CanSocket::open(&config.interface).map_err(err("open"))?)
        };
        let filters: Vec<CanFilter> = config
            .receive_ids
            .iter()
            .map(|&id| {
                CanFilter::new(
                    id & CAN_SFF_MASK,
                    CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG,
                )
            })
            .collect();
        let bus = Self {
            sock,
            interface: config.interface.clone(),
            stats: SocketCanStats::default(),
            kernel_timestamps: config.kernel_timestamps,
        };
        bus.with_options(|s| {
            s.set_nonblocking(true).map_err(err("set non-blocking"))?;
            if !filters.is_empty() {
                s.set_filters(&filters)
                    .map_err(err("set receive filters"))?;
            }
            s.set_error_filter(class::ALL)
                .map_err(err("set error filter"))
        })?;
        Ok(bus)
    }

    fn with_options<T>(&self, f: impl FnOnce(&dyn SockOps) -> T) -> T {
        match &self.sock {
            Sock::Classic(s) => f(s),
            Sock::Fd(s) => f(s),
        }
    }

    pub fn stats(&self) -> SocketCanStats {
        self.stats
    }

    pub fn interface(&self) -> &str {
        &self.interface
    }

    fn fd(&self) -> i32 {
        match &self.sock {
            Sock::Classic(s) => s.as_raw_fd(),
            Sock::Fd(s) => s.as_raw_fd(),
        }
    }

    /// Wait until readable or the deadline; true when readable.
    fn wait_readable(&self, deadline_ns: u64) -> Result<bool, BusReceiveError> {
        wait_any_readable(std::slice::from_ref(self), deadline_ns)
    }

    /// Read one raw frame.
    fn read_one(&mut self) -> std::io::Result<Raw> {
        match &self.sock {
            Sock::Classic(s) => {
                let f = s.read_raw_frame()?;
                Ok(Raw::Classic(f.can_id, f.can_dlc.min(8), f.data))
            }
            Sock::Fd(s) => match s.read_raw_frame()? {
                CanRawFrame::Classic(f) => Ok(Raw::Classic(f.can_id, f.can_dlc.min(8), f.data)),
                CanRawFrame::Fd(f) => Ok(Raw::Fd(f.can_id, f.len, f.flags, f.data)),
            },
        }
    }

    /// Write one frame in its own format (non-blocking).
    fn write_one(&mut self, f: &CanFrame) -> Result<(), BusSendError> {
        let Some(id) = StandardId::new(f.id() as u16) else {
            return Err(BusSendError::Os(libc::EINVAL));
        };
        let r = match (f.kind(), &self.sock) {
            (FrameKind::Classic, sock) => {
                let Some(frame) = CanDataFrame::new(id, f.data()) else {
                    return Err(BusSendError::Os(libc::EINVAL));
                };
                match sock {
                    Sock::Classic(s) => s.write_frame(&frame),
                    Sock::Fd(s) => s.write_frame(&frame),
                }
            }
            (FrameKind::Fd { .. }, Sock::Classic(_)) => {
                self.stats.fd_send_refused += 1;
                return Err(BusSendError::FdNotEnabled);
            }
            (FrameKind::Fd { brs }, Sock::Fd(s)) => {
                let flags = if brs { FdFlags::BRS } else { FdFlags::empty() };
                let Some(frame) = CanFdFrame::with_flags(id, f.data(), flags) else {
                    return Err(BusSendError::Os(libc::EINVAL));
                };
                match s.write_frame(&frame) {
                    Ok(()) => {
                        self.stats.fd_frames_sent += 1;
                        Ok(())
                    }
                    // The kernel refuses a CANFD_MTU write to a device whose MTU is CAN_MTU.
                    Err(e) if e.raw_os_error() == Some(libc::EINVAL) => {
                        self.stats.fd_send_refused += 1;
                        return Err(BusSendError::FdNotSupported);
                    }
                    Err(e) => Err(e),
                }
            }
        };
        r.map_err(|e| {
            let e = send_error(&e);
            if e == BusSendError::QueueFull {
                self.stats.tx_queue_full += 1;
            }
            e
        })
    }
}

/// The socket options both socket kinds share.
trait SockOps {
    fn set_nonblocking(&self, on: bool) -> std::io::Result<()>;
    fn set_filters(&self, filters: &[CanFilter]) -> std::io::Result<()>;
    fn set_error_filter(&self, mask: u32) -> std::io::Result<()>;
}

macro_rules! sock_ops {
    ($t:ty) => {
        impl SockOps for $t {
            fn set_nonblocking(&self, on: bool) -> std::io::Result<()> {
                Socket::set_nonblocking(self, on)
            }
            fn set_filters(&self, filters: &[CanFilter]) -> std::io::Result<()> {
                SocketOptions::set_filters(self, filters)
            }
            fn set_error_filter(&self, mask: u32) -> std::io::Result<()> {
                SocketOptions::set_error_filter(self, mask)
            }
        }
    };
}
sock_ops!(CanSocket);
sock_ops!(CanFdSocket);

fn send_error(e: &std::io::Error) -> BusSendError {
    match e.raw_os_error() {
        Some(libc::EAGAIN) | Some(libc::ENOBUFS) => BusSendError::QueueFull,
        Some(libc::ENETDOWN) | Some(libc::ENXIO) | Some(libc::ENODEV) => {
            BusSendError::InterfaceDown
        }
        Some(code) => BusSendError::Os(code),
        None => BusSendError::Os(0),
    }
}

impl CanBus for SocketCanBus {
    /// Real-time safe: one non-blocking write per frame, each in its own format.
    fn send(&mut self, frames: &[CanFrame]) -> (usize, Result<(), BusSendError>) {
        for (n, f) in frames.iter().enumerate() {
            if let Err(e) = self.write_one(f) {
                return (n, Err(e));
            }
        }
        (frames.len(), Ok(()))
    }

    /// Real-time safe: `ppoll` until the deadline, then one read.
    fn receive(&mut self, deadline_ns: u64) -> Result<Option<BusEvent>, BusReceiveError> {
        loop {
            if !self.wait_readable(deadline_ns)? {
                if monotonic_now_ns() >= deadline_ns {
                    return Ok(None);
                }
                continue;
            }
            let read = match self.read_one() {
                Ok(r) => r,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => continue,
                Err(e) => {
                    let code = e.raw_os_error().unwrap_or(0);
                    return Err(if code == libc::ENETDOWN {
                        BusReceiveError::InterfaceDown
                    } else {
                        BusReceiveError::Os(code)
                    });
                }
            };
            let timestamp_ns = if self.kernel_timestamps {
                kernel_timestamp_ns(self.fd()).unwrap_or_else(monotonic_now_ns)
            } else {
                monotonic_now_ns()
            };
            let (raw_id, frame) = match read {
                Raw::Classic(raw_id, len, data) => {
                    if raw_id & CAN_ERR_FLAG != 0 {
                        self.stats.error_frames += 1;
                        let Some(e) = decode_error_frame(raw_id, &data) else {
                            continue;
                        };
                        if let Some(p) = e.protocol {
                            self.stats.protocol_errors += 1;
                            if p.in_data_phase_field() {
                                self.stats.data_phase_protocol_errors += 1;
                            }
                        }
                        return Ok(Some(BusEvent::Error(e)));
                    }
                    (
                        raw_id,
                        CanFrame::from_parts(raw_id & CAN_SFF_MASK, len, data),
                    )
                }
                Raw::Fd(raw_id, len, flags, data) => {
                    self.stats.fd_frames_received += 1;
                    if flags & FdFlags::ESI.bits() != 0 {
                        self.stats.fd_esi_frames += 1;
                    }
                    let brs = flags & FdFlags::BRS.bits() != 0;
                    (
                        raw_id,
                        CanFrame::from_fd_parts(raw_id & CAN_SFF_MASK, len, brs, &data),
                    )
                }
            };
            if raw_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG) != 0 {
                self.stats.unsupported_frames += 1;
                continue;
            }
            match frame {
                Ok(frame) => {
                    return Ok(Some(BusEvent::Frame(RxFrame {
                        frame,
                        timestamp_ns,
                    })))
                }
                Err(_) => self.stats.unsupported_frames += 1,
            }
        }
    }

    fn now_ns(&self) -> u64 {
        monotonic_now_ns()
    }

    fn sleep_until(&mut self, t_ns: u64) {
        sleep_until_ns(t_ns);
    }
}

/// Wait until one of `buses` (at most [`super::MAX_BUSES`]) has a frame to read, or
/// until `deadline_ns` on CLOCK_MONOTONIC: one `ppoll` over all their sockets. True when
/// one is readable; an interface gone down is an error. Real-time safe (the poll set is
/// on the stack). What a process serving several buses at once waits with (vcan-sim).
pub fn wait_any_readable(
    buses: &[SocketCanBus],
    deadline_ns: u64,
) -> Result<bool, BusReceiveError> {
    assert!(buses.len() <= super::MAX_BUSES, "at most MAX_BUSES sockets");
    let now = monotonic_now_ns();
    let wait = deadline_ns.saturating_sub(now);
    let ts = libc::timespec {
        tv_sec: (wait / 1_000_000_000) as libc::time_t,
        tv_nsec: (wait % 1_000_000_000) as libc::c_long,
    };
    let mut fds = [libc::pollfd {
        fd: -1,
        events: libc::POLLIN,
        revents: 0,
    }; super::MAX_BUSES];
    for (p, b) in fds.iter_mut().zip(buses) {
        p.fd = b.fd();
    }
    // SAFETY: `buses.len()` valid pollfds, a valid timespec, no signal mask.
    let rc = unsafe {
        libc::ppoll(
            fds.as_mut_ptr(),
            buses.len() as libc::nfds_t,
            &ts,
            std::ptr::null(),
        )
    };
    if rc < 0 {
        let e = std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
        return if e == libc::EINTR {
            Ok(false)
        } else {
            Err(BusReceiveError::Os(e))
        };
    }
    let gone = fds[..buses.len()].iter().any(|p| {
        p.revents & (libc::POLLERR | libc::POLLHUP | libc::POLLNVAL) != 0
            && p.revents & libc::POLLIN == 0
    });
    if gone {
        return Err(BusReceiveError::InterfaceDown);
    }
    Ok(rc > 0)
}

/// Restart a bus-off CAN controller over netlink (needs CAP_NET_ADMIN), as `ip link set
/// IFACE type can restart` does. Not real-time (it opens a netlink socket and waits for
/// the kernel): the daemon's main thread calls it when the cycle asks
/// ([`crate::rt::Event::BusOffRecoveryRequested`]). The kernel reports the restart with
/// an error frame, which ends the cycle's bus-off.
pub fn restart_interface(interface: &str) -> Result<(), BusSendError> {
    let iface = CanInterface::open(interface).map_err(|_| BusSendError::InterfaceDown)?;
    iface.restart().map_err(|_| BusSendError::BusOff)
}
