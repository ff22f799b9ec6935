//! What the fleet's status queryable answers: the run's phase, progress, robots and its
//! latest events (what `ppc status`, `ppc top` and `ppc events` read).

use std::sync::{Arc, Mutex};

use protocol::EventMsg;
use serde::{Deserialize, Serialize};

use crate::summary::RobotStats;

/// How many of the run's events the status keeps (the latest).
pub const EVENTS_KEPT: usize = 256;

/// The status answer (JSON).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Status {
    /// The fleet's name.
    pub fleet: String,
    /// `waiting`, `running` or `done`.
    pub phase: String,
    /// The run (0 before it starts).
    pub run_id: u64,
    /// The slowest robot's share of the run, 0 to 1.
    pub progress: f64,
    /// The slowest robot's time (s).
    pub t: f64,
    /// The run's tick (s).
    #[serde(default)]
    pub dt: f64,
    /// The run's duration (s).
    #[serde(default)]
    pub duration: f64,
    /// Every robot's statistics so far.
    pub robots: Vec<RobotStats>,
    /// The run's latest [`EVENTS_KEPT`] events, oldest first: those the coordinator
    /// published and those the nodes did.
    #[serde(default)]
    pub events: Vec<EventMsg>,
    /// Events of the run no longer in `events`.
    #[serde(default)]
    pub events_dropped: u64,
}

/// The status, shared between the run and the queryable's callback.
#[derive(Debug, Clone)]
pub struct StatusBoard(Arc<Mutex<Status>>);

impl StatusBoard {
    /// A board saying `fleet` is waiting.
    pub fn waiting(fleet: &str) -> StatusBoard {
        StatusBoard(Arc::new(Mutex::new(Status {
            fleet: fleet.to_string(),
            phase: "waiting".into(),
            ..Status::default()
        })))
    }

    fn with<R>(&self, f: impl FnOnce(&mut Status) -> R) -> R {
        f(&mut self.0.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// The run's tick and duration.
    pub fn timing(&self, dt: f64, duration: f64) {
        self.with(|s| {
            s.dt = dt;
            s.duration = duration;
        })
    }

    /// Run `run_id` has started (or been attached to).
    pub fn running(&self, run_id: u64) {
        self.with(|s| {
            s.phase = "running".into();
            s.run_id = run_id;
        })
    }

    /// Events of the run, published or received: kept, the latest [`EVENTS_KEPT`].
    pub fn events(&self, evs: &[EventMsg]) {
        self.with(|s| {
            s.events.extend_from_slice(evs);
            let over = s.events.len().saturating_sub(EVENTS_KEPT);
            s.events.drain(..over);
            s.events_dropped += over as u64;
        })
    }

    /// The phase now.
    pub fn phase(&self) -> String {
        self.with(|s| s.phase.clone())
    }

    /// The run and the slowest robot's time now.
    pub fn run_and_t(&self) -> (u64, f64) {
        self.with(|s| (s.run_id, s.t))
    }

    /// The run's progress: `pct` percent, at time `t`, with these robots.
    pub fn progress(&self, pct: i64, t: f64, robots: Vec<RobotStats>) {
        self.with(|s| {
            s.progress = pct as f64 / 100.0;
            s.t = t;
            s.robots = robots;
        })
    }

    /// The run is over.
    pub fn done(&self) {
        self.with(|s| s.phase = "done".into())
    }

    /// The answer to a status query, as JSON.
    pub fn answer(&self) -> Vec<u8> {
        self.with(|s| serde_json::to_vec(&*s).unwrap_or_default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answer(b: &StatusBoard) -> serde_json::Value {
        serde_json::from_slice(&b.answer()).expect("status JSON")
    }

    #[test]
    fn a_new_board_says_waiting_with_no_run() {
        let a = answer(&StatusBoard::waiting("demo"));
        assert_eq!(a["fleet"], "demo");
        assert_eq!(a["phase"], "waiting");
        assert_eq!(a["run_id"], 0);
        assert_eq!(a["progress"], 0.0);
        assert_eq!(a["robots"].as_array().map(Vec::len), Some(0));
    }

    #[test]
    fn the_answer_follows_the_run_through_its_phases() {
        let b = StatusBoard::waiting("demo");
        b.running(42);
        let a = answer(&b);
        assert_eq!(
            (a["phase"].as_str(), a["run_id"].as_u64()),
            (Some("running"), Some(42))
        );
        b.progress(37, 1.5, Vec::new());
        let a = answer(&b);
        assert_eq!(a["progress"], 0.37);
        assert_eq!(a["t"], 1.5);
        b.done();
        let a = answer(&b);
        assert_eq!(a["phase"], "done");
        assert_eq!(a["run_id"], 42, "the run id stays once done");
    }

    #[test]
    fn the_status_keeps_the_latest_events_and_counts_the_others() {
        let b = StatusBoard::waiting("demo");
        let ev = |i: usize| EventMsg {
            kind: "saturation".into(),
            robot: Some("a".into()),
            axis: None,
            severity: protocol::Severity::Info,
            t_start: i as f64,
            t_end: None,
            value: None,
            message: format!("e{i}"),
        };
        let evs: Vec<EventMsg> = (0..EVENTS_KEPT + 5).map(ev).collect();
        b.events(&evs[..3]);
        b.events(&evs[3..]);
        let s: Status = serde_json::from_slice(&b.answer()).expect("status reads back");
        assert_eq!(s.events.len(), EVENTS_KEPT);
        assert_eq!(s.events_dropped, 5);
        assert_eq!(s.events[0].message, "e5", "the oldest went first");
        assert_eq!(s.events.last().map(|e| e.message.as_str()), Some("e260"));
    }
}
