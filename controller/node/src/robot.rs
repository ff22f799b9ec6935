//! One hosted robot: its law ([`RobotLoop`]) and its publishers, declared once; in per-robot
//! mode its state subscriber, whose Zenoh callback steps the law and publishes the command.

use std::sync::{Arc, Mutex};

use controller::robot_loop::{Answer, RobotLoop};
use controller::state_window::{Now, StateWindow};
use node_runtime::declare::loop_publisher;
use node_runtime::subscribe::subscribe_decoded;
use node_runtime::trace::{self, Stage};
use node_runtime::{CountedPublisher, ZenohCodec};
use protocol::{
    CmdMsg, EventMsg, FleetKeys, RejectCounter, RobotConfig, StateMsg, TelemetryMsg, WireMessage,
};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

use crate::run_end::RunEnd;

/// Everything one robot's callback touches: its controller and its publishers.
pub struct RobotCtl {
    /// Index among this controller's robots (for the trace).
    pub index: usize,
    pub ctl: RobotLoop,
    /// Which states are answered: the sequence window anchored on the run's clock.
    window: StateWindow,
    cmd_pub: CountedPublisher,
    tel_pub: Arc<CountedPublisher>,
    events: Publisher<'static>,
    end: Arc<RunEnd>,
}

impl RobotCtl {
    /// Declares the command, telemetry and event publishers of the robot of `ctl`, the
    /// `index`-th hosted here.
    pub async fn declare(
        session: &zenoh::Session,
        keys: &FleetKeys,
        cfg: &RobotConfig,
        index: usize,
        ctl: RobotLoop,
        end: &Arc<RunEnd>,
    ) -> anyhow::Result<RobotCtl> {
        let cmd_pub = loop_publisher(session, keys.cmd(&cfg.id), CmdMsg::encoding(), cfg.run.mode)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.cmd(&cfg.id)))?;
        let tel_pub = session
            .declare_publisher(keys.telemetry(&cfg.id))
            .encoding(TelemetryMsg::encoding())
            // as the loop's: a lockstep run records every telemetry, realtime never waits
            .congestion_control(node_runtime::node::loop_congestion(cfg.run.mode))
            .priority(Priority::Data)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.telemetry(&cfg.id)))?;
        let events = session
            .declare_publisher(keys.events())
            .encoding(EventMsg::encoding())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.events()))?;
        Ok(RobotCtl {
            index,
            window: StateWindow::new(cfg.run.dt, cfg.run.mode),
            ctl,
            cmd_pub: CountedPublisher::new(cmd_pub, &end.counts),
            tel_pub: Arc::new(CountedPublisher::new(tel_pub, &end.counts)),
            events,
            end: end.clone(),
        })
    }

    /// Marks the arrival of state `seq` (stamped `rx_ns` when tracing).
    #[inline]
    pub fn mark_rx(&self, seq: u64, rx_ns: Option<u64>) {
        if let Some(t) = rx_ns {
            trace::mark_ns(self.index, seq, Stage::StateRx, t);
        }
    }

    /// Whether `s` is inside this robot's [`StateWindow`]: `Err` (what is accepted now, to
    /// log) when no real state of the run can be that new yet, as a forged one can.
    #[inline]
    pub fn in_window(&self, s: &StateMsg) -> Result<(), TicksUpTo> {
        self.window
            .admits(s.run_id, s.seq, self.end.run_start(), Now::read())
            .map_err(TicksUpTo)
    }

    /// The answer to `s`; a staleness change of a streamed reference is published here.
    pub fn answer(&mut self, s: &StateMsg) -> Option<Answer> {
        self.end.counting(s.run_id);
        let mut a = self.ctl.answer(s)?;
        self.window
            .answered(s.run_id, s.seq, std::time::Instant::now());
        trace::mark(self.index, s.seq, Stage::LawDone);
        if let Some(ev) = a.event.take() {
            tracing::warn!(robot = %self.ctl.config().id, "{}", ev.message);
            let _ = self.events.put(ev.encode()).wait();
        }
        Some(a)
    }

    /// Per-robot mode: answer on this robot's own keys (not once its run was stopped).
    fn on_state(&mut self, s: &StateMsg) {
        let end = self.end.clone();
        let gate = end.gate();
        if !gate.admits(s.run_id) {
            return;
        }
        let Some(a) = self.answer(s) else { return };
        let put = if a.repeat {
            self.cmd_pub.put_resent(a.cmd.encode())
        } else {
            self.cmd_pub.put(a.cmd.encode())
        };
        if let Err(e) = put {
            tracing::warn!(robot = %self.ctl.config().id, "publishing command: {e}");
        }
        trace::mark(self.index, s.seq, Stage::CmdPut);
        if let Some(tel) = a.tel {
            self.end.paced.put(&self.tel_pub, tel.encode());
        }
        self.end.answered(&s.robot, s.run_id, s.seq);
    }
}

/// Per-robot mode: robot `id`'s state subscriber; each state its law accepts and its window
/// admits is answered in the callback ([`RobotCtl::on_state`]), the others are refused.
pub async fn state_subscriber(
    session: &zenoh::Session,
    keys: &FleetKeys,
    id: &str,
    ctl: Arc<Mutex<RobotCtl>>,
    rejects: Arc<RejectCounter>,
) -> anyhow::Result<Subscriber<()>> {
    subscribe_decoded(
        session,
        keys.state(id),
        rejects,
        trace::stamp,
        move |rx_ns, s: StateMsg, rx| {
            let mut g = ctl.lock().unwrap_or_else(|e| e.into_inner());
            g.mark_rx(s.seq, rx_ns);
            if !g.ctl.accepts(&s) {
                drop(g);
                rx.refuse("wrong robot or dimension, or non-finite state");
            } else if let Err(up_to) = g.in_window(&s) {
                drop(g);
                rx.refuse_seq(s.seq, &up_to);
            } else {
                g.on_state(&s);
            }
        },
    )
    .await
    .map_err(|e| anyhow::anyhow!("subscribing {}: {e}", keys.state(id)))
}

/// The states a window admits now, as a refusal logs it.
pub struct TicksUpTo(pub u64);

impl std::fmt::Display for TicksUpTo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "states for ticks <= {} (the run's clock)", self.0)
    }
}
