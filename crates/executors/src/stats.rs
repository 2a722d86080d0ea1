//! Latency samples and their percentiles.

use std::time::Duration;

/// Durations in microseconds, kept to report percentiles. Stores at most `MAX` samples (128 KB;
/// five minutes of 10 ms blocks), sampling uniformly once full, so that a live run's memory
/// is flat after its first minutes.
#[derive(Debug, Clone, Default)]
pub struct Latencies {
    samples: Vec<u32>,
    seen: u64,
}

impl Latencies {
    const MAX: usize = 1 << 15;

    pub fn record(&mut self, d: Duration) {
        let us = d.as_micros().min(u128::from(u32::MAX)) as u32;
        self.seen += 1;
        if self.samples.len() < Self::MAX {
            self.samples.push(us);
        } else {
            // Deterministic reservoir-like thinning: replace a slot chosen from the count.
            let slot = (self.seen.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 44) as usize % Self::MAX;
            self.samples[slot] = us;
        }
    }

    pub fn count(&self) -> u64 {
        self.seen
    }

    /// The `q`-quantile (0..=1) in microseconds, or `None` without samples.
    pub fn quantile(&self, q: f64) -> Option<u32> {
        if self.samples.is_empty() {
            return None;
        }
        let mut sorted = self.samples.clone();
        sorted.sort_unstable();
        let rank = ((q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64).round()) as usize;
        Some(sorted[rank])
    }

    pub fn merge(&mut self, other: &Latencies) {
        for &s in &other.samples {
            self.record(Duration::from_micros(u64::from(s)));
        }
    }
}

/// What one node did during a run.
#[derive(Debug, Clone, Default)]
pub struct NodeStats {
    pub id: String,
    pub kind: String,
    /// Time spent in the node per activation.
    pub processing: Latencies,
}

/// Elements lost on an edge with the `DropOldest` policy.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeDrops {
    pub edge: String,
    pub batches: u64,
    pub items: u64,
}

/// The result of one run of a graph.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    pub nodes: Vec<NodeStats>,
    /// From a source emitting an element to a sink having handled what it led to.
    pub end_to_end: Latencies,
    pub drops: Vec<EdgeDrops>,
    /// Seconds of input media processed (from the sources).
    pub media_seconds: f64,
    pub wall: Duration,
    /// True when the run was stopped early (Ctrl-C); sinks were still flushed.
    pub interrupted: bool,
}

impl RunReport {
    /// A human-readable summary: p50/p99 per node and end to end, and drops.
    pub fn summary(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let fmt = |l: &Latencies| match (l.quantile(0.5), l.quantile(0.99)) {
            (Some(a), Some(b)) => format!("p50 {a} µs  p99 {b} µs  (n={})", l.count()),
            _ => "no samples".to_string(),
        };
        let _ = writeln!(s, "latency end-to-end: {}", fmt(&self.end_to_end));
        for n in &self.nodes {
            let _ = writeln!(s, "  node {:<16} {:<14} {}", n.id, n.kind, fmt(&n.processing));
        }
        if self.drops.is_empty() {
            let _ = writeln!(s, "drops: none");
        }
        for d in &self.drops {
            let _ = writeln!(s, "drops on {}: {} batches ({} elements)", d.edge, d.batches, d.items);
        }
        let rt = if self.wall.as_secs_f64() > 0.0 { self.media_seconds / self.wall.as_secs_f64() } else { 0.0 };
        let _ = write!(
            s,
            "processed {:.2} s of input in {:.3} s ({:.0}× real time)",
            self.media_seconds,
            self.wall.as_secs_f64(),
            rt
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles() {
        let mut l = Latencies::default();
        assert_eq!(l.quantile(0.5), None);
        for us in 1..=100 {
            l.record(Duration::from_micros(us));
        }
        assert_eq!(l.quantile(0.5), Some(51));
        assert_eq!(l.quantile(0.99), Some(99));
        assert_eq!(l.count(), 100);
    }
}
