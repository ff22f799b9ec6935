//! The controller node. Each robot's law runs in the Zenoh callback of its state subscriber:
//! decode, step the law, publish the command (express, real-time priority), then telemetry.
//! A repeated state (a lockstep re-send) is answered with the cached command, unrecomputed.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use controller::reference::Trajectory;
use controller::{Law, Measurement};
use protocol::node::{NodeArgs, NodeStart, Shutdown};
use protocol::{
    CmdMsg, EventMsg, RefSampleMsg, RejectCounter, RobotConfig, Role, RunMsg, Severity, StateMsg,
    TelemetryMsg, WireMessage,
};
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

/// Command-line arguments.
#[derive(Debug, clap::Parser)]
#[command(
    name = "controller",
    about = "Prescribed performance controllers of a PPC fleet"
)]
pub struct Args {
    #[command(flatten)]
    pub node: NodeArgs,
}

/// The latest sample of a streamed reference.
#[derive(Debug, Default)]
struct Streamed {
    sample: Option<(RefSampleMsg, Instant)>,
}

/// Everything one robot's callback touches.
struct RobotCtl {
    cfg: RobotConfig,
    law: Law,
    reference: Option<Box<dyn Trajectory>>,
    streamed: Option<(Arc<Mutex<Streamed>>, Duration)>,
    x_ref: Vec<f64>,
    v_ref: Vec<f64>,
    /// (run, seq) of the last command, and the command.
    last: Option<(u64, u64, CmdMsg)>,
    stale_reported: bool,
    cmd_pub: Publisher<'static>,
    tel_pub: Publisher<'static>,
    events: Publisher<'static>,
}

/// A robot's answer to one state: the command, and telemetry when it is due.
struct Answer {
    cmd: CmdMsg,
    tel: Option<TelemetryMsg>,
}

impl RobotCtl {
    /// Per-robot mode: answer on this robot's own keys.
    fn on_state(&mut self, s: StateMsg) {
        let Some(a) = self.answer(s) else { return };
        if let Err(e) = self.cmd_pub.put(a.cmd.encode()).wait() {
            tracing::warn!(robot = %self.cfg.id, "publishing command: {e}");
        }
        if let Some(tel) = a.tel {
            if let Err(e) = self.tel_pub.put(tel.encode()).wait() {
                tracing::debug!(robot = %self.cfg.id, "publishing telemetry: {e}");
            }
        }
    }

    /// The command for state `s` (the cached one for a lockstep re-send; `None` for a state
    /// older than the one already answered), with telemetry every `telemetry_every` ticks.
    fn answer(&mut self, s: StateMsg) -> Option<Answer> {
        if let Some((run, seq, cmd)) = &self.last {
            if *run == s.run_id && *seq == s.seq {
                return Some(Answer {
                    cmd: cmd.clone(),
                    tel: None,
                });
            }
            if *run == s.run_id && s.seq < *seq {
                return None; // reordered: an older state than the one already answered
            }
        }
        let started = Instant::now();
        let ref_stale = self.update_reference(s.t);
        let out = self
            .law
            .step(s.t, &Measurement { x: &s.x, v: &s.v }, &self.x_ref);
        let cmd = CmdMsg {
            robot: s.robot.clone(),
            run_id: s.run_id,
            seq: s.seq,
            t: s.t,
            u: out.u.as_slice().to_vec(),
        };
        let compute_ns = started.elapsed().as_nanos() as u64;
        self.last = Some((s.run_id, s.seq, cmd.clone()));
        let tel = s
            .seq
            .is_multiple_of(self.cfg.run.telemetry_every.max(1))
            .then(|| TelemetryMsg {
                robot: s.robot,
                run_id: s.run_id,
                seq: s.seq,
                t: s.t,
                x_ref: self.x_ref.clone(),
                v_ref: self.v_ref.clone(),
                e_x: out.e_x.as_slice().to_vec(),
                rho_x: out.rho_x.as_slice().to_vec(),
                e_v: out.e_v.as_slice().to_vec(),
                rho_v: out.rho_v.as_slice().to_vec(),
                v_r: out.v_r.as_slice().to_vec(),
                u: cmd.u.clone(),
                fault: out.fault.map(|f| f.to_string()),
                ref_stale,
                compute_ns,
            });
        Some(Answer { cmd, tel })
    }

