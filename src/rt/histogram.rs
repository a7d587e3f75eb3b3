//! A preallocated fixed-bin latency histogram (cyclictest's `-h`): 1 µs bins from 0 up to
//! [`HISTOGRAM_SPAN_US`], an overflow count above, and the exact maximum.
//!
//! Recording is O(1), allocates nothing and takes no lock (the bins are allocated once in
//! [`LatencyHistogram::new`]). Percentiles are nearest-rank over the bins and reported as the
//! bin's lower edge in whole microseconds, exactly as a cyclictest histogram reads, so the two
//! can be compared like for like (scripts/bench-latency). Units: recorded in ns, reported in µs.

use serde::Serialize;

/// Wake-up latency percentiles of a real-time session [µs].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct LatencySummary {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

/// Width of the histogram [µs]: 1 µs bins up to 20 ms. Later samples land in the overflow
/// count; the maximum is kept exactly either way.
pub const HISTOGRAM_SPAN_US: usize = 20_000;

const NS_PER_US: u64 = 1_000;

/// Latency histogram with 1 µs bins.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Box<[u64]>,
    overflow: u64,
    count: u64,
    sum_ns: u128,
    max_ns: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// An empty histogram (the one allocation it ever makes).
    #[must_use]
    pub fn new() -> Self {
        Self {
            bins: vec![0u64; HISTOGRAM_SPAN_US].into_boxed_slice(),
            overflow: 0,
            count: 0,
            sum_ns: 0,
            max_ns: 0,
        }
    }

    /// Record one sample [ns].
    pub fn record(&mut self, ns: u64) {
        let bin = (ns / NS_PER_US) as usize;
        match self.bins.get_mut(bin) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
        self.count += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
    }

    /// Number of samples.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Samples above the histogram span.
    #[must_use]
    pub fn overflow(&self) -> u64 {
        self.overflow
    }

    /// Largest sample [ns].
    #[must_use]
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// Mean [µs] (0 when empty).
    #[must_use]
    pub fn mean_us(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.count as f64 / NS_PER_US as f64
        }
    }

    /// Samples strictly above `ns` (counted on bin edges: a sample in the bin of `ns` counts
    /// as not above it).
    #[must_use]
    pub fn count_above_ns(&self, ns: u64) -> u64 {
        let first = (ns / NS_PER_US) as usize + 1;
        let in_bins: u64 = self.bins.iter().skip(first).sum();
        in_bins + self.overflow
    }

    /// Nearest-rank percentile `q` in [0, 1] [µs]: the lower edge of the bin that holds the
    /// sample of rank ⌈q·n⌉, or the exact maximum when that sample overflowed the bins.
    #[must_use]
    pub fn percentile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (us, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return us as f64;
            }
        }
        self.max_ns as f64 / NS_PER_US as f64
    }

    /// p50 / p99 / p99.9 / max.
    #[must_use]
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            p50_us: self.percentile_us(0.50),
            p99_us: self.percentile_us(0.99),
            p999_us: self.percentile_us(0.999),
            max_us: self.max_ns as f64 / NS_PER_US as f64,
        }
    }

    /// The non-empty bins as (µs, count), then the overflow count (for JSON summaries).
    #[must_use]
    pub fn nonzero_bins(&self) -> Vec<(u32, u64)> {
        self.bins
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(us, &n)| (us as u32, n))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank_over_microsecond_bins() {
        let mut h = LatencyHistogram::new();
        // 1..=100 µs, plus 0.4 µs offsets that the 1 µs bins floor away.
        for us in 1..=100u64 {
            h.record(us * 1_000 + 400);
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.percentile_us(0.50), 50.0);
        assert_eq!(h.percentile_us(0.99), 99.0);
        assert_eq!(h.percentile_us(1.0), 100.0);
        assert_eq!(h.summary().max_us, 100.4);
    }

    #[test]
    fn overflowing_samples_are_counted_and_report_the_exact_maximum() {
        let mut h = LatencyHistogram::new();
        for _ in 0..9 {
            h.record(5_000);
        }
        h.record(123_456_789);
        assert_eq!(h.overflow(), 1);
        assert_eq!(h.percentile_us(0.5), 5.0);
        assert!((h.percentile_us(1.0) - 123_456.789).abs() < 1e-6);
    }

    #[test]
    fn count_above_counts_later_bins_and_overflow() {
        let mut h = LatencyHistogram::new();
        for ns in [500, 10_000, 10_999, 11_000, 30_000_000] {
            h.record(ns);
        }
        assert_eq!(h.count_above_ns(10_000), 2);
        assert_eq!(h.count_above_ns(0), 4);
    }

    #[test]
    fn an_empty_histogram_reports_zeroes() {
        let h = LatencyHistogram::new();
        assert_eq!(h.summary(), LatencySummary::default());
        assert_eq!(h.mean_us(), 0.0);
    }
}
