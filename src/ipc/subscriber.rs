//! Reading side, for loggers, GUIs and tests (not real-time).

use super::{
    create_node, event_service_name, open_data_service, open_event_service, EstimateSample, Fenced,
    IpcDir, IpcError, StatusSample, Topic,
};
use core::time::Duration;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// Counters of a subscriber since its creation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReceiveStats {
    /// Samples received.
    pub received: u64,
    /// `receive` calls that failed inside iceoryx2 (treated as "no sample").
    pub receive_errors: u64,
    /// Wake-ups by the publisher's notification.
    pub notifications: u64,
    /// Waits that failed (e.g. interrupted by a signal; treated as a timeout).
    pub wait_errors: u64,
}

/// Subscriber of one [`Topic`] with a listener for blocking waits.
///
/// Opening creates the services if the daemon is not running yet (with the same settings
/// the daemon asks for), so a reader may start before the publisher. It sees only samples
/// published after it connected (history 0) and queues up to [`Topic::SUBSCRIBER_BUFFER`];
/// while the queue is full, new samples miss it (visible as cycle gaps, and counted by the
/// publisher).
pub struct SampleSubscriber<T: Topic> {
    subscriber: Subscriber<Fenced, T, ()>,
    listener: Listener<Fenced>,
    stats: ReceiveStats,
    _node: Node<Fenced>,
}

/// Subscriber of per-cycle estimates.
pub type EstimateSubscriber = SampleSubscriber<EstimateSample>;

/// Subscriber of 10 Hz status.
pub type StatusSubscriber = SampleSubscriber<StatusSample>;

impl<T: Topic> SampleSubscriber<T> {
    /// Opens (or creates) the publish-subscribe service `service` and its event service
    /// ([`event_service_name`]) and creates the subscriber and listener.
    pub fn new(dir: &IpcDir, service: &str) -> Result<Self, IpcError> {
        let node = create_node(dir, "rtobd-reader")?;
        let data = open_data_service::<T>(&node, service)?;
        let event_name = event_service_name(service);
        let event = open_event_service(&node, &event_name)?;
        let subscriber = data
            .subscriber_builder()
            .buffer_size(T::SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| IpcError::Port {
                name: service.to_string(),
                reason: format!("subscriber: {e:?}"),
            })?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| IpcError::Port {
                name: event_name.clone(),
                reason: format!("listener: {e:?}"),
            })?;
        Ok(Self {
            subscriber,
            listener,
            stats: ReceiveStats::default(),
            _node: node,
        })
    }

    /// The oldest queued sample, or `None` when nothing is queued. Never blocks.
    pub fn receive(&mut self) -> Option<T> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                self.stats.received += 1;
                Some(*sample.payload())
            }
            Ok(None) => None,
            Err(_) => {
                self.stats.receive_errors += 1;
                None
            }
        }
    }

    /// Drains the queue and returns the newest sample, or `None` when nothing was queued.
    pub fn receive_latest(&mut self) -> Option<T> {
        let mut latest = None;
        while let Some(s) = self.receive() {
            latest = Some(s);
        }
        latest
    }

    /// Blocks until the publisher signals a new sample or `timeout` passes. Returns at once
    /// if samples are already queued. Returns whether samples are queued now.
    ///
    /// A signal (e.g. Ctrl-C) ends the wait early; the caller checks its own stop flag.
    pub fn wait(&mut self, timeout: Duration) -> bool {
        if self.has_samples() {
            return true;
        }
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(n) => self.stats.notifications += n,
            Err(_) => self.stats.wait_errors += 1,
        }
        self.has_samples()
    }

    fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(false)
    }

    /// Counters since creation.
    pub fn stats(&self) -> ReceiveStats {
        self.stats
    }
}
