//! One run of the tick thread: fresh robots for it, the thread under its priority, and the
//! node's count of what it published once the run's last tick is out.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use controller::robot_loop::StreamedSlot;
use node_runtime::node::Shutdown;
use protocol::{Mode, PutCounts, RobotConfig, WireMessage};
use zenoh::pubsub::Publisher;
use zenoh::Wait;

use crate::events::EventSink;
use crate::inbox::{Inbox, Slot};
use crate::publish::Out;
use crate::robot_run::{InPlant, RobotRun};
use crate::ticker::{run_ticks, TickCtx};

/// What every run's tick thread is handed (a clone of it per run).
#[derive(Clone)]
pub struct RunShared {
    /// SCHED_FIFO priority of the tick thread (0: normal scheduling).
    pub tick_priority: i32,
    pub inbox: Arc<Inbox>,
    pub out: Arc<Out>,
    pub events: EventSink,
    pub session: zenoh::Session,
    pub shutdown: Shutdown,
    pub counts: Arc<PutCounts>,
    /// The end-of-run count's publisher.
    pub report_pub: Arc<Publisher<'static>>,
    /// The hosted robots' ids.
    pub ids: Vec<String>,
}

/// A run's tick thread, and the flag that stops it.
pub struct CurrentRun {
    pub id: u64,
    handle: JoinHandle<()>,
    stop: Arc<AtomicBool>,
}

impl CurrentRun {
    /// Starts run `run_id`: fresh robots, the inbox emptied for it, counted from now, and its
    /// tick thread.
    pub fn start(
        sh: &RunShared,
        configs: &[RobotConfig],
        streamed: &HashMap<usize, Arc<StreamedSlot>>,
        run_id: u64,
        mode: Mode,
        t0_unix_ns: u64,
        ticks: u64,
    ) -> anyhow::Result<CurrentRun> {
        let robots = robots_for_run(configs, streamed)?;
        {
            let mut slots = sh.inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
            for s in slots.iter_mut() {
                *s = Slot {
                    run_id,
                    ..Slot::default()
                };
            }
        }
        tracing::info!(run_id, ?mode, ticks, "run start");
        sh.counts.begin_run(run_id);
        let stop = Arc::new(AtomicBool::new(false));
        let (sh, st) = (sh.clone(), stop.clone());
        let handle = std::thread::Builder::new()
            .name("tick".into())
            .spawn(move || {
                raise_tick_priority(sh.tick_priority);
                let cx = TickCtx {
                    run_id,
                    inbox: &sh.inbox,
                    out: &sh.out,
                    events: &sh.events,
                    session: &sh.session,
                    shutdown: &sh.shutdown,
                    stop: &st,
                };
                run_ticks(&cx, mode, t0_unix_ns, ticks, robots);
                report_published(&sh.out, &sh.counts, &sh.report_pub, run_id, sh.ids);
            })
            .context("spawning the tick thread")?;
        Ok(CurrentRun {
            id: run_id,
            handle,
            stop,
        })
    }

    /// Whether its tick thread is still running.
    pub fn in_progress(&self) -> bool {
        !self.handle.is_finished()
    }

    /// Asks its tick thread to stop.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// Stops it (waking a tick thread waiting on `inbox`) and waits for its thread.
    pub async fn end(self, inbox: &Inbox) {
        self.stop();
        inbox.cv.notify_all();
        let handle = self.handle;
        let _ = tokio::task::spawn_blocking(move || handle.join()).await;
    }
}

/// After a run's last tick: waits until the outbox sent everything queued, then publishes
/// the node's count of what it published in the run (after every message it counts).
fn report_published(
    out: &Out,
    counts: &protocol::PutCounts,
    publisher: &zenoh::pubsub::Publisher<'static>,
    run_id: u64,
    robots: Vec<String>,
) {
    if !out.tap.flush(Duration::from_secs(10)) {
        tracing::warn!("the tap did not drain within 10 s: the published count is partial");
    }
    let msg = counts.report(&out.node, run_id, robots);
    if let Err(e) = publisher.put(msg.encode()).wait() {
        tracing::warn!("publishing the count of published messages: {e}");
    }
}

/// Puts the calling (tick) thread under SCHED_FIFO at `prio` (0: leave it); a refusal is
/// logged and the thread goes on at normal priority.
fn raise_tick_priority(prio: i32) {
    if prio == 0 {
        return;
    }
    match node_runtime::rt_priority::set_thread_fifo(0, prio) {
        Ok(_) => tracing::info!(prio, "tick thread under SCHED_FIFO"),
        Err(e) => tracing::warn!("tick thread at normal priority: {e}"),
    }
}

/// Fresh plants (and in-plant laws) for a new run; an in-plant law with a streamed
/// reference reads the slot its subscriber, declared once, fills.
fn robots_for_run(
    configs: &[RobotConfig],
    streamed: &HashMap<usize, Arc<StreamedSlot>>,
) -> anyhow::Result<Vec<RobotRun>> {
    let mut robots = Vec::new();
    for (i, c) in configs.iter().enumerate() {
        let in_plant = if c.in_plant() {
            let mut ctl = controller::robot_loop::RobotLoop::new(c.clone())?;
            if let Some(slot) = streamed.get(&i) {
                ctl.share_streamed(slot.clone());
            }
            Some(InPlant::new(ctl))
        } else {
            None
        };
        robots.push(RobotRun::new(
            i,
            c.clone(),
            plant_sim::build::plant_for(c)?,
            in_plant,
        ));
    }
    Ok(robots)
}
