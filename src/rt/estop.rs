//! The e-stop line: how a stop request reaches the real-time loop without any queue.
//!
//! A stop must get through whatever else is waiting: a full command channel, a client
//! that floods the control socket, a main thread that is behind. So it is two counters,
//! not a message: the requester increments `requested`, the loop compares it with what it
//! has seen at the start of every cycle, latches the e-stop and publishes the count in
//! `acknowledged`. A request made while the loop is stalled stays pending and latches as
//! soon as the loop runs again; it can never be lost or dropped.

use std::sync::atomic::{AtomicU64, Ordering};

/// Stop requests and the loop's acknowledgements (shared through an `Arc`).
#[derive(Debug, Default)]
pub struct EStopLine {
    requested: AtomicU64,
    acknowledged: AtomicU64,
}

impl EStopLine {
    /// Request a stop; returns the request's number, for [`Self::acknowledged`].
    pub fn request(&self) -> u64 {
        self.requested.fetch_add(1, Ordering::AcqRel) + 1
    }

    /// Whether the loop has latched request `n` (or a later one).
    pub fn acknowledged(&self, n: u64) -> bool {
        self.acknowledged.load(Ordering::Acquire) >= n
    }

    /// The loop's side, once per cycle: true when a request is new since the last call
    /// (the caller latches the stop, then calls [`Self::acknowledge`]). Real-time safe.
    pub fn pending(&self) -> Option<u64> {
        let r = self.requested.load(Ordering::Acquire);
        (r > self.acknowledged.load(Ordering::Acquire)).then_some(r)
    }

    /// The loop latched every request up to `n`.
    pub fn acknowledge(&self, n: u64) {
        self.acknowledged.fetch_max(n, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_stay_pending_until_acknowledged_and_none_is_lost() {
        let line = EStopLine::default();
        assert_eq!(line.pending(), None);
        let a = line.request();
        let b = line.request();
        assert_eq!((a, b), (1, 2));
        assert!(!line.acknowledged(a));
        // The loop sees both at once (one latch), and acknowledges the latest.
        assert_eq!(line.pending(), Some(2));
        line.acknowledge(2);
        assert!(line.acknowledged(a) && line.acknowledged(b));
        assert_eq!(line.pending(), None);
        let c = line.request();
        assert_eq!(line.pending(), Some(c));
        assert!(!line.acknowledged(c));
    }
}
