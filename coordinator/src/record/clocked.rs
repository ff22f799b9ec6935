//! The recorder's writer driven by a clock the caller gives: what the writer thread does
//! (chunk flushes every [`FLUSH_EVERY`](super::writer::FLUSH_EVERY), splits by size or
//! duration), without its thread, queue or wall clock, so hours of recording are written as
//! fast as the CPU allows. [`write_load`] writes a synthetic fleet's traffic through it (the
//! `recorder-memory` bench measures the writer's memory with it; tests check the split
//! files with it).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use node_runtime::ZenohCodec;
use protocol::{CmdMsg, RobotLeaf, StateMsg, TelemetryMsg, WireMessage};

use super::schema::Kind;
use super::writer::{Item, What, WriterTotals, Writing};
use super::{ChannelCounts, RecordError, RecordStats, RecorderOptions};

/// A recording written on the caller's clock.
pub struct ClockedWriter {
    w: Writing,
    totals: WriterTotals,
    fleet: String,
    received: BTreeMap<String, u64>,
}

impl ClockedWriter {
    /// Opens `path` (split files get `.1`, `.2`, …) at time zero.
    pub fn create(
        path: &Path,
        fleet: &str,
        opts: RecorderOptions,
    ) -> Result<ClockedWriter, RecordError> {
        Ok(ClockedWriter {
            w: Writing::create(path, opts, Duration::ZERO)?,
            totals: WriterTotals::default(),
            fleet: fleet.to_string(),
            received: BTreeMap::new(),
        })
    }

    /// Writes one wire payload of a fleet key at `now` (time since the start), received at
    /// Unix time `received_ns`; a key the recorder does not record is counted and skipped.
    pub fn write_wire(
        &mut self,
        now: Duration,
        key: &str,
        encoding: &zenoh::bytes::Encoding,
        bytes: Vec<u8>,
        received_ns: u64,
    ) -> Result<(), RecordError> {
        *self.received.entry(key.to_string()).or_default() += 1;
        let Some(kind) = Kind::of_key(&self.fleet, key) else {
            return Ok(());
        };
        self.w.flush_if_due(now)?;
        let item = Item {
            what: What::Wire(kind),
            key: key.to_string(),
            encoding: encoding.clone(),
            bytes,
            received_ns,
        };
        self.w.write(item, now, &mut self.totals)
    }

    /// Files finished so far.
    pub fn files_finished(&self) -> usize {
        self.totals.files.len()
    }

    /// Finishes the last file and returns the counts (nothing is ever dropped here).
    pub fn finish(mut self) -> Result<RecordStats, RecordError> {
        self.w.close(&mut self.totals)?;
        let channels = self
            .received
            .iter()
            .map(|(k, n)| {
                let c = ChannelCounts {
                    received: *n,
                    written: self.totals.written.get(k).copied().unwrap_or(0),
                    rejected: self.totals.rejected.get(k).copied().unwrap_or(0),
                    ..ChannelCounts::default()
                };
                (k.clone(), c)
            })
            .collect();
        Ok(RecordStats {
            files: self.totals.files,
            channels,
            completeness: None,
        })
    }
}

/// A synthetic fleet's traffic: per robot a state, a command and a telemetry message every
/// tick on its per-robot keys (the demo: 5 robots at 1 kHz, 15 000 messages/s).
#[derive(Debug, Clone)]
pub struct Load {
    /// Fleet name (the keys' `ppc/<fleet>/…`).
    pub fleet: String,
    /// Robots.
    pub robots: usize,
    /// Ticks per second.
    pub rate_hz: f64,
    /// Joints per robot (the vectors' length).
    pub dof: usize,
}

