//! The plant-sim node: config from the coordinator, one publisher/subscriber pair per robot,
//! one tick thread per run stepping every hosted robot.

use std::sync::{Arc, Condvar, Mutex};
use std::time::Instant;

use anyhow::Context;
use protocol::node::{NodeArgs, NodeStart, Shutdown};
use protocol::{CmdMsg, RejectCounter, Role, RunMsg, WireMessage};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

use crate::ticker::{run_ticks, RobotRun};

/// Command-line arguments.
#[derive(Debug, clap::Parser)]
#[command(name = "plant-sim", about = "Simulated robots of a PPC fleet")]
pub struct Args {
    #[command(flatten)]
    pub node: NodeArgs,
}

/// The latest command per hosted robot, filled by the subscriber callbacks.
#[derive(Debug, Default)]
pub struct Inbox {
    /// Per robot: latest command (never regressing in seq) and when its state was sent.
    pub slots: Mutex<Vec<Slot>>,
    /// Notified on every accepted command.
    pub cv: Condvar,
}

/// One robot's inbox slot.
#[derive(Debug, Default, Clone)]
pub struct Slot {
    /// The newest command of the current run.
    pub cmd: Option<CmdMsg>,
    /// Run the slot belongs to.
    pub run_id: u64,
    /// Seq and instant of the last state published (for the round trip).
    pub sent: Option<(u64, Instant)>,
    /// Round trip of the command answering `sent`, once it arrived (ns).
    pub rtt_ns: Option<u64>,
}

/// Takes `cmd` into slot `s` unless it belongs to another run or is not newer than the one
/// held (never apply a stale or reordered command); stamps the round trip. `true` if taken.
fn accept(s: &mut Slot, cmd: CmdMsg, now: Instant) -> bool {
    if cmd.run_id != s.run_id || s.cmd.as_ref().is_some_and(|old| old.seq >= cmd.seq) {
        return false;
    }
    if let Some((seq, at)) = s.sent {
        if seq == cmd.seq {
            s.rtt_ns = Some(now.duration_since(at).as_nanos() as u64);
        }
    }
    s.cmd = Some(cmd);
    true
}

