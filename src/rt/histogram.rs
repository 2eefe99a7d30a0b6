//! Fixed-size latency histogram (pure, real-time safe: no allocation after creation).
//!
//! 1 us buckets up to 2 ms, 100 us buckets up to 100 ms, one overflow bucket. Percentiles
//! are reported at the upper edge of their bucket, so they never understate.

const FINE_US: u64 = 2_000;
const COARSE_STEP_US: u64 = 100;
const COARSE_END_US: u64 = 100_000;
const BUCKETS: usize = FINE_US as usize + ((COARSE_END_US - FINE_US) / COARSE_STEP_US) as usize + 1;

/// Counts of durations.
#[derive(Clone)]
pub struct Histogram {
    counts: Box<[u32; BUCKETS]>,
    total: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: Box::new([0; BUCKETS]),
            total: 0,
            max_ns: 0,
        }
    }
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Histogram {{ total: {}, max_ns: {} }}",
            self.total, self.max_ns
        )
    }
}

fn bucket(ns: u64) -> usize {
    let us = ns / 1000;
    if us < FINE_US {
        us as usize
    } else if us < COARSE_END_US {
        FINE_US as usize + ((us - FINE_US) / COARSE_STEP_US) as usize
    } else {
        BUCKETS - 1
    }
}

/// Upper edge of a bucket, ns.
fn upper_ns(b: usize) -> u64 {
    let b = b as u64;
    if b < FINE_US {
        (b + 1) * 1000
    } else {
        (FINE_US + (b - FINE_US + 1) * COARSE_STEP_US) * 1000
    }
}

impl Histogram {
    /// Record one duration. Real-time safe.
    pub fn record(&mut self, ns: u64) {
        self.counts[bucket(ns)] = self.counts[bucket(ns)].saturating_add(1);
        self.total += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    pub fn count(&self) -> u64 {
        self.total
    }

    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The p-quantile (0..=1) at its bucket's upper edge, ns; 0 when empty. The overflow
    /// bucket reports the maximum seen. Real-time safe (one pass over the buckets).
    pub fn percentile_ns(&self, p: f64) -> u64 {
        if self.total == 0 {
            return 0;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return if b == BUCKETS - 1 {
                    self.max_ns
                } else {
                    upper_ns(b).min(self.max_ns.max(1))
                };
            }
        }
        self.max_ns
    }

    /// The non-empty buckets in order: (lower edge ns, upper edge ns, count). The overflow
    /// bucket's upper edge is the maximum seen. For reports and plots, not the cycle.
    pub fn buckets(&self) -> impl Iterator<Item = (u64, u64, u64)> + '_ {
        self.counts
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(b, &c)| {
                let lower = if b == 0 { 0 } else { upper_ns(b - 1) };
                let upper = if b == BUCKETS - 1 {
                    self.max_ns.max(lower)
                } else {
                    upper_ns(b)
                };
                (lower, upper, u64::from(c))
            })
    }

    pub fn reset(&mut self) {
        self.counts.fill(0);
        self.total = 0;
        self.max_ns = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_list_the_counts_with_their_edges() {
        let mut h = Histogram::default();
        h.record(50_500);
        h.record(50_900);
        h.record(2_150_000);
        h.record(250_000_000);
        let b: Vec<_> = h.buckets().collect();
        assert_eq!(
            b,
            [
                (50_000, 51_000, 2),
                (2_100_000, 2_200_000, 1),
                (100_000_000, 250_000_000, 1)
            ]
        );
    }

    #[test]
    fn percentiles_at_bucket_edges() {
        let mut h = Histogram::default();
        assert_eq!(h.percentile_ns(0.5), 0);
        // 90 samples at 50.5 us, 9 at 800 us, 1 at 5 ms.
        for _ in 0..90 {
            h.record(50_500);
        }
        for _ in 0..9 {
            h.record(800_000);
        }
        h.record(5_000_000);
        assert_eq!(h.percentile_ns(0.5), 51_000);
        assert_eq!(h.percentile_ns(0.9), 51_000);
        assert_eq!(h.percentile_ns(0.95), 801_000);
        // 5 ms falls in the coarse bucket [5.0, 5.1) ms; capped at the max seen.
        assert_eq!(h.percentile_ns(1.0), 5_000_000);
        assert_eq!(h.max_ns(), 5_000_000);
        h.record(u64::MAX / 2);
        assert_eq!(
            h.percentile_ns(1.0),
            u64::MAX / 2,
            "overflow reports the max"
        );
        h.reset();
        assert_eq!(h.count(), 0);
    }
}
