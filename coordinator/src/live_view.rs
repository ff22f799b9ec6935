//! The run's live terminal view on stderr: a progress bar and, on a terminal, one line per
//! robot redrawn in place; elsewhere one progress line per percent. Event lines print
//! above it.

use std::collections::BTreeMap;
use std::time::Duration;

use protocol::manifest::RunSettings;
use protocol::{EventMsg, Mode};

use crate::summary::RobotTracker;

/// The fleet's progress: the slowest robot's tick, as a percentage and a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Percent of the run's ticks the slowest robot reached (100 for a run of no ticks).
    pub pct: i64,
    /// The slowest robot's time (s).
    pub t: f64,
}

impl Progress {
    /// The progress of the slowest of `last_seqs` (a robot with no state is at tick 0).
    pub fn of(last_seqs: impl Iterator<Item = Option<u64>>, ticks: u64, dt: f64) -> Progress {
        let min_seq = last_seqs.map(|s| s.unwrap_or(0)).min().unwrap_or(0);
        Progress {
            pct: (min_seq * 100).checked_div(ticks).unwrap_or(100) as i64,
            t: min_seq as f64 * dt,
        }
    }
}

/// `[####......]` of 30 characters for `pct` percent.
pub fn bar(pct: i64) -> String {
    (0..30)
        .map(|i| if i * 100 < pct * 30 { '#' } else { '.' })
        .collect()
}

/// The view's first line: bar, percent, time and mode.
pub fn head(p: Progress, duration: f64, mode: Mode) -> String {
    format!(
        "[{}] {:3}%  t = {:.2}/{duration:.2} s  mode {mode:?}",
        bar(p.pct),
        p.pct,
        p.t
    )
}

/// One robot's line of the terminal view.
fn robot_line(t: &RobotTracker, dt: f64) -> String {
    let st = &t.stats;
    let ev: u64 = st.events.values().sum();
    format!(
        "\x1b[2K  {:<12} t = {:>7.2} s  worst |e|/rho = {:>7.4}  saturated {:>5.1} %  misses {:>6}  events {ev}\n",
        st.robot,
        st.last_seq.unwrap_or(0) as f64 * dt,
        st.worst_ex_ratio.max(st.worst_ev_ratio),
        100.0 * t.saturation_now(),
        st.deadline_misses
    )
}

/// The live view's state: what it drew last.
#[derive(Debug)]
pub struct LiveView {
    tty: bool,
    /// Lines of the last terminal view still on screen below the cursor's line.
    drawn_lines: usize,
    /// The percentage last printed (off a terminal).
    printed_pct: i64,
}

impl LiveView {
    /// A view for a terminal (`tty`) or a log.
    pub fn new(tty: bool) -> LiveView {
        LiveView {
            tty,
            drawn_lines: 0,
            printed_pct: -1,
        }
    }

    /// Whether it draws on a terminal.
    pub fn tty(&self) -> bool {
        self.tty
    }

    /// How often it is drawn.
    pub fn period(&self) -> Duration {
        Duration::from_millis(if self.tty { 250 } else { 2000 })
    }

    /// Something else was printed: the next view is drawn below it, not over it.
    pub fn printed_over(&mut self) {
        self.drawn_lines = 0;
    }

    /// Prints a node's event above the view.
    pub fn node_event(&mut self, e: &EventMsg) {
        self.drawn_lines = 0;
        eprintln!(
            "{}EVENT [{:?}] {}: {}",
            if self.tty { "\x1b[2K" } else { "" },
            e.severity,
            e.robot.as_deref().unwrap_or("-"),
            e.message
        );
    }