    /// Fills x_ref, v_ref for time t; returns whether a streamed reference is stale.
    fn update_reference(&mut self, t: f64) -> bool {
        if let Some(r) = &self.reference {
            r.eval(t, &mut self.x_ref, &mut self.v_ref);
            return false;
        }
        let Some((streamed, timeout)) = &self.streamed else {
            return false;
        };
        let g = streamed.lock().unwrap_or_else(|e| e.into_inner());
        let stale = match &g.sample {
            Some((s, at)) => {
                self.x_ref.copy_from_slice(&s.x);
                self.v_ref.copy_from_slice(&s.v);
                at.elapsed() > *timeout
            }
            None => true, // holding x0 until the first sample
        };
        drop(g);
        if stale != self.stale_reported {
            self.stale_reported = stale;
            let ev = EventMsg {
                kind: if stale {
                    "reference-stale"
                } else {
                    "reference-resumed"
                }
                .into(),
                robot: Some(self.cfg.id.clone()),
                axis: None,
                severity: if stale {
                    Severity::Warning
                } else {
                    Severity::Info
                },
                t_start: t,
                t_end: None,
                value: None,
                message: if stale {
                    format!(
                        "streamed reference silent for more than {:.3} s: holding the last sample",
                        timeout.as_secs_f64()
                    )
                } else {
                    "streamed reference samples resumed".into()
                },
            };
            tracing::warn!(robot = %self.cfg.id, "{}", ev.message);
            let _ = self.events.put(ev.encode()).wait();
        }
        stale
    }
}

/// Batch mode: one subscriber for every plant node's state batches; each batch is answered
/// with one command batch (the robots of it this controller hosts) on
/// `batch/<plant>/cmd/<this controller>`, and one telemetry batch when some are due.
async fn batch_subscriber(
    session: &zenoh::Session,
    keys: &protocol::FleetKeys,
    node_id: String,
    hosted: std::collections::HashMap<String, (usize, Arc<Mutex<RobotCtl>>)>,
    rejects: Arc<RejectCounter>,
    mode: protocol::Mode,
) -> anyhow::Result<zenoh::pubsub::Subscriber<()>> {
    let tel_pub = session
        .declare_publisher(keys.batch_telemetry(&node_id))
        .encoding(protocol::TelemetryBatchMsg::encoding())
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::Data)
        .await
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.batch_telemetry(&node_id)))?;
    let (session2, keys2, key) = (session.clone(), keys.clone(), keys.batch_states());
    let key2 = key.clone();
    // one command publisher per plant node, declared on its first batch
    let cmd_pubs: Mutex<std::collections::HashMap<String, Publisher<'static>>> =
        Mutex::new(std::collections::HashMap::new());
    let sub = session
        .declare_subscriber(key.clone())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            let batch = match protocol::StateBatchMsg::decode(sample.encoding(), &bytes) {
                Ok(b) => b,
                Err(e) => return rejects.record(&key2, &e),
            };
            let mut cmds = Vec::new();
            let mut tels = Vec::new();
            for s in batch.states {
                let Some((n, ctl)) = hosted.get(&s.robot) else {
                    continue; // another controller's robot
                };
                if s.x.len() != *n
                    || s.v.len() != *n
                    || !s.t.is_finite()
                    || !s.x.iter().chain(&s.v).all(|v| v.is_finite())
                {
                    rejects.record(
                        &key2,
                        &protocol::DecodeError::Malformed(
                            "wrong dimension or non-finite state in a batch".into(),
                        ),
                    );
                    continue;
                }
                if let Some(a) = ctl.lock().unwrap_or_else(|e| e.into_inner()).answer(s) {
                    cmds.push(a.cmd);
                    tels.extend(a.tel);
                }
            }
            if cmds.is_empty() {
                return;
            }
            let mut pubs = cmd_pubs.lock().unwrap_or_else(|e| e.into_inner());
            if !pubs.contains_key(&batch.node) {
                let k = keys2.batch_cmd(&batch.node, &node_id);
                match session2
                    .declare_publisher(k.clone())
                    .encoding(protocol::CmdBatchMsg::encoding())
                    .congestion_control(protocol::node::loop_congestion(mode))
                    .priority(Priority::RealTime)
                    .express(true)
                    .wait()
                {
                    Ok(p) => {
                        pubs.insert(batch.node.clone(), p);
                    }
                    Err(e) => {
                        tracing::warn!("declaring {k}: {e}");
                        return;
                    }
                }
            }
            if let Some(p) = pubs.get(&batch.node) {
                let msg = protocol::CmdBatchMsg {
                    node: node_id.clone(),
                    cmds,
                };
                if let Err(e) = p.put(msg.encode()).wait() {
                    tracing::warn!("publishing a command batch: {e}");
                }
            }
            drop(pubs);
            if !tels.is_empty() {
                let msg = protocol::TelemetryBatchMsg {
                    node: node_id.clone(),
                    items: tels,
                };
                if let Err(e) = tel_pub.put(msg.encode()).wait() {
                    tracing::debug!("publishing a telemetry batch: {e}");
                }
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("subscribing {key}: {e}"))?;
    Ok(sub)
}

