//! One-way latency across the bridge: from the origin's send (the header's stamp) to this
//! bridge's republish, per incoming topic (and per robot for commands and requests). On one
//! machine both ends read the same monotonic clock; across machines the clocks must be
//! synchronized (PTP) for these numbers to mean anything (docs/DEPLOY.md).

use tandem_bus::TopicId;
use tandem_runfiles::HopReport;

/// Histogram resolution: 1 us buckets up to 20 ms, the rest in the last one.
const BUCKETS: usize = 20_000;

/// The latencies of one stream of samples.
#[derive(Clone, Debug)]
pub struct Hops {
    /// The stream: a topic, and for per-robot topics the robot's name.
    pub label: String,
    /// Which samples: the topic and, for per-robot topics, the robot index.
    pub topic: TopicId,
    /// The robot of a per-robot topic's samples.
    pub robot: Option<u32>,
    counts: Vec<u32>,
    n: u64,
    max_ns: u64,
}

impl Hops {
    /// An empty histogram of a stream (allocated once, at the bridge's start).
    pub fn new(label: impl Into<String>, topic: TopicId, robot: Option<u32>) -> Self {
        Self {
            label: label.into(),
            topic,
            robot,
            counts: vec![0; BUCKETS],
            n: 0,
            max_ns: 0,
        }
    }

    /// Counts a sample sent at `sent_ns` and republished at `now_ns`. No allocation.
    pub fn record(&mut self, sent_ns: u64, now_ns: u64) {
        let d = now_ns.saturating_sub(sent_ns);
        let us = usize::try_from(d / 1_000).unwrap_or(usize::MAX);
        self.counts[us.min(BUCKETS - 1)] += 1;
        self.n += 1;
        self.max_ns = self.max_ns.max(d);
    }

    /// The latency below which a fraction `q` of the samples were (us; a bucket's upper
    /// edge), 0 without samples.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let rank = ((q * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (us, c) in self.counts.iter().enumerate() {
            seen += u64::from(*c);
            if seen >= rank {
                return (us + 1) as f64;
            }
        }
        BUCKETS as f64
    }

    /// The report of this stream.
    pub fn report(&self) -> HopReport {
        HopReport {
            stream: self.label.clone(),
            samples: self.n,
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            max_us: self.max_ns as f64 / 1e3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_bucket_edges_of_the_recorded_latencies() {
        let mut h = Hops::new("command.right", TopicId::Command, Some(1));
        assert_eq!(h.quantile_us(0.5), 0.0);
        // 98 samples at 40.5 us, one at 120 us, one at 30 ms (past the last bucket).
        for _ in 0..98 {
            h.record(1_000, 41_500);
        }
        h.record(0, 120_000);
        h.record(0, 30_000_000);
        let r = h.report();
        assert_eq!(r.samples, 100);
        assert_eq!(r.p50_us, 41.0);
        assert_eq!(r.p99_us, 121.0);
        assert_eq!(r.max_us, 30_000.0);
        // A stamp after the clock (never on one machine) counts as zero.
        h.record(10, 5);
        assert_eq!(h.report().samples, 101);
    }
}
