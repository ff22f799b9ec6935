//! Step 5, pumping: the watch loop. Every [`MONITOR_PACE`] it drains the robot traffic into
//! the trackers, takes the nodes' events, checks for stale robots and stalls, publishes the
//! monitors' events, answers the status and redraws the live view, until every robot
//! reached its last tick, the run is interrupted, or a stop was requested (`ppc stop`).
//! This run's messages and the events go on to the Foxglove view's queue
//! ([`crate::foxglove::VizInput`], never waited on).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use node_runtime::node::{unix_now_ns, Shutdown};
use node_runtime::ZenohCodec;
use protocol::{EventMsg, RejectCounter};
use tokio::sync::mpsc::error::TryRecvError;

use super::ending::EndCondition;
use super::events::{is_tracked_node_event, publish_events};
use super::serve::Served;
use super::stall::{stall_message, Every, StallDetector};
use super::traffic::{NodeEvents, TrafficFeed, TrafficItem};
use super::RunError;
use crate::batch::Traffic;
use crate::fleet::Fleet;
use crate::foxglove::{VizInput, VizItem};
use crate::live_view::{LiveView, Progress};
use crate::summary::RobotTracker;

/// How often the watch loop drains the robot traffic: the coordinator is off the loop's
/// path, so it wakes once per pace rather than once per message (each wake-up on a small
/// machine delays the loop's own), and the per-iteration checks run once per burst.
pub const MONITOR_PACE: Duration = Duration::from_millis(5);

/// Most channel items taken in one burst.
const MAX_BURST: usize = 1 << 16;

/// How often the trackers look for robots gone quiet.
const STALE_CHECK: Duration = Duration::from_millis(100);

/// How often the status answer is brought up to date (`ppc top` refreshes from it).
const STATUS_PACE: Duration = Duration::from_millis(250);

/// The watch loop's state.
pub struct Watch<'a> {
    fleet: &'a Fleet,
    run_id: u64,
    ticks: u64,
    /// Every robot's tracker, by id.
    pub trackers: BTreeMap<String, RobotTracker>,
    /// Payloads that did not decode.
    pub rejects: RejectCounter,
    stall: StallDetector,
    end: EndCondition,
    stale_check: Every,
    status: Every,
    print: Every,
    view: LiveView,
    /// The Foxglove view's queue, and what this turn hands it.
    viz: Option<VizInput>,
    viz_batch: Vec<Traffic>,
    viz_events: Vec<EventMsg>,
}

/// How the watch loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PumpEnd {
    /// Every robot reached its last tick.
    Finished,
    /// A stop was requested over Zenoh (`ppc stop`): the run ends as if its duration were
    /// over.
    Stopped,
    /// Shut down by a signal.
    Interrupted,
}

impl<'a> Watch<'a> {
    /// The watch of run `run_id` of `fleet`, stalling after `stall_timeout_s`, drawing `view`.
    pub fn new(fleet: &'a Fleet, run_id: u64, stall_timeout_s: f64, view: LiveView) -> Watch<'a> {
        let now = Instant::now();
        Watch {
            fleet,
            run_id,
            ticks: fleet.manifest.run.ticks(),
            trackers: fleet
                .robots
                .iter()
                .filter_map(|c| RobotTracker::new(c).map(|t| (c.id.clone(), t)))
                .collect(),
            rejects: RejectCounter::default(),
            stall: StallDetector::new(stall_timeout_s, now),
            end: EndCondition::default(),
            stale_check: Every::new(STALE_CHECK, now),
            status: Every::new(STATUS_PACE, now),
            print: Every::new(view.period(), now),
            view,
            viz: None,
            viz_batch: Vec::new(),
            viz_events: Vec::new(),
        }
    }

    /// This watch, handing this run's messages and the events to the Foxglove view's queue
    /// (never waiting on it) when `viz` is set.
    pub fn with_viz(mut self, viz: Option<VizInput>) -> Watch<'a> {
        self.viz = viz;
        self
    }

    /// Lets go of the view's queue (the view ends once it is released).
    pub fn take_viz(&mut self) {
        self.viz = None;
    }

