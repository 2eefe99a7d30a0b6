//! Shared-memory interface (I/O): the daemon publishes per-cycle estimates and 10 Hz status
//! over iceoryx2; loggers, GUIs and Python scripts subscribe without ever slowing the
//! real-time loop.
//!
//! Each topic is a pair of iceoryx2 services with the same configuration on both sides:
//!
//! | topic | payload | publish-subscribe service | event service | reader buffer |
//! |---|---|---|---|---|
//! | estimates | [`EstimateSample`] (1056 B) | `rtobd/estimate` | `rtobd/estimate/event` | 512 samples |
//! | status | [`StatusSample`] (144 B) | `rtobd/status` | `rtobd/status/event` | 16 samples |
//!
//! The event service's name is always the data service's name plus `/event`
//! ([`event_service_name`]): one rule, so a publisher and its readers cannot disagree on
//! where the wake-ups go.
//!
//! Both publish-subscribe services have history 0 (a new reader sees only new samples),
//! at most one publisher and [`MAX_READERS`] readers, and no safe overflow: a reader whose
//! buffer is full misses the *new* sample, and the publisher, which never blocks or
//! retries (`DiscardData`), counts that miss ([`PublishStats::reader_misses`]). The reader
//! sees the gap in the cycle counter. The estimate buffer holds 128 ms at 4 kHz, so a
//! reader has to stall that long before it loses anything. After every sample the
//! publisher notifies the event service, so readers block in
//! [`EstimateSubscriber::wait`] instead of polling.
//!
//! Whoever starts first creates the services, so every side (this module, the Python
//! example) asks for exactly the settings in [`Topic`]; a reader built for another layout
//! is refused at start-up (payload type name, size and alignment are checked by iceoryx2).
//!
//! Every resource lives under one daemon's [`IpcDir`] (beside its control socket), with
//! rtobd's own iceoryx2 service type [`Fenced`]: readers in the daemon's group get every
//! sample, other users are refused at the directory (see [`domain`]).
//!
//! Threading: the ports are single-threaded (`!Send`): create the publisher on the thread
//! that will publish, before its loop starts.

pub mod domain;
mod messages;
mod publisher;
mod subscriber;

pub mod foxglove;
pub mod record;
pub mod truth;

#[cfg(test)]
mod tests;

pub use messages::{
    fault, ArmEstimate, AxisEstimate, EstimateSample, Mode, StatusSample, ESTIMATE_LAYOUT_VERSION,
    MAX_ARMS, MAX_AXES, NO_FAULT_CYCLE, STATUS_LAYOUT_VERSION, TIP_FORCE_VALID, TIP_TORQUE_VALID,
};
pub use publisher::{
    EstimatePublisher, PublishFailure, PublishStats, SamplePublisher, StatusPublisher,
};
pub use subscriber::{EstimateSubscriber, ReceiveStats, SampleSubscriber, StatusSubscriber};

pub use domain::{Fenced, IpcDir};

use core::fmt::Debug;
use iceoryx2::prelude::*;

/// Most readers (subscribers and listeners) one topic accepts at once.
pub const MAX_READERS: usize = 8;

/// The daemon's default estimate service.
pub const ESTIMATE_SERVICE: &str = "rtobd/estimate";

/// The daemon's default status service.
pub const STATUS_SERVICE: &str = "rtobd/status";

/// The event service that carries the wake-ups of publish-subscribe service `data`.
pub fn event_service_name(data: &str) -> String {
    format!("{data}/event")
}

/// A payload type published by rtobd, with the service settings every side must agree on.
pub trait Topic: ZeroCopySend + Copy + Debug + 'static {
    /// Default publish-subscribe service name.
    const SERVICE: &'static str;
    /// Samples a reader can queue; when they are all unread, new samples miss this reader.
    const SUBSCRIBER_BUFFER: usize;
    /// Short name for logs ("estimate", "status").
    const NAME: &'static str;
}

