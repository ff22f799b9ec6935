//! Duplicate ticks among messages made here and in files written by [`super::test_files`].

use super::test_files::{write, Layout};
use super::*;
use crate::record::read_recording;

/// A JSON message on `topic`.
fn msg(topic: &str, json: &str) -> RecordedMessage {
    RecordedMessage {
        topic: topic.to_string(),
        schema_name: String::new(),
        schema: Vec::new(),
        schema_encoding: "jsonschema".into(),
        message_encoding: "json".into(),
        log_time: 0,
        publish_time: 0,
        data: json.as_bytes().to_vec(),
    }
}

fn dup(robot: &str, kind: RobotLeaf, seq: u64, copies: u64) -> Duplicate {
    Duplicate {
        robot: robot.into(),
        kind,
        seq,
        copies,
    }
}

#[test]
fn ticks_held_more_than_once_are_reported_with_their_copies_sorted() {
    let state = |r: &str, seq: &str| msg(&format!("ppc/f/robot/{r}/state"), seq);
    let mut m = vec![
        state("b", r#"{"seq":3}"#),
        msg("ppc/f/robot/b/telemetry", r#"{"robot":"b","seq":4}"#),
        state("a", r#"{"seq":2}"#),
        msg("ppc/f/robot/b/telemetry", r#"{"robot":"b","seq":4}"#),
        state("b", r#"{"seq":3,"x":[1.0]}"#),
        msg("ppc/f/robot/a/cmd", r#"{"seq":2}"#),
        state("a", r#"{"seq":1}"#),
        msg("ppc/f/robot/b/telemetry", r#"{"seq":4}"#),
        state("a", r#"{"seq":2}"#),
        msg("ppc/f/robot/a/cmd", r#"{"seq":2}"#),
    ];
    // not ticks: no integer seq, not a per-robot key, not JSON, not a key chunk
    m.extend([
        state("a", r#"{"seq":1.5}"#),
        state("a", r#"{"seq":-1}"#),
        state("a", r#"{"t":1}"#),
        state("a", r#"{"seq":"1"}"#),
        state("a", "not json"),
        msg("ppc/f/events", r#"{"seq":1}"#),
        msg("ppc/f/events", r#"{"seq":1}"#),
        msg("ppc/f/robot/a b/state", r#"{"seq":1}"#),
        msg("ppc/f/robot/a b/state", r#"{"seq":1}"#),
    ]);
    let mut pb = state("a", r#"{"seq":1}"#);
    pb.message_encoding = "protobuf".into();
    m.push(pb);
    assert_eq!(
        duplicates(&m),
        [
            dup("a", RobotLeaf::Cmd, 2, 2),
            dup("a", RobotLeaf::State, 2, 2),
            dup("b", RobotLeaf::State, 3, 2),
            dup("b", RobotLeaf::Telemetry, 4, 3),
        ]
    );
}

#[test]
fn a_clean_set_reports_none_and_no_line() {
    let m: Vec<_> = (0..5)
        .flat_map(|k| {
            let seq = format!(r#"{{"seq":{k}}}"#);
            ["state", "cmd", "telemetry"].map(|l| msg(&format!("ppc/f/robot/a/{l}"), &seq))
        })
        .collect();
    assert_eq!(duplicates(&m), []);
    assert_eq!(summary_line(&duplicates(&m)), None);
}

#[test]
fn fleets_are_counted_apart_and_duplicates_in_reads_one() {
    let m = [
        msg("ppc/f/robot/a/state", r#"{"seq":1}"#),
        msg("ppc/g/robot/a/state", r#"{"seq":1}"#),
        msg("ppc/g/robot/a/state", r#"{"seq":1}"#),
    ];
    let g = [dup("a", RobotLeaf::State, 1, 2)];
    assert_eq!(duplicates(&m), g);
    assert_eq!(duplicates_in("g", &m), g);
    assert_eq!(duplicates_in("f", &m), []);
}

#[test]
fn the_summary_line_names_five_ticks_then_how_many_more() {
    let one = [dup("arm-0", RobotLeaf::State, 512, 2)];
    assert_eq!(
        summary_line(&one).as_deref(),
        Some("arm-0: state seq 512 recorded 2 times (1 tick recorded more than once)")
    );
    let seven: Vec<_> = (0..7).map(|k| dup("a", RobotLeaf::Cmd, k, 3)).collect();
    let line = summary_line(&seven).expect("a line");
    assert!(
        line.starts_with("a: cmd seq 0 recorded 3 times; a: cmd seq 1 recorded 3 times;"),
        "{line}"
    );
    assert!(
        line.contains("a: cmd seq 4 recorded 3 times; and 2 more"),
        "{line}"
    );
    assert!(!line.contains("seq 5"), "{line}");
    assert!(
        line.ends_with("(7 ticks recorded more than once)"),
        "{line}"
    );
    assert!(!line.contains('\n'));
}

#[test]
fn the_json_fields_are_robot_kind_seq_copies() {
    let d = dup("arm-0", RobotLeaf::Telemetry, 7, 2);
    let text = serde_json::to_string(&d).expect("serializes");
    assert_eq!(
        text,
        r#"{"robot":"arm-0","kind":"telemetry","seq":7,"copies":2}"#
    );
    assert_eq!(serde_json::from_str::<Duplicate>(&text).expect("reads"), d);
    let bad = r#"{"robot":"a","kind":"events","seq":1,"copies":2}"#;
    assert!(serde_json::from_str::<Duplicate>(bad).is_err());
}

/// A temp file path for `tag`.
fn file(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ppc-dups-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join("run.mcap")
}

#[test]
fn a_state_recorded_twice_in_a_file_is_reported_per_robot_and_batched() {
    for layout in [Layout::PerRobot, Layout::Batched] {
        let path = file(&format!("{layout:?}"));
        let w = write(&path, layout, Some((1, 7)));
        let rec = read_recording(&path).expect("reads");
        let want = [dup(&w.robots[1].id, RobotLeaf::State, 7, 2)];
        assert_eq!(duplicates_in(&w.fleet, &rec.messages), want, "{layout:?}");
        assert_eq!(duplicates(&rec.messages), want, "{layout:?}");
        let _ = std::fs::remove_dir_all(path.parent().expect("folder"));
    }
}

#[test]
fn a_clean_file_reports_none() {
    for layout in [Layout::PerRobot, Layout::Batched] {
        let path = file(&format!("clean-{layout:?}"));
        let w = write(&path, layout, None);
        let rec = read_recording(&path).expect("reads");
        assert!(rec.messages.len() > 40, "{}", rec.messages.len());
        assert_eq!(duplicates_in(&w.fleet, &rec.messages), [], "{layout:?}");
        let _ = std::fs::remove_dir_all(path.parent().expect("folder"));
    }
}
