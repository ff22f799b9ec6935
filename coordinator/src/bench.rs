//! `fleet-bench`'s figures of a process: CPU time, peak memory, threads, and its resident
//! set sampled once a second (for the growth after the first minute).

use node_runtime::node::ProcessUsage;

/// One process's usage over a benchmark run.
#[derive(Debug, Default, Clone, serde::Serialize)]
pub struct Usage {
    /// Final CPU time (s).
    pub cpu_s: f64,
    /// Peak resident set (KiB).
    pub peak_rss_kib: u64,
    /// Most threads seen at once.
    pub threads: usize,
    /// The resident set (KiB), once a second.
    pub rss_samples_kib: Vec<u64>,
}

impl Usage {
    /// A sample taken now: the resident set kept, CPU time and peak updated.
    pub fn sample(&mut self, u: &ProcessUsage) {
        self.rss_samples_kib.push(u.rss_kib);
        self.last(u);
    }

    /// The final CPU time and peak.
    pub fn last(&mut self, u: &ProcessUsage) {
        self.cpu_s = u.cpu_s;
        self.peak_rss_kib = u.peak_rss_kib;
    }

    /// `threads` counted now.
    pub fn threads_seen(&mut self, threads: usize) {
        self.threads = self.threads.max(threads);
    }

    /// Resident set growth from 60 s (or the first sample) to the end, as a fraction.
    pub fn growth_after_first_minute(&self) -> Option<f64> {
        let from = *self
            .rss_samples_kib
            .get(60)
            .or(self.rss_samples_kib.first())?;
        let to = *self.rss_samples_kib.last()?;
        Some((to as f64 - from as f64) / from.max(1) as f64)
    }

    /// The resident set (MiB) at the start of each minute and at the end: the shape of any
    /// growth (steady, or one step from a burst).
    pub fn rss_mib_each_minute(&self) -> Vec<f64> {
        let s = &self.rss_samples_kib;
        let mut v: Vec<f64> = s.iter().step_by(60).map(|k| *k as f64 / 1024.0).collect();
        if s.len() % 60 != 1 {
            v.extend(s.last().map(|k| *k as f64 / 1024.0));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn usage(samples: Vec<u64>) -> Usage {
        Usage {
            rss_samples_kib: samples,
            ..Usage::default()
        }
    }

    #[test]
    fn growth_counts_from_the_first_minute_or_the_first_sample() {
        assert_eq!(usage(Vec::new()).growth_after_first_minute(), None);
        assert_eq!(usage(vec![100, 150]).growth_after_first_minute(), Some(0.5));
        let mut s = vec![10; 60];
        s.extend([200, 250, 300]);
        assert_eq!(
            usage(s).growth_after_first_minute(),
            Some(0.5),
            "from sample 60"
        );
    }

    #[test]
    fn the_resident_set_each_minute_ends_with_the_last_sample() {
        assert_eq!(usage(vec![1024]).rss_mib_each_minute(), vec![1.0]);
        assert_eq!(
            usage(vec![1024, 2048]).rss_mib_each_minute(),
            vec![1.0, 2.0]
        );
        let s: Vec<u64> = (0..61).map(|i| 1024 * (1 + i / 60)).collect();
        assert_eq!(
            usage(s).rss_mib_each_minute(),
            vec![1.0, 2.0],
            "the last is minute 1's"
        );
    }

    #[test]
    fn samples_keep_the_most_threads_and_the_last_cpu_time() {
        let mut u = Usage::default();
        let p = |cpu_s, rss_kib| ProcessUsage {
            cpu_s,
            peak_rss_kib: 9,
            rss_kib,
        };
        u.sample(&p(1.0, 5));
        u.sample(&p(2.0, 6));
        u.threads_seen(4);
        u.threads_seen(3);
        assert_eq!((u.cpu_s, u.peak_rss_kib, u.threads), (2.0, 9, 4));
        assert_eq!(u.rss_samples_kib, vec![5, 6]);
    }
}
