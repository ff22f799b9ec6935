//! Small recordings for the tests of the readers' duplicate reports, written with the `mcap`
//! crate directly (the recorder itself records each tick once): the embedded demo fleet's
//! first two robots, [`TICKS`] ticks of state and command each, with the metadata
//! `analyze` needs, per-robot or batched, optionally with one state recorded twice.

use std::collections::BTreeMap;
use std::path::Path;

use protocol::keys::{self, RobotLeaf};
use protocol::{CmdBatchMsg, CmdMsg, RobotConfig, StateBatchMsg, StateMsg, WireMessage};

use crate::analyze::meta;
use crate::record::schema::Kind;

/// Ticks per robot.
pub(crate) const TICKS: u64 = 20;

/// How the ticks are recorded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Layout {
    /// One message per robot and tick on `robot/<id>/{state,cmd}`.
    PerRobot,
    /// One batch per tick on `batch/p/state` and `batch/p/cmd/c`.
    Batched,
}

/// The fleet recorded: its name and robots.
pub(crate) struct Written {
    /// The fleet name.
    pub fleet: String,
    /// The robots' configs.
    pub robots: Vec<RobotConfig>,
}

/// Writes the recording `path` in `layout`; `resend` = (robot index, seq): that robot's
/// state at that tick recorded twice (per robot: the same message again on its key, as a
/// lockstep re-send; batched: the tick's batch naming the robot twice).
pub(crate) fn write(path: &Path, layout: Layout, resend: Option<(usize, u64)>) -> Written {
    let fleet = crate::fleet::Fleet::default_fleet().expect("embedded fleet");
    let robots: Vec<RobotConfig> = fleet.robots.iter().take(2).cloned().collect();
    let name = fleet.name().to_string();
    let mut w = Mcap::create(path, &name, &robots);
    for k in 0..TICKS {
        let mut states: Vec<StateMsg> = Vec::new();
        for (r, cfg) in robots.iter().enumerate() {
            states.push(state(cfg, k));
            if resend == Some((r, k)) {
                states.push(state(cfg, k));
            }
        }
        let cmds: Vec<CmdMsg> = robots.iter().map(|c| cmd(c, k)).collect();
        let t = k as f64 * robots[0].run.dt;
        match layout {
            Layout::PerRobot => {
                for s in &states {
                    let key = keys::robot_key(&name, &s.robot, RobotLeaf::State);
                    w.message(&key, Kind::State, t, s);
                }
                for c in &cmds {
                    let key = keys::robot_key(&name, &c.robot, RobotLeaf::Cmd);
                    w.message(&key, Kind::Cmd, t, c);
                }
            }
            Layout::Batched => {
                let node = "p".to_string();
                let sb = StateBatchMsg { node, states };
                w.message(
                    &format!("ppc/{name}/batch/p/state"),
                    Kind::StateBatch,
                    t,
                    &sb,
                );
                let node = "c".to_string();
                let cb = CmdBatchMsg { node, cmds };
                w.message(&format!("ppc/{name}/batch/p/cmd/c"), Kind::CmdBatch, t, &cb);
            }
        }
    }
    w.finish();
    Written {
        fleet: name,
        robots,
    }
}

/// Robot `cfg`'s state at tick `k`: resting at x0.
fn state(cfg: &RobotConfig, k: u64) -> StateMsg {
    let x = cfg.x0.clone().unwrap_or_else(|| vec![0.0; cfg.dof()]);
    let n = x.len();
    StateMsg {
        robot: cfg.id.clone(),
        run_id: 1,
        seq: k,
        t: k as f64 * cfg.run.dt,
        x,
        v: vec![0.0; n],
        d: vec![0.0; n],
        u_applied: vec![0.0; n],
        deadline_misses: 0,
        clamps: 0,
        rtt_ns: 400_000,
        late_rtt_ns: 0,
        tick_late_ns: 0,
    }
}

/// Robot `cfg`'s command answering tick `k`: zero.
fn cmd(cfg: &RobotConfig, k: u64) -> CmdMsg {
    CmdMsg {
        robot: cfg.id.clone(),
        run_id: 1,
        seq: k,
        t: k as f64 * cfg.run.dt,
        u: vec![0.0; cfg.dof()],
    }
}

/// An MCAP file being written, as the recorder lays it out (metadata first, JSON messages
/// with the kinds' schema names and JSON Schemas).
struct Mcap {
    w: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    sequence: u32,
}

impl Mcap {
    fn create(path: &Path, fleet: &str, robots: &[RobotConfig]) -> Mcap {
        let file = std::fs::File::create(path).expect("create");
        let mut w = mcap::WriteOptions::new()
            .create(std::io::BufWriter::new(file))
            .expect("writer");
        let fleet_meta = BTreeMap::from([
            ("name".to_string(), fleet.to_string()),
            ("run_id".to_string(), "1".to_string()),
            ("mode".to_string(), "lockstep".to_string()),
        ]);
        let configs = robots
            .iter()
            .map(|c| {
                (
                    c.id.clone(),
                    String::from_utf8_lossy(&c.encode()).to_string(),
                )
            })
            .collect();
        for (name, metadata) in [(meta::FLEET, fleet_meta), (meta::ROBOTS, configs)] {
            let name = name.to_string();
            w.write_metadata(&mcap::records::Metadata { name, metadata })
                .expect("metadata");
        }
        Mcap { w, sequence: 0 }
    }

    /// Writes `msg` (of type `kind`, run time `t`) as JSON on `topic`.
    fn message<T: serde::Serialize>(&mut self, topic: &str, kind: Kind, t: f64, msg: &T) {
        let schema = serde_json::to_vec(&kind.json_schema()).expect("schema JSON");
        let sid = self
            .w
            .add_schema(&kind.schema_name(), "jsonschema", &schema)
            .expect("schema");
        let cid = self
            .w
            .add_channel(sid, topic, "json", &BTreeMap::new())
            .expect("channel");
        let log_time = (t * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: self.sequence,
            log_time,
            publish_time: 1_700_000_000_000_000_000 + log_time,
        };
        self.sequence += 1;
        let data = serde_json::to_vec(msg).expect("message JSON");
        self.w
            .write_to_known_channel(&header, &data)
            .expect("message");
    }

    fn finish(mut self) {
        self.w.finish().expect("finish");
    }
}