    /// Hands `evs` to the view.
    pub fn offer_events(&self, evs: &[EventMsg]) {
        if let (Some(v), false) = (&self.viz, evs.is_empty()) {
            v.offer(VizItem::Events(evs.to_vec()));
        }
    }

    /// Hands what this turn took to the view.
    fn hand_to_viz(&mut self) {
        let Some(v) = &self.viz else {
            return;
        };
        if !self.viz_batch.is_empty() {
            v.offer(VizItem::Traffic(std::mem::take(&mut self.viz_batch)));
        }
        if !self.viz_events.is_empty() {
            v.offer(VizItem::Events(std::mem::take(&mut self.viz_events)));
        }
    }

    /// Whether every robot's last state arrived and its command (or a second has passed).
    pub fn done(&mut self, now: Instant) -> bool {
        let ticks = self.ticks;
        let states = self
            .trackers
            .values()
            .all(|t| t.stats.last_seq.is_some_and(|s| s >= ticks));
        let cmds = self
            .trackers
            .values()
            .all(|t| t.stats.last_cmd_seq.is_some_and(|s| s >= ticks));
        self.end.done(now, states, cmds)
    }

    /// Feeds one message received at `received_ns` to its robot's tracker (this run's only):
    /// the monitors' events.
    pub fn on_traffic(&mut self, received_ns: u64, sample: Traffic) -> Vec<EventMsg> {
        let msg = match sample.decoded(&self.fleet.keys) {
            Ok(Some(m)) => m,
            Ok(None) => return Vec::new(),
            Err((key, e)) => {
                self.rejects.record(&key, &e);
                return Vec::new();
            }
        };
        let run_id = self.run_id;
        let evs = match &msg {
            Traffic::State(s) if s.run_id == run_id => match self.trackers.get_mut(&s.robot) {
                Some(tr) => {
                    self.stall.progressed(Instant::now());
                    tr.on_state(s, received_ns)
                }
                None => return Vec::new(),
            },
            Traffic::Cmd(c) if c.run_id == run_id => match self.trackers.get_mut(&c.robot) {
                Some(tr) => tr.on_cmd(c),
                None => return Vec::new(),
            },
            Traffic::Telemetry(t) if t.run_id == run_id => match self.trackers.get_mut(&t.robot) {
                Some(tr) => {
                    tr.on_telemetry(t);
                    Vec::new()
                }
                None => return Vec::new(),
            },
            _ => return Vec::new(),
        };
        if self.viz.is_some() {
            self.viz_batch.push(msg);
        }
        evs
    }

    /// Feeds a burst of channel items: the monitors' events.
    pub fn on_burst(&mut self, burst: Vec<TrafficItem>) -> Vec<EventMsg> {
        let mut evs = Vec::new();
        for (received_ns, items) in burst {
            for sample in items {
                evs.extend(self.on_traffic(received_ns, sample));
            }
        }
        evs
    }

    /// The watch is over: the status and the view drawn one last time at the final
    /// progress; the view stays on screen, later lines print below it.
    pub fn close_view(&mut self, served: &Served) {
        let p = self.progress();
        self.update_status(served, p);
        if self.view.tty() {
            self.view.draw(p, &self.fleet.manifest.run, &self.trackers);
        }
        self.view.close();
    }

    /// Takes the events the nodes published (printed above the live view): those the
    /// trackers take.
    fn on_node_events(&mut self, sub: &NodeEvents) -> Vec<EventMsg> {
        let mut taken = Vec::new();
        while let Ok(Some(sample)) = sub.try_recv() {
            let bytes = sample.payload().to_bytes();
            match EventMsg::decode(sample.encoding(), &bytes) {
                Ok(e) => {
                    let tracked = e.robot.as_deref().and_then(|r| self.trackers.get_mut(r));
                    if let (true, Some(tr)) = (is_tracked_node_event(&e), tracked) {
                        tr.on_node_event(&e);
                        self.view.node_event(&e);
                        taken.push(e.clone());
                    }
                    if self.viz.is_some() {
                        self.viz_events.push(e);
                    }
                }
                Err(err) => self.rejects.record(&self.fleet.keys.events(), &err),
            }
        }
        taken
    }

