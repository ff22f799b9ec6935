//! The end of this controller's part of a run: once every hosted robot answered the last
//! tick, the telemetry queue is flushed and the count of what the node published goes to the
//! coordinator's recording check (`protocol::published`).

use std::collections::BTreeSet;
use std::sync::{Arc, Mutex, RwLock, RwLockReadGuard};
use std::time::{Duration, Instant};

use anyhow::Context;
use controller::state_window::RunStart;
use node_runtime::paced::PacedPuts;
use node_runtime::ZenohCodec;
use protocol::{Mode, PublishedMsg, PutCounts, WireMessage};
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

/// What the robots' callbacks share about the run: the put counts, the telemetry's paced
/// thread, and which robots are done with the run.
pub struct RunEnd {
    node: String,
    robots: Vec<String>,
    pub counts: Arc<PutCounts>,
    report: Publisher<'static>,
    run: Mutex<RunProgress>,
    /// The Start of the run started last, as this node saw it (the robots' state windows).
    start: Mutex<Option<RunStart>>,
    /// The telemetry's thread: flushed before the report, which counts its puts.
    pub paced: PacedPuts,
    /// The run stopped last (`ppc stop`). An answer holds this shared while it publishes
    /// ([`RunEnd::gate`]); a stop takes it exclusively, so every answer begun before the stop
    /// is counted in the report and none begun after it publishes.
    stopped: RwLock<Option<u64>>,
}

/// Held while an answer is published: the run stopped last, as it was when it was taken.
pub struct Gate<'a>(RwLockReadGuard<'a, Option<u64>>);

impl Gate<'_> {
    /// Whether a state of `run_id` may be answered: not once that run was stopped.
    pub fn admits(&self, run_id: u64) -> bool {
        *self.0 != Some(run_id)
    }
}

/// The run started last and the robots done with it.
#[derive(Default)]
struct RunProgress {
    /// (run id, ticks).
    run: Option<(u64, u64)>,
    done: BTreeSet<String>,
}

impl RunEnd {
    /// Declares node `node`'s report publisher and starts the telemetry thread, for the runs
    /// of `robots`.
    pub async fn declare(
        session: &zenoh::Session,
        keys: &protocol::FleetKeys,
        node: String,
        robots: Vec<String>,
        counts: Arc<PutCounts>,
    ) -> anyhow::Result<RunEnd> {
        let key = keys.published(&node);
        let report = session
            .declare_publisher(key.clone())
            .encoding(PublishedMsg::encoding())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
        let paced = PacedPuts::start_puts("telemetry").context("starting the telemetry thread")?;
        Ok(RunEnd {
            node,
            robots,
            counts,
            report,
            run: Mutex::default(),
            start: Mutex::default(),
            paced,
            stopped: RwLock::default(),
        })
    }

    /// A run starts (`ticks` states: seq 0..=ticks; tick 0 at `t0_unix_ns` in realtime).
    pub fn start(&self, run_id: u64, mode: Mode, t0_unix_ns: u64, ticks: u64) {
        let mut s = self.start.lock().unwrap_or_else(|e| e.into_inner());
        if s.is_none_or(|s| s.run_id != run_id) {
            *s = Some(RunStart {
                run_id,
                mode,
                t0_unix_ns,
                seen: Instant::now(),
            });
        }
        drop(s);
        let mut g = self.run.lock().unwrap_or_else(|e| e.into_inner());
        if g.run.map(|r| r.0) != Some(run_id) {
            *g = RunProgress {
                run: Some((run_id, ticks)),
                done: Default::default(),
            };
        }
    }

    /// The Start of the run started last, if this node saw one.
    pub fn run_start(&self) -> Option<RunStart> {
        *self.start.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Before answering a state of run `run_id`: count that run.
    pub fn counting(&self, run_id: u64) {
        self.counts.begin_run(run_id);
    }

    /// `robot` answered tick `seq` of `run_id` (command and telemetry published).
    pub fn answered(&self, robot: &str, run_id: u64, seq: u64) {
        let mut g = self.run.lock().unwrap_or_else(|e| e.into_inner());
        let Some((run, ticks)) = g.run else { return };
        if run != run_id || seq < ticks || !g.done.insert(robot.to_string()) {
            return;
        }
        if g.done.len() == self.robots.len() {
            self.report(run_id);
        }
    }

    /// Taken by a robot's callback for as long as it answers and publishes ([`Gate`]).
    pub fn gate(&self) -> Gate<'_> {
        Gate(self.stopped.read().unwrap_or_else(|e| e.into_inner()))
    }

    /// Run `run_id` was stopped before its end (`ppc stop`): once the answers being published
    /// are out (none starts after this), the count is published, once, unless every robot
    /// already finished it.
    pub fn stopped(&self, run_id: u64) {
        *self.stopped.write().unwrap_or_else(|e| e.into_inner()) = Some(run_id);
        let mut g = self.run.lock().unwrap_or_else(|e| e.into_inner());
        if g.run.map(|r| r.0) != Some(run_id) || g.done.len() == self.robots.len() {
            return;
        }
        g.done = self.robots.iter().cloned().collect();
        drop(g);
        self.report(run_id);
    }

    /// Every robot is done with `run_id`: flush the telemetry, publish the count.
    fn report(&self, run_id: u64) {
        if !self.paced.flush(Duration::from_secs(2)) {
            tracing::warn!("the telemetry queue did not drain: the published count is partial");
        }
        let msg = self.counts.report(&self.node, run_id, self.robots.clone());
        if let Err(e) = self.report.put(msg.encode()).wait() {
            tracing::warn!("publishing the count of published messages: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    /// A session of its own: no scouting, no listener, nothing to reach.
    async fn lone_session() -> zenoh::Session {
        let mut c = zenoh::Config::default();
        for (k, v) in [
            ("scouting/multicast/enabled", "false"),
            ("listen/endpoints", "[]"),
            ("connect/endpoints", "[]"),
        ] {
            c.insert_json5(k, v).expect("config");
        }
        zenoh::open(c).await.expect("session")
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_stop_waits_for_the_answer_being_published_and_none_starts_after_it() {
        let session = lone_session().await;
        let keys = protocol::FleetKeys::new("gate").expect("keys");
        let robots = vec!["arm-0".to_string()];
        let counts = Arc::new(PutCounts::default());
        let end = RunEnd::declare(&session, &keys, "ctl".into(), robots, counts)
            .await
            .expect("declare");
        let end = Arc::new(end);
        end.start(7, Mode::Lockstep, 0, 100);
        let gate = end.gate();
        assert!(gate.admits(7), "a running run is answered");
        let (done_tx, done_rx) = mpsc::channel();
        let stopper = {
            let end = end.clone();
            std::thread::spawn(move || {
                end.stopped(7);
                let _ = done_tx.send(());
            })
        };
        // the answer in flight holds the gate: the stop cannot count yet
        assert!(
            done_rx.recv_timeout(Duration::from_millis(300)).is_err(),
            "the stop counted while an answer was being published"
        );
        drop(gate);
        done_rx
            .recv_timeout(Duration::from_secs(10))
            .expect("the stop goes on once the answer is out");
        stopper.join().expect("stopper");
        let gate = end.gate();
        assert!(!gate.admits(7), "no answer of the stopped run starts");
        assert!(gate.admits(8), "the next run is answered");
    }
}
