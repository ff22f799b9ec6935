//! Which ticks were already seen, over a sliding window: a robot's commands are counted once
//! per tick although a lockstep re-send of a state is answered again with the same command,
//! and a realtime link may reorder them.

/// The ticks seen among the `WINDOW` up to the newest one.
#[derive(Debug, Clone, Default)]
pub struct SeqWindow {
    newest: Option<u64>,
    /// Bit i set ⇔ tick `newest − i` was seen.
    seen: u64,
}

impl SeqWindow {
    /// Ticks remembered below the newest one (one bit each).
    pub const WINDOW: u64 = 64;

    /// Marks `seq` seen; `true` if it was not already. A tick older than the window is
    /// counted as new (it cannot be told apart; reordering by 64 ticks is not expected).
    pub fn insert(&mut self, seq: u64) -> bool {
        let Some(newest) = self.newest else {
            self.newest = Some(seq);
            self.seen = 1;
            return true;
        };
        if seq > newest {
            let shift = seq - newest;
            self.seen = if shift >= Self::WINDOW {
                0
            } else {
                self.seen << shift
            } | 1;
            self.newest = Some(seq);
            return true;
        }
        let age = newest - seq;
        if age >= Self::WINDOW {
            return true;
        }
        let bit = 1u64 << age;
        let new = self.seen & bit == 0;
        self.seen |= bit;
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_repeated_tick_is_not_new() {
        let mut w = SeqWindow::default();
        assert!(w.insert(5));
        assert!(!w.insert(5));
        assert!(w.insert(6));
        assert!(!w.insert(6));
        assert!(!w.insert(5));
        assert!(w.insert(3), "an older tick not seen yet is new");
        assert!(!w.insert(3));
        assert!(w.insert(200));
        assert!(!w.insert(200));
        assert!(w.insert(199), "a jump forgets the old window");
    }

    proptest! {
        /// Against a set: within the window, a tick is new exactly when it was not seen.
        #[test]
        fn matches_a_set_within_the_window(seqs in proptest::collection::vec(0u64..300, 1..400)) {
            let mut w = SeqWindow::default();
            let mut set = std::collections::BTreeSet::new();
            let mut newest = 0u64;
            for s in seqs {
                let in_window = set.is_empty() || s + SeqWindow::WINDOW > newest;
                let new = w.insert(s);
                if in_window {
                    prop_assert_eq!(new, !set.contains(&s), "tick {}", s);
                }
                set.insert(s);
                newest = newest.max(s);
            }
        }
    }
}
