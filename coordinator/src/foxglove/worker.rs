//! The view's thread: it takes what the pump hands over (a bounded queue; the pump never
//! waits), decimates the states, commands and telemetry to the viewer's rate, converts them
//! (JSON for the ppc channels, protobuf for the `foxglove.*` ones) and sends them to the live
//! server's clients and to the recorder's 3D channels.

use std::collections::HashMap;
use std::sync::Arc;

use ::foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use ::foxglove::Encode;
use protocol::{EventMsg, FleetKeys, RobotLeaf};
use serde::Serialize;

use super::convert::{event_log, frame_transforms, run_ns, scene_update};
use super::decimate::Decimator;
use super::live::Live;
use super::topics;
use crate::batch::Traffic;
use crate::record::schema::Kind;
use crate::record::{EncodedSchema, RecorderInput};
use crate::scene::RobotScene;

/// How often (run time, s) the fleet's drawing is sent again, so a client that joins late, or
/// a recording opened in the middle, shows the arms and paths within this long.
pub const SCENE_PERIOD: f64 = 1.0;

/// What the pump hands over.
#[derive(Debug)]
pub enum VizItem {
    /// Decoded messages of this run.
    Traffic(Vec<Traffic>),
    /// Events.
    Events(Vec<EventMsg>),
}

/// The schema of a standard message type, as the recorder writes it.
fn schema_of<T: Encode>() -> Arc<EncodedSchema> {
    let s = T::get_schema();
    Arc::new(EncodedSchema {
        name: s.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
        encoding: s.as_ref().map(|s| s.encoding.clone()).unwrap_or_default(),
        data: s.map(|s| s.data.to_vec()).unwrap_or_default(),
        message_encoding: T::get_message_encoding(),
    })
}

/// A ppc channel's schema, as the recorder writes it (JSON Schema, JSON messages).
pub fn ppc_schema(kind: Kind) -> Arc<EncodedSchema> {
    Arc::new(EncodedSchema {
        name: kind.schema_name(),
        encoding: "jsonschema".into(),
        data: serde_json::to_vec(&kind.json_schema()).unwrap_or_default(),
        message_encoding: "json".into(),
    })
}

fn encoded<T: Encode>(m: &T) -> Vec<u8> {
    let mut buf = Vec::with_capacity(m.encoded_len().unwrap_or(256));
    if let Err(e) = m.encode(&mut buf) {
        tracing::warn!("foxglove message not encoded: {e}");
    }
    buf
}

/// The schemas the worker sends with.
struct Schemas {
    tf: Arc<EncodedSchema>,
    scene: Arc<EncodedSchema>,
    log: Arc<EncodedSchema>,
    ppc: HashMap<Kind, Arc<EncodedSchema>>,
}

/// Where converted messages go.
pub struct Outputs {
    /// The live server, if any.
    pub live: Option<Live>,
    /// The recorder's input, if recording.
    pub record: Option<RecorderInput>,
}

/// The worker's state.
pub struct Worker {
    fleet: String,
    keys: FleetKeys,
    scene: Vec<RobotScene>,
    index: HashMap<String, usize>,
    dec: Decimator,
    scene_slot: Option<i64>,
    schemas: Schemas,
    /// Where messages go.
    pub out: Outputs,
    /// Messages sent (to either output).
    pub sent: u64,
}

impl Worker {
    /// A worker drawing `scene` for fleet `keys`, at `hz` per robot, into `out`; every topic
    /// is advertised on the live server now.
    pub fn new(keys: FleetKeys, scene: Vec<RobotScene>, hz: f64, out: Outputs) -> Worker {
        let schemas = Schemas {
            tf: schema_of::<FrameTransforms>(),
            scene: schema_of::<SceneUpdate>(),
            log: schema_of::<Log>(),
            ppc: [Kind::State, Kind::Cmd, Kind::Telemetry, Kind::Event]
                .into_iter()
                .map(|k| (k, ppc_schema(k)))
                .collect(),
        };
        let index = scene
            .iter()
            .enumerate()
            .map(|(i, r)| (r.id.clone(), i))
            .collect();
        let mut w = Worker {
            fleet: keys.fleet().to_string(),
            keys,
            scene,
            index,
            dec: Decimator::new(hz),
            scene_slot: None,
            schemas,
            out,
            sent: 0,
        };
        w.advertise();
        w
    }

