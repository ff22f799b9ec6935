//! The plant-sim node: config from the coordinator, the robots' declarations
//! ([`crate::hosting`]), one tick thread per run stepping every hosted robot (and running
//! the laws of the in-plant ones), the outbox thread for their monitoring messages.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use node_runtime::node::{NodeArgs, NodeStart, Shutdown};
use node_runtime::ZenohCodec;
use protocol::{CmdMsg, RejectCounter, RunMsg, WireMessage};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::hosting::Hosted;
use crate::outbox::Outbox;
use crate::ticker::{run_ticks, InPlant, Out, RobotRun, TickCtx};

/// Command-line arguments.
#[derive(Debug, clap::Parser)]
#[command(name = "plant-sim", about = "Simulated robots of a PPC fleet")]
pub struct Args {
    #[command(flatten)]
    pub node: NodeArgs,
    /// SCHED_FIFO priority of the tick thread alone (1..=99; 0 = normal scheduling). It
    /// sleeps most of each period, so it cannot starve the machine; where the OS refuses
    /// (no CAP_SYS_NICE or `ulimit -r`) the thread runs at normal priority with a warning.
    #[arg(long, default_value_t = 80)]
    pub tick_priority: i32,
}

/// The latest command per hosted robot, filled by the subscriber callbacks.
#[derive(Debug, Default)]
pub struct Inbox {
    /// Per robot: latest command (never regressing in seq) and when its state was sent.
    pub slots: Mutex<Vec<Slot>>,
    /// Notified on every accepted command.
    pub cv: Condvar,
}

/// At most this many trace rows (24 B each) are kept with `--trace`.
const TRACE_ROWS: usize = 1 << 23;

/// How many ticks back a command's round trip can still be measured.
pub const HISTORY: u64 = 16;

/// One robot's inbox slot.
#[derive(Debug, Default, Clone)]
pub struct Slot {
    /// The newest command of the current run.
    pub cmd: Option<CmdMsg>,
    /// When it came.
    pub arrived: Option<Instant>,
    /// Run the slot belongs to.
    pub run_id: u64,
    /// Seq and instant of the last state published.
    pub sent: Option<(u64, Instant)>,
    /// Seq and instant of the last [`HISTORY`] states published, at seq % HISTORY.
    pub history: [Option<(u64, Instant)>; HISTORY as usize],
    /// Round trip of the command answering `sent`, once it arrived (ns).
    pub rtt_ns: Option<u64>,
    /// Round trip of an older command that came after a newer state was published (ns;
    /// the largest since the tick thread last took it).
    pub late_rtt_ns: Option<u64>,
}

/// Takes `cmd` into slot `s` unless it belongs to another run or is not newer than the one
/// held (never apply a stale or reordered command); stamps its arrival and round trip. A
/// command answering an older state than the last one published is late: its round trip
/// goes to `late_rtt_ns`. `true` if taken.
pub fn accept(s: &mut Slot, cmd: CmdMsg, now: Instant) -> bool {
    if cmd.run_id != s.run_id || s.cmd.as_ref().is_some_and(|old| old.seq >= cmd.seq) {
        return false;
    }
    let latest = s.sent.map(|(seq, _)| seq);
    if let Some((seq, at)) = s.history[(cmd.seq % HISTORY) as usize] {
        if seq == cmd.seq {
            let rtt = now.duration_since(at).as_nanos() as u64;
            if latest == Some(cmd.seq) {
                s.rtt_ns = Some(rtt);
            } else {
                s.late_rtt_ns = Some(s.late_rtt_ns.unwrap_or(0).max(rtt));
            }
        }
    }
    s.cmd = Some(cmd);
    s.arrived = Some(now);
    true
}