impl Load {
    /// The three messages of robot `r` at tick `k`: (key, payload).
    fn messages(&self, r: usize, k: u64) -> [(String, Vec<u8>); 3] {
        let robot = format!("arm-{r}");
        let t = k as f64 / self.rate_hz;
        let x: Vec<f64> = (0..self.dof).map(|j| (t + j as f64).sin()).collect();
        let key = |leaf| protocol::keys::robot_key(&self.fleet, &robot, leaf);
        let state = StateMsg {
            robot: robot.clone(),
            run_id: 1,
            seq: k,
            t,
            x: x.clone(),
            v: x.iter().map(|x| 0.5 * x).collect(),
            d: vec![0.0; self.dof],
            u_applied: x.clone(),
            deadline_misses: 0,
            clamps: 0,
            rtt_ns: 400_000,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        };
        let cmd = CmdMsg {
            robot: robot.clone(),
            run_id: 1,
            seq: k,
            t,
            u: x.clone(),
        };
        let tel = TelemetryMsg {
            robot: robot.clone(),
            run_id: 1,
            seq: k,
            t,
            x_ref: x.clone(),
            v_ref: x.clone(),
            e_x: x.clone(),
            rho_x: x.clone(),
            e_v: x.clone(),
            rho_v: x.clone(),
            v_r: x.clone(),
            u: x,
            fault: None,
            ref_stale: false,
            compute_ns: 20_000,
        };
        [
            (key(RobotLeaf::State), state.encode()),
            (key(RobotLeaf::Cmd), cmd.encode()),
            (key(RobotLeaf::Telemetry), tel.encode()),
        ]
    }
}

/// Writes `duration` of `load` into `path` through a [`ClockedWriter`] (simulated time: no
/// waiting), calling `sample(now, files finished)` every `every` of simulated time.
pub fn write_load(
    path: &Path,
    load: &Load,
    duration: Duration,
    opts: RecorderOptions,
    every: Duration,
    mut sample: impl FnMut(Duration, usize),
) -> Result<RecordStats, RecordError> {
    let mut w = ClockedWriter::create(path, &load.fleet, opts)?;
    let ticks = (duration.as_secs_f64() * load.rate_hz).round() as u64;
    let encodings = [
        StateMsg::encoding(),
        CmdMsg::encoding(),
        TelemetryMsg::encoding(),
    ];
    let mut next_sample = every;
    for k in 0..ticks {
        let now = Duration::from_secs_f64(k as f64 / load.rate_hz);
        if now >= next_sample {
            sample(now, w.files_finished());
            next_sample += every;
        }
        let received_ns = 1_700_000_000_000_000_000 + now.as_nanos() as u64;
        for r in 0..load.robots {
            for ((key, bytes), enc) in load.messages(r, k).into_iter().zip(&encodings) {
                w.write_wire(now, &key, enc, bytes, received_ns)?;
            }
        }
    }
    sample(duration, w.files_finished());
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::read_run;
    use crate::record::read_recording;

    /// Five simulated minutes with the default split policy: three finished files, each with
    /// its summary, read back by `read_run` as one run with every message of every channel,
    /// in order.
    #[test]
    fn the_default_split_writes_several_whole_files_read_as_one_run_with_nothing_lost() {
        let dir = std::env::temp_dir().join(format!("ppc-clocked-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let load = Load {
            fleet: "f".into(),
            robots: 2,
            rate_hz: 10.0,
            dof: 2,
        };
        let minute = Duration::from_secs(60);
        let opts = RecorderOptions::default();
        let stats = write_load(
            &dir.join("run.mcap"),
            &load,
            5 * minute,
            opts,
            minute,
            |_, _| {},
        )
        .unwrap();
        // 0-120 s, 120-240 s, 240-300 s
        assert_eq!(stats.files.len(), 3, "{:?}", stats.files);
        assert_eq!(stats.files[2], dir.join("run.2.mcap"));
        for f in &stats.files {
            let rec = read_recording(f).unwrap();
            assert!(
                rec.has_summary && rec.truncated.is_none(),
                "{}",
                f.display()
            );
            assert!(!rec.messages.is_empty(), "{}", f.display());
        }
        let (files, run) = read_run(&dir).unwrap();
        assert_eq!(files, stats.files);
        let ticks = 3000u64;
        assert_eq!(run.messages.len() as u64, 2 * 3 * ticks);
        let mut seqs: BTreeMap<String, Vec<u64>> = BTreeMap::new();
        for m in &run.messages {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let seq = v["seq"].as_u64().unwrap();
            seqs.entry(m.topic.clone()).or_default().push(seq);
        }
        assert_eq!(seqs.len(), 6, "{:?}", seqs.keys());
        for (topic, s) in &seqs {
            assert!(
                s.iter().copied().eq(0..ticks),
                "{topic}: not every tick, in order"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
