//! Publishing side, used by the daemon's real-time thread.

use super::{
    create_node, event_service_name, open_data_service, open_event_service, DataService,
    EstimateSample, Fenced, IpcDir, IpcError, StatusSample, Topic,
};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;

/// Why one `publish` call did not reach its readers (also counted in [`PublishStats`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PublishFailure {
    /// No free sample slot in shared memory (should not happen: the data segment is sized
    /// for every reader holding its full buffer).
    Loan,
    /// Delivery failed (internal iceoryx2 failure or a corrupted connection).
    Send,
    /// The sample was delivered but the wake-up notification failed; readers that poll or
    /// wake for a later sample still get it.
    Notify,
}

/// Counters of a publisher since its creation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublishStats {
    /// `publish` calls.
    pub published: u64,
    /// Sum over calls of the number of subscribers that received the sample.
    pub deliveries: u64,
    /// Calls that failed to loan a sample (the sample reached no reader).
    pub loan_failures: u64,
    /// Calls that failed to send the loaned sample (it reached no reader, or only some).
    pub send_failures: u64,
    /// Calls whose wake-up notification failed.
    pub notify_failures: u64,
    /// Sum over calls of the connected readers the sample did not reach: their buffer was
    /// full (a reader that stalled or stopped). Only that reader loses the sample. A
    /// reader connecting or leaving at the very instant of a call can add one miss that
    /// it did not lose (its registration and its connection change in two steps); the
    /// reader's own cycle counter is exact.
    pub reader_misses: u64,
    /// Readers (subscribers) connected at the latest call.
    pub readers: u32,
}

impl PublishStats {
    /// Samples that reached no reader because publishing failed.
    pub fn lost(&self) -> u64 {
        self.loan_failures + self.send_failures
    }
}

/// Publisher of one [`Topic`]: a publish-subscribe port plus the notifier that wakes
/// blocked readers. Everything (node, services, ports, shared memory) is set up by
/// [`new`](Self::new); publishing then only writes into pre-allocated shared memory.
///
/// Not `Send` (iceoryx2 ports are single-threaded): create it on the
/// thread that publishes.
pub struct SamplePublisher<T: Topic> {
    // Ports before the node: fields drop in order, and ports must go before their node.
    publisher: Publisher<Fenced, T, ()>,
    notifier: Notifier<Fenced>,
    data: DataService<T>,
    stats: PublishStats,
    node: Node<Fenced>,
}

/// Publisher of per-cycle estimates.
pub type EstimatePublisher = SamplePublisher<EstimateSample>;

/// Publisher of 10 Hz status.
pub type StatusPublisher = SamplePublisher<StatusSample>;

impl<T: Topic> SamplePublisher<T> {
    /// Creates the node, opens or creates the publish-subscribe service `service` and its
    /// event service ([`event_service_name`]) with the topic's settings and creates the
    /// ports.
    ///
    /// Not real-time: allocates, creates shared memory and files. Fails if the services
    /// exist with other settings or another payload layout, or already have a publisher.
    pub fn new(dir: &IpcDir, service: &str) -> Result<Self, IpcError> {
        let node = create_node(dir, "rtobd")?;
        let data = open_data_service::<T>(&node, service)?;
        let event_name = event_service_name(service);
        let event = open_event_service(&node, &event_name)?;
        let publisher = data
            .publisher_builder()
            .max_loaned_samples(1)
            // A full reader buffer skips that reader: never retry, never block.
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| IpcError::Port {
                name: service.to_string(),
                reason: format!("publisher: {e:?}"),
            })?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::Port {
                name: event_name.clone(),
                reason: format!("notifier: {e:?}"),
            })?;
        Ok(Self {
            publisher,
            notifier,
            data,
            stats: PublishStats::default(),
            node,
        })
    }

    /// **Real-time safe.** Copies `sample` into a loaned shared-memory slot, delivers it to
    /// every subscriber and, if anyone received it, notifies the event service.
    ///
    /// Never blocks: a reader whose buffer is full misses this sample (counted in
    /// [`PublishStats::reader_misses`]), a dead reader is skipped. Returns the number of
    /// subscribers reached; a failure is counted in [`stats`](Self::stats) and returned,
    /// never panics. Callers in the real-time loop may ignore the result.
    ///
    /// What it costs, from iceoryx2 0.10's implementation (pinned by tests):
    /// - one small heap allocation, freed before it returns (iceoryx2 keeps each loaned
    ///   sample's bookkeeping in an `Rc`); a thread-caching malloc serves it without
    ///   system calls;
    /// - one non-blocking datagram `sendto` per connected listener (the wake-up), only
    ///   when at least one subscriber received the sample;
    /// - after a reader connects or disconnects, the next call maps or unmaps that
    ///   reader's connection (iceoryx2 updates connections lazily inside `send`): a
    ///   one-off latency spike, not a blocking wait.
    pub fn publish(&mut self, sample: &T) -> Result<usize, PublishFailure> {
        self.stats.published += 1;
        let readers_before = self.data.dynamic_config().number_of_subscribers();
        let slot = match self.publisher.loan_uninit() {
            Ok(slot) => slot,
            Err(_) => {
                self.stats.loan_failures += 1;
                return Err(PublishFailure::Loan);
            }
        };
        let reached = match slot.write_payload(*sample).send() {
            Ok(n) => n,
            Err(_) => {
                self.stats.send_failures += 1;
                return Err(PublishFailure::Send);
            }
        };
        self.stats.deliveries += reached as u64;
        // The service's reader count is a read of shared memory. A reader that connected
        // since the last call is reached from this call on (`send` updates connections
        // first), so a difference is a reader that could not take the sample. A reader
        // that leaves during the call is counted only if it is still registered after it
        // (the smaller count), so leaving rarely counts as a miss; see PublishStats.
        let readers = self
            .data
            .dynamic_config()
            .number_of_subscribers()
            .min(readers_before);
        self.stats.readers = readers.min(u32::MAX as usize) as u32;
        self.stats.reader_misses += readers.saturating_sub(reached) as u64;
        if reached > 0 && self.notifier.notify().is_err() {
            self.stats.notify_failures += 1;
            return Err(PublishFailure::Notify);
        }
        Ok(reached)
    }

    /// Not real-time (scans iceoryx2's node registry, removes files): removes the
    /// resources of processes that died without closing their ports, so a killed reader
    /// stops counting as a reader that misses every sample. Returns how many dead nodes
    /// were removed: iceoryx2 scans every node on the machine, so this counts dead nodes
    /// of any process and service, not only this topic's readers.
    pub fn remove_dead_readers(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }

    /// **Real-time safe** (a read of shared memory). Readers registered with the service
    /// now; a reader that registered is reached by the next [`publish`](Self::publish),
    /// which is what a test publisher waits for before its first sample.
    pub fn readers(&self) -> usize {
        self.data.dynamic_config().number_of_subscribers()
    }

    /// **Real-time safe.** Counters since creation.
    pub fn stats(&self) -> PublishStats {
        self.stats
    }
}
