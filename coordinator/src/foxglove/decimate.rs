//! Decimation to the viewer's rate: run time is cut into slots of 1/hz, and the first message
//! of each stream (robot and leaf) in a new slot passes. In run time, not wall time, so a
//! lockstep recording holds the same ticks however fast the run went.

use std::collections::HashMap;

/// Which messages pass, per stream.
#[derive(Debug, Clone)]
pub struct Decimator {
    hz: f64,
    last: HashMap<(String, u8), i64>,
}

impl Decimator {
    /// Passes at most `hz` messages per run-time second per stream (`hz` ≤ 0 or not finite:
    /// every message).
    pub fn new(hz: f64) -> Decimator {
        Decimator {
            hz,
            last: HashMap::new(),
        }
    }

    /// The slot of run time `t`.
    pub fn slot(&self, t: f64) -> i64 {
        if self.hz.is_finite() && self.hz > 0.0 {
            (t * self.hz).floor() as i64
        } else {
            i64::MAX
        }
    }

    /// Whether the message of `robot`'s stream `leaf` at run time `t` passes.
    pub fn pass(&mut self, robot: &str, leaf: u8, t: f64) -> bool {
        if !(self.hz.is_finite() && self.hz > 0.0) {
            return true;
        }
        let slot = self.slot(t);
        match self.last.get_mut(&(robot.to_string(), leaf)) {
            Some(last) if *last >= slot => false,
            Some(last) => {
                *last = slot;
                true
            }
            None => {
                self.last.insert((robot.to_string(), leaf), slot);
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_message_per_slot_per_stream_passes() {
        let mut d = Decimator::new(30.0);
        let dt = 0.001;
        let passed: Vec<u64> = (0..1000)
            .filter(|k| d.pass("a", 0, *k as f64 * dt))
            .collect();
        assert_eq!(passed.len(), 30, "{passed:?}");
        assert_eq!(passed[0], 0);
        assert_eq!(passed[1], 34, "the first tick of slot 1 (t ≥ 1/30 s)");
        assert!(d.pass("b", 0, 0.5), "another robot has its own slots");
        assert!(d.pass("a", 1, 0.5), "another leaf too");
        assert!(!d.pass("a", 0, 0.5), "an earlier slot does not pass again");
        let mut all = Decimator::new(0.0);
        assert!(all.pass("a", 0, 0.0) && all.pass("a", 0, 0.0));
    }
}