    /// Every [`STALE_CHECK`]: the events of robots gone quiet.
    fn check_stale(&mut self, now: Instant) -> Vec<EventMsg> {
        if !self.stale_check.due(now) {
            return Vec::new();
        }
        let now_ns = unix_now_ns();
        self.trackers
            .values_mut()
            .filter_map(|t| t.check_stale(now_ns))
            .collect()
    }

    /// An error naming the robots not finished when no robot progressed for the stall
    /// timeout (`lost`: messages the monitor's queue dropped).
    pub fn check_stall(&self, now: Instant, lost: u64) -> Result<(), RunError> {
        if !self.stall.stalled(now) {
            return Ok(());
        }
        let ticks = self.ticks;
        let behind: Vec<(String, Option<u64>)> = self
            .trackers
            .values()
            .filter(|t| t.stats.last_seq.is_none_or(|s| s < ticks))
            .map(|t| (t.stats.robot.clone(), t.stats.last_seq))
            .collect();
        Err(RunError::Failed(stall_message(
            self.stall.timeout_s(),
            &behind,
            lost,
        )))
    }

    /// The fleet's progress now.
    pub fn progress(&self) -> Progress {
        let seqs = self.trackers.values().map(|t| t.stats.last_seq);
        Progress::of(seqs, self.ticks, self.fleet.manifest.run.dt)
    }

    /// When due: updates the status answer (every [`STATUS_PACE`]) and redraws the live
    /// view (every period of the view).
    fn show(&mut self, served: &Served, now: Instant) {
        let p = self.progress();
        if self.status.due(now) {
            self.update_status(served, p);
        }
        if self.print.due(now) {
            self.view.draw(p, &self.fleet.manifest.run, &self.trackers);
        }
    }

    /// The status answer: the progress and every robot's figures so far.
    fn update_status(&self, served: &Served, p: Progress) {
        let robots = self
            .trackers
            .values()
            .map(|t| {
                let mut st = t.stats.clone();
                st.saturation_share = t.saturation_now();
                st
            })
            .collect();
        served.status.progress(p.pct, p.t, robots);
    }

    /// One turn of the loop after the pace: traffic, node events, stale robots, the events
    /// published, stalls, the status and the view.
    async fn turn(&mut self, served: &Served, feed: &mut TrafficFeed) -> Result<(), RunError> {
        let burst = drain(feed)?;
        let mut evs = self.on_burst(burst);
        let from_nodes = self.on_node_events(&feed.node_events);
        served.status.events(&from_nodes);
        evs.extend(self.check_stale(Instant::now()));
        if self.viz.is_some() {
            self.viz_events.extend(evs.iter().cloned());
        }
        self.hand_to_viz();
        if !evs.is_empty() {
            publish_events(served, &evs, self.view.sink()).await;
        }
        self.check_stall(Instant::now(), feed.lost())?;
        self.show(served, Instant::now());
        Ok(())
    }

    /// Watches until every robot reached its last tick, a stop is requested or `shutdown`
    /// triggers.
    pub async fn pump(
        &mut self,
        served: &Served,
        feed: &mut TrafficFeed,
        shutdown: &Shutdown,
    ) -> Result<PumpEnd, RunError> {
        loop {
            if shutdown.is_triggered() {
                return Ok(PumpEnd::Interrupted);
            }
            if served.stop.requested() {
                return Ok(PumpEnd::Stopped);
            }
            if self.done(Instant::now()) {
                return Ok(PumpEnd::Finished);
            }
            tokio::time::sleep(MONITOR_PACE).await;
            self.turn(served, feed).await?;
        }
    }
}

