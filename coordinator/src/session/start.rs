//! Step 4, attaching or starting: once the nodes are alive, attach to a run already in
//! progress (a restarted coordinator) or start one; the recording starts either way.

use std::time::{Duration, Instant};

use node_runtime::node::unix_now_ns;
use protocol::{FleetKeys, Mode, RunMsg, WireMessage};
use zenoh::pubsub::Subscriber;

use super::alive::wait_alive;
use super::events::{infeasible_flags, publish_events};
use super::recording::{recorder_options, recorder_subscribers, start_recorder, NodeReports};
use super::serve::Served;
use super::traffic::TrafficFeed;
use super::{RunError, RunSession};
use crate::batch::Traffic;
use crate::record::Recorder;

/// How long to listen for a run in progress before starting one.
pub const ATTACH_PROBE: Duration = Duration::from_millis(700);

/// How far ahead a realtime run's first tick is put, so every node hears `Start` in time.
pub const REALTIME_LEAD_NS: u64 = 300_000_000;

/// A run under way: what it is and what records it.
pub struct Started {
    /// The run.
    pub run_id: u64,
    /// Whether it was already in progress.
    pub attached: bool,
    /// The recorder (with `out`).
    pub recorder: Option<Recorder>,
    /// The recorder's subscribers (dropped before it finishes).
    pub rec_subs: Vec<Subscriber<()>>,
    /// The nodes' counts of what they published.
    pub reports: NodeReports,
}

/// The `Start` of run `run_id` at `now_ns`: a realtime run's first tick
/// [`REALTIME_LEAD_NS`] ahead, a lockstep run's at once.
pub fn start_msg(run_id: u64, mode: Mode, ticks: u64, now_ns: u64) -> RunMsg {
    let lead = if mode == Mode::Realtime {
        REALTIME_LEAD_NS
    } else {
        0
    };
    RunMsg::Start {
        run_id,
        mode,
        t0_unix_ns: now_ns + lead,
        ticks,
    }
}

/// Listens (up to [`ATTACH_PROBE`]) for a state of a run in progress: its run id.
async fn probe_running(
    feed: &mut TrafficFeed,
    keys: &FleetKeys,
    ticks: u64,
) -> Result<Option<u64>, RunError> {
    let probe_until = Instant::now() + ATTACH_PROBE;
    while Instant::now() < probe_until {
        match tokio::time::timeout(Duration::from_millis(100), feed.rx.recv()).await {
            Ok(Some((_, items))) => {
                let running = items.into_iter().find_map(|t| match t.decoded(keys) {
                    Ok(Some(Traffic::State(s))) if s.seq < ticks => Some(s.run_id),
                    _ => None,
                });
                if running.is_some() {
                    return Ok(running);
                }
            }
            Ok(None) => return Err(RunError::Failed("robot subscription closed".into())),
            Err(_) => {}
        }
    }
    Ok(None)
}

impl RunSession {
    /// Waits for the nodes, then attaches or starts; `None` when shut down while waiting.
    pub async fn attach_or_start(
        &self,
        served: &Served,
        feed: &mut TrafficFeed,
    ) -> Result<Option<Started>, RunError> {
        let (fleet, keys) = (&self.fleet, &self.fleet.keys);
        let timeout = self.opts.alive_timeout;
        if !wait_alive(&served.session, fleet, &self.shutdown, timeout).await? {
            return Ok(None);
        }
        // a run in progress? (a restarted coordinator attaches instead of restarting it)
        let ticks = fleet.manifest.run.ticks();
        let attach_to = probe_running(feed, keys, ticks).await?;
        let attached = attach_to.is_some();
        let run_id = attach_to.unwrap_or_else(unix_now_ns);

        // record everything of the fleet from here on (the receive path only copies bytes)
        let (recorder, rec_subs) = self.start_recording(served, run_id).await?;
        let reports = NodeReports::subscribe(&served.session, keys).await?;
        publish_events(served, &infeasible_flags(&self.feas), &self.lines).await;
        if attached {
            self.print_line(&format!("attached to run {run_id} already in progress"));
        } else {
            self.start(served, run_id).await?;
        }
        served.status.running(run_id);
        Ok(Some(Started {
            run_id,
            attached,
            recorder,
            rec_subs,
            reports,
        }))
    }

    /// The recorder and its subscribers, with `out`.
    async fn start_recording(
        &self,
        served: &Served,
        run_id: u64,
    ) -> Result<(Option<Recorder>, Vec<Subscriber<()>>), RunError> {
        let Some(dir) = &self.opts.out else {
            return Ok((None, Vec::new()));
        };
        let opts = recorder_options(&self.opts, &self.fleet, &self.feas, run_id)?;
        let recorder = start_recorder(dir, &self.fleet, opts)?;
        let subs = recorder_subscribers(
            &served.session,
            &self.fleet.keys,
            crate::acl::TapScope::of(&self.fleet),
            &recorder,
        )
        .await?;
        Ok((Some(recorder), subs))
    }

    /// Starts run `run_id` on the nodes.
    async fn start(&self, served: &Served, run_id: u64) -> Result<(), RunError> {
        let run = &self.fleet.manifest.run;
        let ticks = run.ticks();
        served
            .run_pub
            .put(start_msg(run_id, run.mode, ticks, unix_now_ns()).encode())
            .await
            .map_err(|e| RunError::Zenoh {
                what: "publishing the run start",
                message: e.to_string(),
            })?;
        self.print_line(&format!(
            "run {run_id} started: {} ticks of {} s, {:?}",
            ticks, run.dt, run.mode
        ));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_realtime_start_leads_by_300_ms_a_lockstep_one_not() {
        let at = |mode| match start_msg(7, mode, 100, 1_000) {
            RunMsg::Start {
                run_id,
                t0_unix_ns,
                ticks,
                ..
            } => (run_id, t0_unix_ns, ticks),
            other => panic!("not a start: {other:?}"),
        };
        assert_eq!(at(Mode::Realtime), (7, 300_001_000, 100));
        assert_eq!(at(Mode::Lockstep), (7, 1_000, 100));
    }
}
