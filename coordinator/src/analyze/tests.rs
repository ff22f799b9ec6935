//! `analyze` of files holding a state twice (per robot and batched): the tick is reported
//! once in `duplicates`, and the trackers count it once.

use super::*;
use crate::record::duplicates::test_files::{write, Layout, TICKS};
use crate::record::read_recording;
use protocol::keys::RobotLeaf;

/// The analysis of a file written in `layout` with `resend`, under the temp folder `tag`.
fn analysis(tag: &str, layout: Layout, resend: Option<(usize, u64)>) -> (Vec<String>, Analysis) {
    let d = std::env::temp_dir().join(format!("ppc-analyze-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    let path = d.join("run.mcap");
    let w = write(&path, layout, resend);
    let a = analyze(&read_recording(&path).expect("reads")).expect("analyses");
    let _ = std::fs::remove_dir_all(&d);
    (w.robots.into_iter().map(|r| r.id).collect(), a)
}

#[test]
fn a_state_recorded_twice_is_reported_and_counted_once() {
    for layout in [Layout::PerRobot, Layout::Batched] {
        let (ids, a) = analysis(&format!("dup-{layout:?}"), layout, Some((0, 5)));
        let want = Duplicate {
            robot: ids[0].clone(),
            kind: RobotLeaf::State,
            seq: 5,
            copies: 2,
        };
        assert_eq!(a.duplicates, [want], "{layout:?}");
        let ticks: Vec<_> = a
            .robots
            .iter()
            .map(|r| (r.ticks_seen, r.cmds_seen))
            .collect();
        assert_eq!(ticks, [(TICKS, TICKS), (TICKS, TICKS)], "{layout:?}");
    }
}

#[test]
fn a_clean_file_has_no_duplicates() {
    for layout in [Layout::PerRobot, Layout::Batched] {
        let (_, a) = analysis(&format!("clean-{layout:?}"), layout, None);
        assert_eq!(a.duplicates, [], "{layout:?}");
        assert!(a.robots.iter().all(|r| r.ticks_seen == TICKS), "{layout:?}");
    }
}