/// What queued in the traffic channel (at most [`MAX_BURST`] items).
fn drain(feed: &mut TrafficFeed) -> Result<Vec<TrafficItem>, RunError> {
    let mut burst = Vec::new();
    while burst.len() < MAX_BURST {
        match feed.rx.try_recv() {
            Ok(item) => burst.push(item),
            Err(TryRecvError::Empty) => break,
            Err(TryRecvError::Disconnected) => {
                return Err(RunError::Failed("robot subscription closed".into()))
            }
        }
    }
    Ok(burst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::StateMsg;

    fn state(fleet: &Fleet, robot: usize, run_id: u64, seq: u64) -> Traffic {
        let c = &fleet.robots[robot];
        let n = c.dof();
        Traffic::State(StateMsg {
            robot: c.id.clone(),
            run_id,
            seq,
            t: seq as f64 * c.run.dt,
            x: vec![0.0; n],
            v: vec![0.0; n],
            d: vec![0.0; n],
            u_applied: vec![0.0; n],
            deadline_misses: 0,
            clamps: 0,
            rtt_ns: 100_000,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        })
    }

    fn demo() -> Fleet {
        Fleet::default_fleet().expect("demo fleet")
    }

    #[test]
    fn only_this_runs_states_reach_the_trackers() {
        let fleet = demo();
        let mut w = Watch::new(&fleet, 7, 30.0, LiveView::plain());
        let id = fleet.robots[0].id.clone();
        w.on_traffic(1, state(&fleet, 0, 8, 10));
        assert_eq!(w.trackers[&id].stats.last_seq, None, "another run's state");
        w.on_traffic(1, state(&fleet, 0, 7, 10));
        assert_eq!(w.trackers[&id].stats.last_seq, Some(10));
        assert_eq!(w.progress().pct, 0, "the other robots are at tick 0");
    }

    #[test]
    fn this_runs_messages_and_the_events_go_to_the_view_without_waiting() {
        let fleet = demo();
        let (input, mut rx) = VizInput::channel(1);
        let mut w = Watch::new(&fleet, 7, 30.0, LiveView::plain()).with_viz(Some(input.clone()));
        w.on_traffic(1, state(&fleet, 0, 8, 10));
        w.on_traffic(1, state(&fleet, 0, 7, 11));
        w.hand_to_viz();
        match rx.try_recv() {
            Ok(VizItem::Traffic(items)) => {
                assert_eq!(items.len(), 1, "only this run's state: {items:?}");
                assert!(matches!(&items[0], Traffic::State(s) if s.seq == 11));
            }
            other => panic!("{other:?}"),
        }
        // a full queue drops and counts; the pump goes on
        w.on_traffic(1, state(&fleet, 0, 7, 12));
        w.hand_to_viz();
        w.on_traffic(1, state(&fleet, 0, 7, 13));
        w.hand_to_viz();
        assert_eq!(input.dropped(), 1);
        w.take_viz();
        w.on_traffic(1, state(&fleet, 0, 7, 14));
        assert!(
            w.viz_batch.is_empty(),
            "nothing is kept once the view is gone"
        );
    }

    #[test]
    fn a_stall_names_the_robots_not_finished() {
        let fleet = demo();
        let mut w = Watch::new(&fleet, 7, 1.0, LiveView::plain());
        let ticks = fleet.manifest.run.ticks();
        w.on_traffic(1, state(&fleet, 0, 7, ticks));
        let now = Instant::now();
        assert!(w.check_stall(now, 0).is_ok());
        let err = w
            .check_stall(now + Duration::from_secs(2), 0)
            .expect_err("stalled")
            .to_string();
        assert!(err.starts_with("no progress for 1 s"), "{err}");
        assert!(
            !err.contains(&fleet.robots[0].id),
            "a finished robot is not named: {err}"
        );
        assert!(
            err.contains(&format!("{} (at tick none)", fleet.robots[1].id)),
            "{err}"
        );
    }

    #[test]
    fn the_watch_is_done_a_second_after_the_last_states_without_commands() {
        let fleet = demo();
        let mut w = Watch::new(&fleet, 7, 30.0, LiveView::plain());
        let ticks = fleet.manifest.run.ticks();
        let now = Instant::now();
        assert!(!w.done(now));
        for i in 0..fleet.robots.len() {
            w.on_traffic(1, state(&fleet, i, 7, ticks));
        }
        assert_eq!(w.progress().pct, 100);
        assert!(!w.done(now), "waits for the last commands");
        assert!(w.done(now + Duration::from_millis(1100)));
    }
}
