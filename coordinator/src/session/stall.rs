//! Stall detection: a run ends in error when no robot makes progress for too long.

use std::time::{Duration, Instant};

/// When a robot's state last advanced.
#[derive(Debug)]
pub struct StallDetector {
    timeout_s: f64,
    last_progress: Instant,
}

impl StallDetector {
    /// A detector that fires after `timeout_s` without progress, counted from `now`.
    pub fn new(timeout_s: f64, now: Instant) -> StallDetector {
        StallDetector {
            timeout_s,
            last_progress: now,
        }
    }

    /// A robot of the run made progress at `now`.
    pub fn progressed(&mut self, now: Instant) {
        self.last_progress = now;
    }

    /// Whether the run has stalled at `now`.
    pub fn stalled(&self, now: Instant) -> bool {
        now.saturating_duration_since(self.last_progress)
            .as_secs_f64()
            > self.timeout_s
    }

    /// The timeout (s).
    pub fn timeout_s(&self) -> f64 {
        self.timeout_s
    }
}

/// Why the run stalled: the robots not finished (`(robot, last tick)`, at most ten named)
/// and, when the monitor's queue dropped messages, that it may have missed the last ticks.
pub fn stall_message(timeout_s: f64, behind: &[(String, Option<u64>)], lost: u64) -> String {
    let named: Vec<String> = behind
        .iter()
        .take(10)
        .map(|(robot, seq)| {
            let at = seq.map(|s| s.to_string()).unwrap_or_else(|| "none".into());
            format!("{robot} (at tick {at})")
        })
        .collect();
    let more = match behind.len() - named.len() {
        0 => String::new(),
        n => format!(" and {n} more"),
    };
    let lost = match lost {
        0 => String::new(),
        n => format!(
            "; the coordinator's monitor queue dropped {n} message(s), so it may have \
             missed the last ticks (the recorder has a queue of its own: see its counts)"
        ),
    };
    format!(
        "no progress for {timeout_s:.0} s; robots not finished: {}{more}{lost}",
        named.join(", ")
    )
}

/// A check due every `period`.
#[derive(Debug)]
pub struct Every {
    period: Duration,
    last: Instant,
}

impl Every {
    /// Due first `period` after `now`.
    pub fn new(period: Duration, now: Instant) -> Every {
        Every { period, last: now }
    }

    /// Whether the check is due at `now` (it then counts from `now`).
    pub fn due(&mut self, now: Instant) -> bool {
        if now.saturating_duration_since(self.last) > self.period {
            self.last = now;
            return true;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_stalls_only_after_the_timeout_without_progress() {
        let t0 = Instant::now();
        let mut d = StallDetector::new(30.0, t0);
        assert!(!d.stalled(t0 + Duration::from_secs(30)));
        assert!(d.stalled(t0 + Duration::from_millis(30_001)));
        d.progressed(t0 + Duration::from_secs(20));
        assert!(!d.stalled(t0 + Duration::from_secs(45)));
        assert!(d.stalled(t0 + Duration::from_secs(51)));
    }

    #[test]
    fn the_stall_message_names_ten_robots_and_the_monitors_losses() {
        let behind: Vec<(String, Option<u64>)> = (0..12)
            .map(|i| (format!("arm-{i}"), (i > 0).then_some(i * 10)))
            .collect();
        let m = stall_message(30.0, &behind, 0);
        assert!(m.starts_with("no progress for 30 s; robots not finished: arm-0 (at tick none), arm-1 (at tick 10),"), "{m}");
        assert!(m.contains("arm-9 (at tick 90) and 2 more"), "{m}");
        assert!(!m.contains("arm-10"), "{m}");
        assert!(!m.contains("dropped"), "{m}");
        let m = stall_message(5.0, &behind[..1], 3);
        assert!(m.ends_with("arm-0 (at tick none); the coordinator's monitor queue dropped 3 message(s), so it may have missed the last ticks (the recorder has a queue of its own: see its counts)"), "{m}");
    }

    #[test]
    fn every_is_due_once_per_period() {
        let t0 = Instant::now();
        let mut e = Every::new(Duration::from_millis(100), t0);
        assert!(!e.due(t0 + Duration::from_millis(100)));
        assert!(e.due(t0 + Duration::from_millis(101)));
        assert!(!e.due(t0 + Duration::from_millis(150)));
        assert!(e.due(t0 + Duration::from_millis(202)));
    }
}
