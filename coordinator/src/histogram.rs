//! A fixed-resolution latency histogram: constant memory however long the run (its buckets
//! are allocated whole when it is made, up to [`RANGE_NS`]), mergeable across robots,
//! percentiles within 0.8 % (128 sub-buckets per power of two, HDR-style).

use crate::summary::Percentiles;

/// Sub-buckets per power of two.
const SUB: u64 = 128;

/// Durations are resolved up to 2⁴⁰ ns (about 18 minutes); a longer one counts in the last
/// bucket (its percentiles read as 2⁴⁰ ns), and the maximum stays exact.
pub const RANGE_NS: u64 = 1 << 40;

/// Buckets for durations below [`RANGE_NS`].
const BUCKETS: usize = bucket(RANGE_NS - 1) + 1;

/// Durations in ns, counted in log-linear buckets.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyHistogram {
    counts: Vec<u32>,
    count: u64,
    max: u64,
}

impl Default for LatencyHistogram {
    /// An empty histogram with all its buckets (17 KiB, zeroed pages: resident only once
    /// counted in), so that recording never allocates.
    fn default() -> Self {
        Self {
            counts: vec![0; BUCKETS],
            count: 0,
            max: 0,
        }
    }
}

const fn bucket(v: u64) -> usize {
    if v < SUB {
        return v as usize;
    }
    let e = 63 - v.leading_zeros() as u64; // ≥ 7
    let m = v >> (e - 7); // SUB..2·SUB
    ((e - 6) * SUB + (m - SUB)) as usize
}

/// The middle of bucket `i`'s value range.
fn value(i: usize) -> u64 {
    let i = i as u64;
    if i < SUB {
        return i;
    }
    let e = i / SUB + 6;
    let m = i % SUB + SUB;
    (m << (e - 7)) + ((1u64 << (e - 7)) >> 1)
}

impl LatencyHistogram {
    /// Counts one duration (ns).
    pub fn record(&mut self, ns: u64) {
        let b = bucket(ns.min(RANGE_NS - 1));
        self.counts[b] = self.counts[b].saturating_add(1);
        self.count += 1;
        self.max = self.max.max(ns);
    }

    /// Adds every count of `other`.
    pub fn merge(&mut self, other: &LatencyHistogram) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a = a.saturating_add(*b);
        }
        self.count += other.count;
        self.max = self.max.max(other.max);
    }

    /// Samples counted.
    pub fn len(&self) -> u64 {
        self.count
    }

    /// Whether nothing was counted.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Nearest-rank percentiles (bucket midpoints; the maximum is exact), `None` when empty.
    pub fn percentiles(&self) -> Option<Percentiles> {
        if self.count == 0 {
            return None;
        }
        let at = |p: f64| {
            let rank = ((self.count - 1) as f64 * p).round() as u64;
            let mut seen = 0u64;
            for (i, c) in self.counts.iter().enumerate() {
                seen += *c as u64;
                if seen > rank {
                    return (value(i).min(self.max)) as f64 / 1e3;
                }
            }
            self.max as f64 / 1e3
        };
        Some(Percentiles {
            count: self.count as usize,
            p50_us: at(0.5),
            p99_us: at(0.99),
            p999_us: at(0.999),
            max_us: self.max as f64 / 1e3,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Every percentile is within 0.8 % of the exact nearest-rank one.
        #[test]
        fn percentiles_match_exact_ones_within_resolution(v in proptest::collection::vec(1u64..50_000_000, 1..2000)) {
            let mut h = LatencyHistogram::default();
            for x in &v { h.record(*x); }
            let exact = Percentiles::of(&v).unwrap();
            let got = h.percentiles().unwrap();
            for (a, b) in [(got.p50_us, exact.p50_us), (got.p99_us, exact.p99_us), (got.p999_us, exact.p999_us)] {
                prop_assert!((a - b).abs() <= 0.008 * b + 1e-3, "{a} vs {b}");
            }
            prop_assert_eq!(got.max_us, exact.max_us);
            prop_assert_eq!(got.count, v.len());
        }
    }

    /// A duration beyond the range counts in the last bucket and allocates nothing; the
    /// maximum stays exact.
    #[test]
    fn a_duration_beyond_the_range_is_counted_in_the_last_bucket() {
        let mut h = LatencyHistogram::default();
        let buckets = h.counts.as_ptr();
        h.record(1_000);
        h.record(u64::MAX);
        assert_eq!(h.counts.len(), BUCKETS);
        assert_eq!(
            h.counts.as_ptr(),
            buckets,
            "recording reallocated the buckets"
        );
        assert_eq!(h.counts[BUCKETS - 1], 1);
        let p = h.percentiles().expect("two counted");
        assert_eq!(p.max_us, u64::MAX as f64 / 1e3);
        let top = value(BUCKETS - 1) as f64 / 1e3;
        assert!(
            p.p999_us <= top && p.p999_us > 0.99 * RANGE_NS as f64 / 1e3,
            "{p:?}"
        );
    }

    #[test]
    fn merge_is_the_union() {
        let (mut a, mut b, mut all) = Default::default();
        for x in [100u64, 2_000, 300_000] {
            LatencyHistogram::record(&mut a, x);
            LatencyHistogram::record(&mut all, x);
        }
        for x in [5u64, 9_000_000] {
            LatencyHistogram::record(&mut b, x);
            LatencyHistogram::record(&mut all, x);
        }
        let mut m: LatencyHistogram = a;
        m.merge(&b);
        assert_eq!(m, all);
    }
}