pub async fn run(args: Args, shutdown: Shutdown) -> anyhow::Result<()> {
    let args = args.node;
    let NodeStart {
        session,
        keys,
        configs,
    } = args.start(&shutdown).await?;
    // fail early on a config this node cannot simulate
    for c in &configs {
        plant_sim::build::plant_for(c)
            .with_context(|| format!("robot {}: building the plant", c.id))?;
    }
    let ids: Vec<String> = configs.iter().map(|c| c.id.clone()).collect();
    tracing::info!(fleet = %args.fleet, robots = ?ids, "plant-sim hosting");

    let inbox = Arc::new(Inbox::default());
    *inbox.slots.lock().unwrap_or_else(|e| e.into_inner()) = vec![Slot::default(); configs.len()];
    let rejects = Arc::new(RejectCounter::default());
    let mut subscribers = Vec::new();
    let mut publishers = Vec::new();
    let mut tokens = Vec::new();
    for (i, c) in configs.iter().enumerate() {
        let inbox = inbox.clone();
        let rejects = rejects.clone();
        let id = c.id.clone();
        let key = keys.cmd(&c.id);
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                let cmd = match CmdMsg::decode(sample.encoding(), &bytes) {
                    Ok(c) => c,
                    Err(e) => return rejects.record(&key, &e),
                };
                if cmd.robot != id || cmd.u.iter().any(|u| !u.is_finite()) {
                    return rejects.record(
                        &key,
                        &protocol::DecodeError::Malformed(
                            "wrong robot or non-finite command".into(),
                        ),
                    );
                }
                let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                if accept(&mut slots[i], cmd, Instant::now()) {
                    drop(slots);
                    inbox.cv.notify_all();
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.cmd(&c.id)))?;
        subscribers.push(sub);
        let publisher = session
            .declare_publisher(keys.state(&c.id))
            .encoding(protocol::StateMsg::encoding())
            .congestion_control(protocol::node::loop_congestion(c.run.mode))
            .priority(Priority::RealTime)
            .express(true)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.state(&c.id)))?;
        publishers.push(publisher);
        let token = session
            .liveliness()
            .declare_token(keys.alive(Role::Plant, &c.id))
            .await
            .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?;
        tokens.push(token);
    }
    let publishers = Arc::new(publishers);
    let batch = configs.first().is_some_and(|c| c.run.batch);
    let node_id = format!("plant-{}", std::process::id());
    let out = if batch {
        let index: std::collections::HashMap<String, usize> = configs
            .iter()
            .enumerate()
            .map(|(i, c)| (c.id.clone(), i))
            .collect();
        let (inbox, rejects, key) = (
            inbox.clone(),
            rejects.clone(),
            keys.batch_cmds_for(&node_id),
        );
        let key2 = key.clone();
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                let batch = match protocol::CmdBatchMsg::decode(sample.encoding(), &bytes) {
                    Ok(b) => b,
                    Err(e) => return rejects.record(&key2, &e),
                };
                let now = Instant::now();
                let mut taken = false;
                let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                for cmd in batch.cmds {
                    match index.get(&cmd.robot) {
                        Some(&i) if cmd.u.iter().all(|u| u.is_finite()) => {
                            taken |= accept(&mut slots[i], cmd, now);
                        }
                        _ => rejects.record(
                            &key2,
                            &protocol::DecodeError::Malformed(
                                "unknown robot or non-finite command in a batch".into(),
                            ),
                        ),
                    }
                }
                drop(slots);
                if taken {
                    inbox.cv.notify_all();
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))?;
        subscribers.push(sub);
        let publisher = session
            .declare_publisher(keys.batch_state(&node_id))
            .encoding(protocol::StateBatchMsg::encoding())
            .congestion_control(protocol::node::loop_congestion(configs[0].run.mode))
            .priority(Priority::RealTime)
            .express(true)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.batch_state(&node_id)))?;
        tracing::info!(node = %node_id, "batch mode: one state message per tick");
        Arc::new(crate::ticker::Out::Batch {
            node: node_id,
            publisher: Arc::new(publisher),
        })
    } else {
        Arc::new(crate::ticker::Out::PerRobot(publishers.clone()))
    };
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
    let mut current: Option<(
        u64,
        std::thread::JoinHandle<()>,
        Arc<std::sync::atomic::AtomicBool>,
    )> = None;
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
                        let mut robots = Vec::new();
                        for (i, c) in configs.iter().enumerate() {
                            robots.push(RobotRun::new(i, c.clone(), plant_sim::build::plant_for(c)?));
                        }
                        {
                            let mut slots = inbox.slots.lock().unwrap_or_else(|e| e.into_inner());
                            for s in slots.iter_mut() {
                                *s = Slot { run_id, ..Slot::default() };
                            }
                        }
                        tracing::info!(run_id, ?mode, ticks, "run start");
                        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
                        let (inbox, pubs, sd, st, ev, ses) = (inbox.clone(), out.clone(), shutdown.clone(), stop.clone(), events.clone(), session.clone());
                        let handle = std::thread::Builder::new()
                            .name("tick".into())
                            .spawn(move || run_ticks(run_id, mode, t0_unix_ns, ticks, robots, &inbox, &pubs, &ev, &ses, &sd, &st))
                            .context("spawning the tick thread")?;
                        current = Some((run_id, handle, stop));
                    }
                    RunMsg::Stop { run_id } => {
                        if let Some((id, _, stop)) = &current {
                            if *id == run_id {
                                stop.store(true, std::sync::atomic::Ordering::SeqCst);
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
        stop.store(true, std::sync::atomic::Ordering::SeqCst);
        inbox.cv.notify_all();
        let _ = tokio::task::spawn_blocking(move || handle.join()).await;
    }
    drop(tokens);
    drop(subscribers);
    drop(out);
    drop(publishers);
    drop(events);
    let _ = tokio::task::spawn_blocking(move || events_thread.join()).await;
    rejects.report();
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
}