pub async fn run(args: Args, shutdown: Shutdown) -> anyhow::Result<()> {
    let tick_priority = args.tick_priority;
    if !(0..=99).contains(&tick_priority) {
        anyhow::bail!("--tick-priority {tick_priority}: must be 0..=99");
    }
    let args = args.node;
    let NodeStart {
        session,
        keys,
        configs,
    } = args.start(&shutdown).await?;
    // fail early on a config this node cannot simulate or control
    for c in &configs {
        plant_sim::build::plant_for(c)
            .with_context(|| format!("robot {}: building the plant", c.id))?;
        if c.in_plant() {
            controller::robot_loop::RobotLoop::new(c.clone())?;
        }
    }
    let ids: Vec<String> = configs.iter().map(|c| c.id.clone()).collect();
    let in_plant: Vec<&str> = configs
        .iter()
        .filter(|c| c.in_plant())
        .map(|c| c.id.as_str())
        .collect();
    tracing::info!(fleet = %args.fleet, robots = ?ids, laws_in_process = ?in_plant, "plant-sim hosting");

    if let Some(path) = &args.trace {
        node_runtime::trace::init(path, ids.clone(), TRACE_ROWS);
    }
    let inbox = Arc::new(Inbox::default());
    *inbox.slots.lock().unwrap_or_else(|e| e.into_inner()) = vec![Slot::default(); configs.len()];
    let rejects = Arc::new(RejectCounter::default());
    let node_id = format!("plant-{}", std::process::id());
    let counts = Arc::new(protocol::PutCounts::default());
    // the recorder's tap: copies of the loop's messages and the in-plant laws' messages
    let tap_pub = session
        .declare_publisher(keys.tap(&node_id))
        .encoding(protocol::TapMsg::encoding())
        .congestion_control(CongestionControl::Block)
        .priority(zenoh::qos::Priority::Data)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.tap(&node_id)))?;
    let (outbox, outbox_thread) =
        Outbox::start(tap_pub, node_id.clone()).context("starting the tap thread")?;
    let ends = crate::hosting::Ends {
        inbox: &inbox,
        rejects: &rejects,
        counts: &counts,
        tap: &outbox,
    };
    let hosted = Hosted::declare(&session, &keys, &configs, &node_id, ends).await?;
    // the end-of-run count of what this node published, for the coordinator's recording check
    let report_pub = Arc::new(
        session
            .declare_publisher(keys.published(&node_id))
            .encoding(protocol::PublishedMsg::encoding())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.published(&node_id)))?,
    );
    let Hosted {
        subscribers,
        loop_out,
        in_plant,
        streamed,
        tokens,
    } = hosted;
    let out = Arc::new(Out {
        node: node_id.clone(),
        loop_out,
        tap: outbox.clone(),
        in_plant,
    });
    let (events, events_thread) = crate::events::EventSink::start(
        session
            .declare_publisher(keys.events())
            .encoding(protocol::EventMsg::encoding())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.events()))?,
    )
    .context("starting the events thread")?;

    let run_sub = session
        .declare_subscriber(keys.run())
        .await
        .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.run()))?;
    let mut current: Option<(u64, std::thread::JoinHandle<()>, Arc<AtomicBool>)> = None;
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            s = run_sub.recv_async() => {
                let Ok(sample) = s else { break };
                let bytes = sample.payload().to_bytes();
                let msg = match RunMsg::decode(sample.encoding(), &bytes) {
                    Ok(m) => m,
                    Err(e) => { rejects.record(&keys.run(), &e); continue; }
                };
                match msg {
                    RunMsg::Start { run_id, mode, t0_unix_ns, ticks } => {
                        if let Some((id, h, _)) = &current {
                            if !h.is_finished() {
                                tracing::warn!(run = id, new = run_id, "ignoring a start while a run is in progress");
                                continue;
                            }
                        }
                        let robots = robots_for_run(&configs, &streamed)?;
                        {
                            let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                            for s in slots.iter_mut() {
                                *s = Slot { run_id, ..Slot::default() };
                            }
                        }
                        tracing::info!(run_id, ?mode, ticks, "run start");
                        counts.begin_run(run_id);
                        let stop = Arc::new(AtomicBool::new(false));
                        let (inbox, out, sd, st, ev, ses) = (inbox.clone(), out.clone(), shutdown.clone(), stop.clone(), events.clone(), session.clone());
                        let (counts, report_pub, ids) = (counts.clone(), report_pub.clone(), ids.clone());
                        let handle = std::thread::Builder::new()
                            .name("tick".into())
                            .spawn(move || {
                                raise_tick_priority(tick_priority);
                                let cx = TickCtx { run_id, inbox: &inbox, out: &out, events: &ev, session: &ses, shutdown: &sd, stop: &st };
                                run_ticks(&cx, mode, t0_unix_ns, ticks, robots);
                                report_published(&out, &counts, &report_pub, run_id, ids);
                            })
                            .context("spawning the tick thread")?;
                        current = Some((run_id, handle, stop));
                    }
                    RunMsg::Stop { run_id } => {
                        if let Some((id, _, stop)) = &current {
                            if *id == run_id {
                                stop.store(true, Ordering::SeqCst);
                            }
                        }
                        if args.exit_on_stop {
                            tracing::info!(run_id, "run stopped, exiting");
                            break;
                        }
                    }
                }
            }
        }
    }
    if let Some((_, handle, stop)) = current.take() {
        stop.store(true, Ordering::SeqCst);
        inbox.cv.notify_all();
        let _ = tokio::task::spawn_blocking(move || handle.join()).await;
    }
    drop(tokens);
    drop(subscribers);
    drop(out);
    let c = outbox.counts();
    if outbox.close(Duration::from_secs(10)) {
        let _ = tokio::task::spawn_blocking(move || outbox_thread.join()).await;
    } else {
        tracing::warn!("the tap did not drain within 10 s");
    }
    // every message the tap thread sent (copies of the loop's, and the in-plant laws'),
    // now that it has drained
    let [states, cmds, telemetry] = c.published();
    tracing::info!(
        states,
        cmds,
        telemetry,
        queue_dropped = c.dropped(),
        failed = c.failed(),
        "tap thread: messages sent"
    );
    drop(events);
    let _ = tokio::task::spawn_blocking(move || events_thread.join()).await;
    rejects.report();
    match node_runtime::trace::finish() {
        Ok(0) => {}
        Ok(n) => tracing::info!(rows = n, "trace written"),
        Err(e) => tracing::warn!("writing the trace: {e}"),
    }
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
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
    configs: &[protocol::RobotConfig],
    streamed: &std::collections::HashMap<usize, Arc<controller::robot_loop::StreamedSlot>>,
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