pub async fn run(args: Args, shutdown: Shutdown) -> anyhow::Result<()> {
    let args = args.node;
    let NodeStart {
        session,
        keys,
        configs,
    } = args.start(&shutdown).await?;
    tracing::info!(fleet = %args.fleet, robots = ?configs.iter().map(|c| &c.id).collect::<Vec<_>>(), "controller hosting");
    let rejects = Arc::new(RejectCounter::default());
    let events = || {
        session
            .declare_publisher(keys.events())
            .encoding(EventMsg::encoding())
            .congestion_control(CongestionControl::Block)
    };
    let mut keep = Vec::new();
    let mut tokens = Vec::new();
    let batch = configs.first().is_some_and(|c| c.run.batch);
    let mode = configs.first().map(|c| c.run.mode).unwrap_or_default();
    let node_id = format!("controller-{}", std::process::id());
    let mut hosted: std::collections::HashMap<String, (usize, Arc<Mutex<RobotCtl>>)> =
        std::collections::HashMap::new();
    for cfg in configs {
        let law = controller::build::law_for(&cfg)
            .with_context(|| format!("robot {}: building the law", cfg.id))?;
        let reference = controller::reference::reference_for(&cfg)
            .with_context(|| format!("robot {}: building the reference", cfg.id))?;
        let n = cfg.dof();
        let streamed = match &cfg.reference {
            protocol::manifest::ResolvedReference::Streamed { name, timeout, .. } => {
                let slot = Arc::new(Mutex::new(Streamed::default()));
                let (s2, rj, dim) = (slot.clone(), rejects.clone(), n);
                let key = keys.reference(name);
                let sub = session
                    .declare_subscriber(key.clone())
                    .callback(move |sample| {
                        let bytes = sample.payload().to_bytes();
                        match RefSampleMsg::decode(sample.encoding(), &bytes) {
                            Ok(m)
                                if m.x.len() == dim
                                    && m.v.len() == dim
                                    && m.x.iter().chain(&m.v).all(|v| v.is_finite()) =>
                            {
                                s2.lock().unwrap_or_else(|e| e.into_inner()).sample =
                                    Some((m, Instant::now()));
                            }
                            Ok(_) => rj.record(
                                &key,
                                &protocol::DecodeError::Malformed(
                                    "wrong dimension or non-finite sample".into(),
                                ),
                            ),
                            Err(e) => rj.record(&key, &e),
                        }
                    })
                    .await
                    .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.reference(name)))?;
                keep.push(sub);
                Some((slot, Duration::from_secs_f64(*timeout)))
            }
            _ => None,
        };
        let x0 = cfg.x0.clone().unwrap_or_else(|| vec![0.0; n]);
        let cmd_pub = session
            .declare_publisher(keys.cmd(&cfg.id))
            .encoding(CmdMsg::encoding())
            .congestion_control(protocol::node::loop_congestion(cfg.run.mode))
            .priority(Priority::RealTime)
            .express(true)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.cmd(&cfg.id)))?;
        let tel_pub = session
            .declare_publisher(keys.telemetry(&cfg.id))
            .encoding(TelemetryMsg::encoding())
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::Data)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.telemetry(&cfg.id)))?;
        let ev_pub = events()
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.events()))?;
        let id = cfg.id.clone();
        let ctl = Arc::new(Mutex::new(RobotCtl {
            law,
            reference,
            streamed,
            x_ref: x0,
            v_ref: vec![0.0; n],
            last: None,
            stale_reported: false,
            cmd_pub,
            tel_pub,
            events: ev_pub,
            cfg,
        }));
        hosted.insert(id.clone(), (n, ctl.clone()));
        let key = keys.state(&id);
        let rj = rejects.clone();
        let rid = id.clone();
        if batch {
            tokens.push(
                session
                    .liveliness()
                    .declare_token(keys.alive(Role::Controller, &id))
                    .await
                    .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?,
            );
            continue;
        }
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                match StateMsg::decode(sample.encoding(), &bytes) {
                    Ok(s)
                        if s.robot == rid
                            && s.x.len() == n
                            && s.v.len() == n
                            && s.t.is_finite()
                            && s.x.iter().chain(&s.v).all(|v| v.is_finite()) =>
                    {
                        ctl.lock().unwrap_or_else(|e| e.into_inner()).on_state(s);
                    }
                    Ok(_) => rj.record(
                        &key,
                        &protocol::DecodeError::Malformed(
                            "wrong robot or dimension, or non-finite state".into(),
                        ),
                    ),
                    Err(e) => rj.record(&key, &e),
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.state(&id)))?;
        keep.push(sub);
        tokens.push(
            session
                .liveliness()
                .declare_token(keys.alive(Role::Controller, &id))
                .await
                .map_err(|e| anyhow::anyhow!("liveliness token: {e}"))?,
        );
    }
    if batch {
        keep.push(batch_subscriber(&session, &keys, node_id, hosted, rejects.clone(), mode).await?);
    }
    let run_sub = session
        .declare_subscriber(keys.run())
        .await
        .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.run()))?;
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            s = run_sub.recv_async() => {
                let Ok(sample) = s else { break };
                let bytes = sample.payload().to_bytes();
                match RunMsg::decode(sample.encoding(), &bytes) {
                    Ok(RunMsg::Stop { run_id }) if args.exit_on_stop => {
                        tracing::info!(run_id, "run stopped, exiting");
                        break;
                    }
                    Ok(_) => {}
                    Err(e) => rejects.record(&keys.run(), &e),
                }
            }
        }
    }
    drop(tokens);
    drop(keep);
    rejects.report();
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
}