impl Topic for EstimateSample {
    const SERVICE: &'static str = ESTIMATE_SERVICE;
    const SUBSCRIBER_BUFFER: usize = 512;
    const NAME: &'static str = "estimate";
}

impl Topic for StatusSample {
    const SERVICE: &'static str = STATUS_SERVICE;
    const SUBSCRIBER_BUFFER: usize = 16;
    const NAME: &'static str = "status";
}

/// Why a publisher or subscriber could not be created. Only construction fails; the
/// real-time calls count their failures instead (see [`PublishStats`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcError {
    /// The service name is not a valid iceoryx2 service name.
    #[error("invalid iceoryx2 service name {name:?}: {reason}")]
    InvalidServiceName { name: String, reason: String },
    /// The daemon's shared-memory directory does not exist: no daemon serves that
    /// socket (yet); a reader may try again.
    #[error(
        "shared-memory directory {dir} does not exist: is rtobd running, with its control \
         socket in {socket_dir} (--socket / RTOBD_SOCKET)?"
    )]
    NoDaemon { dir: String, socket_dir: String },
    /// The daemon's shared-memory directory is unreachable (not in the daemon's group)
    /// or unusable.
    #[error("shared-memory directory {dir}: {reason}")]
    Directory { dir: String, reason: String },
    /// The iceoryx2 node could not be created (permissions in the directory).
    #[error("cannot create iceoryx2 node: {reason}")]
    Node { reason: String },
    /// The service exists with incompatible settings or payload type, or could not be made.
    #[error("cannot open or create iceoryx2 service {name:?}: {reason}")]
    Service { name: String, reason: String },
    /// A port (publisher, subscriber, notifier, listener) could not be created, e.g.
    /// because the service already has its maximum number of them.
    #[error("cannot create a port on iceoryx2 service {name:?}: {reason}")]
    Port { name: String, reason: String },
}

/// A node for one publisher or subscriber, its resources under `dir`. Signal handling is
/// disabled: the daemon and the tools own SIGINT/SIGTERM, iceoryx2 must not install
/// handlers behind their back.
///
/// The directory must exist: the daemon creates it (with the right owner, group and
/// mode) before its publishers; iceoryx2 would otherwise create it open to everyone.
fn create_node(dir: &IpcDir, name: &str) -> Result<Node<Fenced>, IpcError> {
    let config = dir.config()?;
    dir.check_readable()?;
    let node_name = NodeName::new(name).map_err(|e| IpcError::Node {
        reason: format!("node name {name:?}: {e:?}"),
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Fenced>()
        .map_err(|e| IpcError::Node {
            reason: format!("{e:?}"),
        })
}

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| IpcError::InvalidServiceName {
        name: name.to_string(),
        reason: format!("{e:?}"),
    })
}

pub(crate) type DataService<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Fenced, T, ()>;
type EventService = iceoryx2::service::port_factory::event::PortFactory<Fenced>;

/// Opens or creates the publish-subscribe service with the topic's settings. Every setting
/// is explicit, so that whichever side creates the service, the others can open it.
fn open_data_service<T: Topic>(
    node: &Node<Fenced>,
    name: &str,
) -> Result<DataService<T>, IpcError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(1)
        .max_subscribers(MAX_READERS)
        .history_size(0)
        .subscriber_max_buffer_size(T::SUBSCRIBER_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(false)
        .open_or_create()
        .map_err(|e| IpcError::Service {
            name: name.to_string(),
            reason: format!("{e:?}"),
        })
}

/// Opens or creates the event service that wakes readers.
fn open_event_service(node: &Node<Fenced>, name: &str) -> Result<EventService, IpcError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(1)
        .max_listeners(MAX_READERS)
        .open_or_create()
        .map_err(|e| IpcError::Service {
            name: name.to_string(),
            reason: format!("{e:?}"),
        })
}
