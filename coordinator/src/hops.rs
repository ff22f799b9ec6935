//! The loop's latency budget hop by hop, from the trace files of plant-sim and controller
//! (`--trace`, [`node_runtime::trace`]): marks joined by (robot, tick), each hop's duration
//! pooled over robots and ticks.
//!
//! Hops of a loop through a controller process: state build + encode + put, state transport
//! (put returned → controller callback), law (callback → command ready, decoding included),
//! command put, command transport (put returned → plant callback), and the wait until the
//! tick that applies it. A law in the plant's process has only build + law and the wait.
//! A hop whose end mark is earlier than its start (an express put may deliver before it
//! returns) counts as 0.

use std::collections::HashMap;
use std::path::Path;

use node_runtime::trace::Stage;

use crate::summary::Percentiles;

/// Why a trace could not be read.
#[derive(Debug, thiserror::Error)]
pub enum HopsError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What failed.
        source: std::io::Error,
    },
    /// A line is not `robot,seq,stage,t_ns`.
    #[error("{path}:{line}: not robot,seq,stage,t_ns: {text:?}")]
    Line {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
    },
}

/// The hops, in loop order: (name, from, to).
pub const HOPS: [(&str, Stage, Stage); 8] = [
    ("state build+encode+put", Stage::StateBuilt, Stage::StatePut),
    ("state transport", Stage::StatePut, Stage::StateRx),
    ("decode+law", Stage::StateRx, Stage::LawDone),
    ("law (in plant)", Stage::StateBuilt, Stage::LawDone),
    ("cmd encode+put", Stage::LawDone, Stage::CmdPut),
    ("cmd transport", Stage::CmdPut, Stage::CmdRx),
    ("wait for the tick", Stage::CmdRx, Stage::Applied),
    (
        "wait for the tick (in plant)",
        Stage::LawDone,
        Stage::Applied,
    ),
];

/// Marks by (robot, seq): each stage's time (ns).
pub type Marks = HashMap<(String, u64), [Option<u64>; 7]>;

/// Reads a trace CSV into `marks` (the first mark of a stage wins: a lockstep re-send's
/// second state is not a new tick).
pub fn read_into(path: &Path, marks: &mut Marks) -> Result<(), HopsError> {
    let text = std::fs::read_to_string(path).map_err(|source| HopsError::Io {
        path: path.display().to_string(),
        source,
    })?;
    for (i, line) in text.lines().enumerate().skip(1) {
        let bad = || HopsError::Line {
            path: path.display().to_string(),
            line: i + 1,
            text: line.to_string(),
        };
        let f: Vec<&str> = line.split(',').collect();
        let [robot, seq, stage, t] = f[..] else {
            return Err(bad());
        };
        let seq: u64 = seq.parse().map_err(|_| bad())?;
        let t: u64 = t.parse().map_err(|_| bad())?;
        let stage = Stage::parse(stage).ok_or_else(bad)?;
        let idx = Stage::ALL.iter().position(|s| *s == stage).unwrap_or(0);
        let slot = &mut marks.entry((robot.to_string(), seq)).or_default()[idx];
        slot.get_or_insert(t);
    }
    Ok(())
}

/// One hop's figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Hop {
    /// Its name.
    pub name: &'static str,
    /// Percentiles of its duration.
    pub percentiles: Percentiles,
}

/// Every hop with at least one sample, and the whole loop (state built → command applied).
pub fn hops(marks: &Marks) -> Vec<Hop> {
    let at = |st: Stage| Stage::ALL.iter().position(|s| *s == st).unwrap_or(0);
    let mut out = Vec::new();
    for (name, from, to) in HOPS {
        // the in-plant hops only where there was no controller process in between
        let in_plant_hop = name.contains("in plant");
        let d: Vec<u64> = marks
            .values()
            .filter(|m| m[at(Stage::StateRx)].is_none() == in_plant_hop)
            .filter_map(|m| Some(m[at(to)]?.saturating_sub(m[at(from)]?)))
            .collect();
        if let Some(p) = Percentiles::of(&d) {
            out.push(Hop {
                name,
                percentiles: p,
            });
        }
    }
    let whole: Vec<u64> = marks
        .values()
        .filter_map(|m| Some(m[at(Stage::Applied)]?.saturating_sub(m[at(Stage::StateBuilt)]?)))
        .collect();
    if let Some(p) = Percentiles::of(&whole) {
        out.push(Hop {
            name: "whole loop: state built → command applied",
            percentiles: p,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hops_join_two_files_by_robot_and_tick() {
        let dir = std::env::temp_dir().join(format!("hops-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let plant = dir.join("plant.csv");
        let ctl = dir.join("ctl.csv");
        std::fs::write(
            &plant,
            "robot,seq,stage,t_ns\na,1,state_built,1000\na,1,state_put,3000\na,1,cmd_rx,20000\na,1,applied,1000000\n\
             a,1,state_built,9999999\n",
        )
        .unwrap();
        std::fs::write(
            &ctl,
            "robot,seq,stage,t_ns\na,1,state_rx,10000\na,1,law_done,11000\na,1,cmd_put,15000\n",
        )
        .unwrap();
        let mut m = Marks::new();
        read_into(&plant, &mut m).unwrap();
        read_into(&ctl, &mut m).unwrap();
        let h = hops(&m);
        let get = |n: &str| h.iter().find(|x| x.name == n).unwrap().percentiles.p50_us;
        assert_eq!(get("state build+encode+put"), 2.0);
        assert_eq!(get("state transport"), 7.0);
        assert_eq!(get("decode+law"), 1.0);
        assert_eq!(get("cmd encode+put"), 4.0);
        assert_eq!(get("cmd transport"), 5.0);
        assert_eq!(get("wait for the tick"), 980.0);
        assert_eq!(get("whole loop: state built → command applied"), 999.0);
        assert!(h.iter().all(|x| !x.name.contains("in plant")));
        std::fs::write(&ctl, "robot,seq,stage,t_ns\na,x,law_done,1\n").unwrap();
        let e = read_into(&ctl, &mut m).unwrap_err().to_string();
        assert!(e.contains("ctl.csv:2"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
