//! The export of small files written here: per-robot lines equal to their channels' messages,
//! a batch split per robot, split files read as one run, other channels skipped; a state
//! recorded twice kept twice and listed in `duplicates.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::*;
use crate::record::duplicates::test_files::{self, Layout, TICKS};
use crate::record::schema::Kind;

/// A fresh folder under the system's temp dir.
fn dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ppc-export-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Writes `messages` (topic, schema name, message encoding, data) into the MCAP `path` with
/// the fleet metadata of fleet `f` and robots `a`, `b`.
fn write(path: &Path, messages: &[(&str, String, &str, Vec<u8>)]) {
    let file = std::fs::File::create(path).expect("create");
    let mut w = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(file))
        .expect("writer");
    let fleet = BTreeMap::from([("name".to_string(), "f".to_string())]);
    let robots = BTreeMap::from([
        ("a".to_string(), "{}".to_string()),
        ("b".to_string(), "{}".to_string()),
    ]);
    for (name, metadata) in [(meta::FLEET, fleet), (meta::ROBOTS, robots)] {
        let name = name.to_string();
        w.write_metadata(&mcap::records::Metadata { name, metadata })
            .expect("metadata");
    }
    for (i, (topic, schema, encoding, data)) in messages.iter().enumerate() {
        let sid = w.add_schema(schema, "jsonschema", b"{}").expect("schema");
        let cid = w
            .add_channel(sid, topic, encoding, &BTreeMap::new())
            .expect("channel");
        let header = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: i as u32,
            log_time: i as u64,
            publish_time: i as u64,
        };
        w.write_to_known_channel(&header, data).expect("message");
    }
    w.finish().expect("finish");
}

fn state(robot: &str, seq: u64, x: f64) -> serde_json::Value {
    serde_json::json!({"robot": robot, "run_id": 1, "seq": seq, "t": seq as f64 * 1e-3, "x": [x]})
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect()
}

#[test]
fn a_batched_split_run_exports_per_robot_lines_in_file_order() {
    let d = dir("batched");
    let st = Kind::State.schema_name();
    let batch =
        serde_json::json!({"node": "p", "states": [state("a", 1, 0.25), state("b", 1, -1e-300)]});
    let pretty = serde_json::to_vec_pretty(&state("a", 2, 0.1 + 0.2)).unwrap();
    write(
        &d.join("run.mcap"),
        &[
            (
                "ppc/f/robot/a/state",
                st.clone(),
                "json",
                serde_json::to_vec(&state("a", 0, 1.0)).unwrap(),
            ),
            (
                "ppc/f/batch/p/state",
                Kind::StateBatch.schema_name(),
                "json",
                serde_json::to_vec(&batch).unwrap(),
            ),
            (
                "ppc/f/viz/scene",
                "foxglove.SceneUpdate".into(),
                "protobuf",
                vec![1, 2, 3],
            ),
            (
                "ppc/f/robot/a/cmd",
                Kind::Cmd.schema_name(),
                "json",
                b"not json".to_vec(),
            ),
        ],
    );
    write(
        &d.join("run.1.mcap"),
        &[
            ("ppc/f/robot/a/state", st.clone(), "json", pretty),
            (
                "ppc/f/events",
                Kind::Event.schema_name(),
                "json",
                br#"{"kind":"funnel-x"}"#.to_vec(),
            ),
            (
                "ppc/g/robot/a/state",
                st,
                "json",
                serde_json::to_vec(&state("a", 9, 9.0)).unwrap(),
            ),
        ],
    );
    let out = d.join("export");
    let r = export(&d, &out).expect("export");
    assert_eq!(r.files, [d.join("run.mcap"), d.join("run.1.mcap")]);
    assert_eq!((r.batches, r.skipped, r.events), (1, 3, 1));
    let a = RobotCounts {
        state: 3,
        cmd: 0,
        telemetry: 0,
    };
    let b = RobotCounts {
        state: 1,
        cmd: 0,
        telemetry: 0,
    };
    assert_eq!(r.robots, BTreeMap::from([("a".into(), a), ("b".into(), b)]));
    let xs: Vec<_> = lines(&out.join("a/state.jsonl"))
        .iter()
        .map(|l| l["x"][0].clone())
        .collect();
    assert_eq!(
        xs,
        [
            serde_json::json!(1.0),
            serde_json::json!(0.25),
            serde_json::json!(0.1 + 0.2)
        ]
    );
    assert_eq!(lines(&out.join("b/state.jsonl")), [state("b", 1, -1e-300)]);
    assert_eq!(
        std::fs::read_to_string(out.join("b/cmd.jsonl")).unwrap(),
        ""
    );
    assert_eq!(lines(&out.join("events.jsonl")).len(), 1);
    let m: BTreeMap<String, BTreeMap<String, String>> =
        serde_json::from_slice(&std::fs::read(out.join("metadata.json")).unwrap()).unwrap();
    assert_eq!(m[meta::FLEET]["name"], "f");
    assert!(
        r.line().contains("a state 3 cmd 0 telemetry 0, b state 1"),
        "{}",
        r.line()
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_missing_file_is_an_error_naming_it() {
    let d = dir("missing");
    let e = export(&d.join("nope.mcap"), &d.join("out")).unwrap_err();
    assert!(e.to_string().contains("nope.mcap"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `duplicates.json` of the export folder `out`, read back.
fn duplicates_json(out: &Path) -> Vec<Duplicate> {
    let f = out.join("duplicates.json");
    let text = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    serde_json::from_slice(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()))
}

#[test]
fn a_state_recorded_twice_is_kept_twice_and_listed_in_duplicates_json() {
    for layout in [Layout::PerRobot, Layout::Batched] {
        let d = dir(&format!("dup-{layout:?}"));
        let w = test_files::write(&d.join("run.mcap"), layout, Some((1, 3)));
        let out = d.join("export");
        let r = export(&d, &out).expect("export");
        let robot = &w.robots[1].id;
        let want = [Duplicate {
            robot: robot.clone(),
            kind: RobotLeaf::State,
            seq: 3,
            copies: 2,
        }];
        assert_eq!(r.duplicates, want, "{layout:?}");
        assert_eq!(duplicates_json(&out), want, "{layout:?}");
        let seqs: Vec<u64> = lines(&out.join(robot).join("state.jsonl"))
            .iter()
            .filter_map(|l| l["seq"].as_u64())
            .collect();
        let mut recorded: Vec<u64> = (0..TICKS).collect();
        recorded.insert(4, 3);
        assert_eq!(seqs, recorded, "{layout:?}: every copy, in file order");
        assert_eq!(r.robots[robot].cmd, TICKS, "{layout:?}");
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn a_clean_export_writes_an_empty_duplicates_json() {
    for layout in [Layout::PerRobot, Layout::Batched] {
        let d = dir(&format!("clean-{layout:?}"));
        test_files::write(&d.join("run.mcap"), layout, None);
        let out = d.join("export");
        let r = export(&d, &out).expect("export");
        assert_eq!(r.duplicates, [], "{layout:?}");
        let text = std::fs::read_to_string(out.join("duplicates.json")).expect("written");
        assert_eq!(text, "[]", "{layout:?}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