    fn advertise(&mut self) {
        let Some(live) = self.out.live.as_mut() else {
            return;
        };
        let s = &self.schemas;
        for r in &self.scene {
            live.advertise(&topics::tf(&self.fleet, &r.id), &s.tf);
            for (kind, leaf) in [
                (Kind::State, RobotLeaf::State),
                (Kind::Cmd, RobotLeaf::Cmd),
                (Kind::Telemetry, RobotLeaf::Telemetry),
            ] {
                live.advertise(&self.keys.robot(&r.id, leaf), &s.ppc[&kind]);
            }
        }
        live.advertise(&self.keys.events(), &s.ppc[&Kind::Event]);
        live.advertise(&topics::scene(&self.fleet), &s.scene);
        live.advertise(&topics::log(&self.fleet), &s.log);
    }

    /// Takes one item from the pump.
    pub fn on(&mut self, item: VizItem) {
        match item {
            VizItem::Traffic(items) => {
                for t in items {
                    self.on_traffic(t);
                }
            }
            VizItem::Events(evs) => {
                for e in evs {
                    self.on_event(&e);
                }
            }
        }
    }

    fn on_traffic(&mut self, t: Traffic) {
        match t {
            Traffic::State(s) => {
                if !self.dec.pass(&s.robot, 0, s.t) {
                    return;
                }
                self.json(&self.keys.state(&s.robot), &s, s.t);
                if let Some(&i) = self.index.get(&s.robot) {
                    let ft = frame_transforms(&self.scene[i], s.t, &s.x);
                    let topic = topics::tf(&self.fleet, &s.robot);
                    let schema = self.schemas.tf.clone();
                    self.both(&topic, &schema, encoded(&ft), s.t);
                }
                self.maybe_scene(s.t);
            }
            Traffic::Cmd(c) => {
                if self.dec.pass(&c.robot, 1, c.t) {
                    self.json(&self.keys.cmd(&c.robot), &c, c.t);
                }
            }
            Traffic::Telemetry(m) => {
                if self.dec.pass(&m.robot, 2, m.t) {
                    self.json(&self.keys.telemetry(&m.robot), &m, m.t);
                }
            }
            Traffic::Raw { .. } => {}
        }
    }

    /// The fleet's drawing, at the first state of every [`SCENE_PERIOD`].
    fn maybe_scene(&mut self, t: f64) {
        let slot = (t / SCENE_PERIOD).floor() as i64;
        if self.scene_slot.is_some_and(|s| s >= slot) {
            return;
        }
        self.scene_slot = Some(slot);
        let su = scene_update(&self.scene, t);
        let (topic, schema) = (topics::scene(&self.fleet), self.schemas.scene.clone());
        self.both(&topic, &schema, encoded(&su), t);
    }

    fn on_event(&mut self, e: &EventMsg) {
        let t = e.t_end.unwrap_or(e.t_start);
        self.json(&self.keys.events(), e, t);
        let (topic, schema) = (topics::log(&self.fleet), self.schemas.log.clone());
        self.both(&topic, &schema, encoded(&event_log(e)), t);
    }

    /// A ppc message as JSON on its fleet key, to the live clients (the recorder has its own).
    fn json<T: Serialize>(&self, topic: &str, m: &T, t: f64) {
        if let Some(live) = &self.out.live {
            if let Ok(bytes) = serde_json::to_vec(m) {
                live.send(topic, &bytes, run_ns(t));
            }
        }
    }

    /// A 3D message to the live clients and the recording.
    fn both(&mut self, topic: &str, schema: &Arc<EncodedSchema>, bytes: Vec<u8>, t: f64) {
        if let Some(live) = &self.out.live {
            live.send(topic, &bytes, run_ns(t));
        }
        if let Some(rec) = &self.out.record {
            rec.offer_encoded(topic, schema, bytes, run_ns(t));
        }
        self.sent += 1;
    }
}
