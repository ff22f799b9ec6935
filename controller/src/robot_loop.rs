//! One robot's controller as a node runs it: a state in, the command (and telemetry when
//! due) out. The same code answers in the `controller` process (in its state subscriber's
//! callback) and in the plant-sim process when the robot's law runs beside its plant
//! (`controller = "in-plant"`). No I/O: a streamed reference's samples are handed in
//! through [`StreamedSlot`], and a change of its staleness comes back as an event for the
//! caller to publish.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use protocol::manifest::ResolvedReference;
use protocol::{CmdMsg, EventMsg, RefSampleMsg, RobotConfig, Severity, StateMsg, TelemetryMsg};

use crate::reference::Trajectory;
use crate::{Law, Measurement};

/// Why a robot's controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum RobotLoopError {
    /// The law's parameters.
    #[error("robot {robot}: building the law: {source}")]
    Law {
        /// Robot id.
        robot: String,
        /// What was wrong.
        source: crate::ParamError,
    },
    /// The reference.
    #[error("robot {robot}: building the reference: {source}")]
    Reference {
        /// Robot id.
        robot: String,
        /// What was wrong.
        source: crate::reference::ReferenceError,
    },
}

/// The latest sample of a streamed reference and when it came, shared between the
/// subscriber that fills it and the controller that reads it.
#[derive(Debug, Default)]
pub struct StreamedSlot {
    sample: Mutex<Option<(RefSampleMsg, Instant)>>,
}

impl StreamedSlot {
    /// Stores `m` if it has dimension `dim` and finite values; `false` (refused) otherwise.
    pub fn offer(&self, m: RefSampleMsg, dim: usize) -> bool {
        let ok =
            m.x.len() == dim && m.v.len() == dim && m.x.iter().chain(&m.v).all(|v| v.is_finite());
        if ok {
            *self.sample.lock().unwrap_or_else(|e| e.into_inner()) = Some((m, Instant::now()));
        }
        ok
    }
}

/// A robot's answer to one state.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The command for the state's tick.
    pub cmd: CmdMsg,
    /// Telemetry, every `run.telemetry_every` ticks (never for a repeated state).
    pub tel: Option<TelemetryMsg>,
    /// A streamed reference went stale or resumed on this tick.
    pub event: Option<EventMsg>,
    /// The cached answer to a repeated state (a lockstep re-send): the same command again,
    /// which its node puts as a re-send (`CountedPublisher::put_resent`), recorded once.
    pub repeat: bool,
}

/// One robot's law, reference and last answer.
pub struct RobotLoop {
    cfg: RobotConfig,
    law: Law,
    reference: Option<Box<dyn Trajectory>>,
    streamed: Option<(Arc<StreamedSlot>, Duration)>,
    x_ref: Vec<f64>,
    v_ref: Vec<f64>,
    /// (run, seq) of the last command, and the command.
    last: Option<(u64, u64, CmdMsg)>,
    stale_reported: bool,
}

impl RobotLoop {
    /// Builds the law and reference of `cfg`.
    pub fn new(cfg: RobotConfig) -> Result<Self, RobotLoopError> {
        let law = crate::build::law_for(&cfg).map_err(|source| RobotLoopError::Law {
            robot: cfg.id.clone(),
            source,
        })?;
        let reference =
            crate::reference::reference_for(&cfg).map_err(|source| RobotLoopError::Reference {
                robot: cfg.id.clone(),
                source,
            })?;
        let n = cfg.dof();
        let streamed = match &cfg.reference {
            ResolvedReference::Streamed { timeout, .. } => Some((
                Arc::new(StreamedSlot::default()),
                Duration::from_secs_f64(*timeout),
            )),
            _ => None,
        };
        Ok(Self {
            x_ref: cfg.x0.clone().unwrap_or_else(|| vec![0.0; n]),
            v_ref: vec![0.0; n],
            law,
            reference,
            streamed,
            last: None,
            stale_reported: false,
            cfg,
        })
    }

    /// The robot's config.
    pub fn config(&self) -> &RobotConfig {
        &self.cfg
    }

    /// For a streamed reference: its name, dimension and the slot its subscriber fills.
    pub fn streamed(&self) -> Option<(&str, usize, Arc<StreamedSlot>)> {
        match (&self.cfg.reference, &self.streamed) {
            (ResolvedReference::Streamed { name, dim, .. }, Some((slot, _))) => {
                Some((name.as_str(), *dim, slot.clone()))
            }
            _ => None,
        }
    }

    /// Reads the streamed reference from `slot` (one kept across runs by the subscriber
    /// that fills it) instead of a slot of its own.
    pub fn share_streamed(&mut self, slot: Arc<StreamedSlot>) {
        if let Some((own, _)) = &mut self.streamed {
            *own = slot;
        }
    }

    /// Whether `s` is a state this robot can answer: its id, its dimension, finite values.
    pub fn accepts(&self, s: &StateMsg) -> bool {
        let n = self.cfg.dof();
        s.robot == self.cfg.id && s.x.len() == n && s.v.len() == n && s.is_sane()
    }

    /// The command for state `s` (the cached one for a repeated state, as a lockstep
    /// re-send is; `None` for a state older than the one already answered), with telemetry
    /// every `telemetry_every` ticks.
    pub fn answer(&mut self, s: &StateMsg) -> Option<Answer> {
        if let Some((run, seq, cmd)) = &self.last {
            if *run == s.run_id && *seq == s.seq {
                return Some(Answer {
                    cmd: cmd.clone(),
                    tel: None,
                    event: None,
                    repeat: true,
                });
            }
            if *run == s.run_id && s.seq < *seq {
                return None; // reordered: an older state than the one already answered
            }
        }
        let started = Instant::now();
        let (ref_stale, event) = self.update_reference(s.t);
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
        let tel = s
            .seq
            .is_multiple_of(self.cfg.run.telemetry_every.max(1))
            .then(|| TelemetryMsg {
                robot: s.robot.clone(),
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
        self.last = Some((s.run_id, s.seq, cmd.clone()));
        Some(Answer {
            cmd,
            tel,
            event,
            repeat: false,
        })
    }

    /// Fills x_ref, v_ref for time t; returns whether a streamed reference is stale, and
    /// the event when that changed.
    fn update_reference(&mut self, t: f64) -> (bool, Option<EventMsg>) {
        if let Some(r) = &self.reference {
            r.eval(t, &mut self.x_ref, &mut self.v_ref);
            return (false, None);
        }
        let Some((slot, timeout)) = &self.streamed else {
            return (false, None);
        };
        let g = slot.sample.lock().unwrap_or_else(|e| e.into_inner());
        let stale = match &*g {
            Some((s, at)) => {
                self.x_ref.copy_from_slice(&s.x);
                self.v_ref.copy_from_slice(&s.v);
                at.elapsed() > *timeout
            }
            None => true, // holding x0 until the first sample
        };
        drop(g);
        if stale == self.stale_reported {
            return (stale, None);
        }
        self.stale_reported = stale;
        let timeout = timeout.as_secs_f64();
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
                    "streamed reference silent for more than {timeout:.3} s: holding the last sample"
                )
            } else {
                "streamed reference samples resumed".into()
            },
        };
        (stale, Some(ev))
    }
}