    /// What to print for `p` now: the redrawn view on a terminal, else a line when the
    /// percentage changed.
    pub fn render(
        &mut self,
        p: Progress,
        run: &RunSettings,
        trackers: &BTreeMap<String, RobotTracker>,
    ) -> Option<String> {
        let head = head(p, run.duration, run.mode);
        if self.tty {
            let mut view = String::new();
            if self.drawn_lines > 0 {
                view += &format!("\x1b[{}A", self.drawn_lines);
            }
            view += &format!("\r\x1b[2K{head}\n");
            for t in trackers.values() {
                view += &robot_line(t, run.dt);
            }
            self.drawn_lines = 1 + trackers.len();
            Some(view)
        } else if p.pct != self.printed_pct {
            self.printed_pct = p.pct;
            let worst = trackers
                .values()
                .map(|t| t.stats.worst_ex_ratio)
                .fold(0.0, f64::max);
            let misses: u64 = trackers.values().map(|t| t.stats.deadline_misses).sum();
            Some(format!(
                "{head}  worst |e_x|/rho_x = {worst:.3}  deadline misses = {misses}\n"
            ))
        } else {
            None
        }
    }

    /// Draws the view for `p` (see [`LiveView::render`]).
    pub fn draw(
        &mut self,
        p: Progress,
        run: &RunSettings,
        trackers: &BTreeMap<String, RobotTracker>,
    ) {
        if let Some(s) = self.render(p, run, trackers) {
            eprint!("{s}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_is_the_slowest_robots() {
        let p = Progress::of([Some(500), Some(250), Some(1000)].into_iter(), 1000, 0.001);
        assert_eq!(p.pct, 25);
        assert!((p.t - 0.25).abs() < 1e-12);
        let p = Progress::of([Some(900), None].into_iter(), 1000, 0.001);
        assert_eq!(p.pct, 0, "a robot not heard from holds the fleet at 0");
        assert_eq!(Progress::of([Some(3)].into_iter(), 0, 0.01).pct, 100);
    }

    #[test]
    fn the_bar_fills_by_thirtieths() {
        assert_eq!(bar(0), ".".repeat(30));
        assert_eq!(bar(100), "#".repeat(30));
        assert_eq!(bar(50), format!("{}{}", "#".repeat(15), ".".repeat(15)));
        let h = head(Progress { pct: 5, t: 0.5 }, 10.0, Mode::Lockstep);
        assert!(
            h.ends_with("]   5%  t = 0.50/10.00 s  mode Lockstep"),
            "{h}"
        );
    }

    /// The demo fleet's run settings and a fresh tracker per robot.
    fn demo() -> (RunSettings, BTreeMap<String, RobotTracker>) {
        let fleet = crate::fleet::Fleet::default_fleet().expect("demo fleet");
        let trackers = fleet
            .robots
            .iter()
            .filter_map(|c| RobotTracker::new(c).map(|t| (c.id.clone(), t)))
            .collect();
        (fleet.manifest.run.clone(), trackers)
    }

    #[test]
    fn off_a_terminal_a_line_is_printed_once_per_percent() {
        let (run, trackers) = demo();
        let mut v = LiveView::new(false);
        let p = Progress { pct: 10, t: 1.0 };
        let line = v.render(p, &run, &trackers).expect("first line");
        assert!(line.contains("deadline misses = 0"), "{line}");
        assert_eq!(v.render(p, &run, &trackers), None);
        assert!(v
            .render(Progress { pct: 11, t: 1.1 }, &run, &trackers)
            .is_some());
    }

    #[test]
    fn a_terminal_view_moves_up_over_what_it_drew_unless_printed_over() {
        let (run, trackers) = demo();
        let mut v = LiveView::new(true);
        let p = Progress { pct: 10, t: 1.0 };
        let first = v.render(p, &run, &trackers).expect("view");
        assert!(first.starts_with("\r\x1b[2K["), "{first:?}");
        assert_eq!(first.lines().count(), 1 + trackers.len());
        let again = v.render(p, &run, &trackers).expect("view");
        assert!(
            again.starts_with(&format!("\x1b[{}A", 1 + trackers.len())),
            "{again:?}"
        );
        v.printed_over();
        assert!(v
            .render(p, &run, &trackers)
            .expect("view")
            .starts_with('\r'));
    }
}
