//! The live view: progress, the plain lines, and the inline view drawn on ratatui's test
//! backend (a screen of cells): the worst N robots when they outnumber its lines, lines
//! printed above it.

use super::*;
use ratatui::backend::TestBackend;

#[test]
fn progress_is_the_slowest_robots() {
    let p = Progress::of([Some(500), Some(250), Some(1000)].into_iter(), 1000, 0.001);
    assert_eq!(p.pct, 25);
    assert!((p.t - 0.25).abs() < 1e-12);
    let p = Progress::of([Some(900), None].into_iter(), 1000, 0.001);
    assert_eq!(p.pct, 0, "a robot not heard from holds the fleet at 0");
    assert_eq!(Progress::of([Some(3)].into_iter(), 0, 0.01).pct, 100);
}

#[test]
fn the_bar_fills_by_thirtieths() {
    assert_eq!(bar(0), ".".repeat(30));
    assert_eq!(bar(100), "#".repeat(30));
    assert_eq!(bar(50), format!("{}{}", "#".repeat(15), ".".repeat(15)));
    let h = head(Progress { pct: 5, t: 0.5 }, 10.0, Mode::Lockstep);
    assert!(
        h.ends_with("]   5%  t = 0.50/10.00 s  mode Lockstep"),
        "{h}"
    );
}

/// The demo fleet's run settings and a fresh tracker per robot.
fn demo() -> (RunSettings, BTreeMap<String, RobotTracker>) {
    let fleet = crate::fleet::Fleet::default_fleet().expect("demo fleet");
    let trackers = fleet
        .robots
        .iter()
        .filter_map(|c| RobotTracker::new(c).map(|t| (c.id.clone(), t)))
        .collect();
    (fleet.manifest.run.clone(), trackers)
}

#[test]
fn off_a_terminal_a_line_is_printed_once_per_percent() {
    let (run, trackers) = demo();
    let mut v = LiveView::plain();
    assert!(!v.tty());
    let p = Progress { pct: 10, t: 1.0 };
    let line = v.plain_line(p, &run, &trackers).expect("first line");
    assert!(line.contains("deadline misses = 0"), "{line}");
    assert_eq!(v.plain_line(p, &run, &trackers), None);
    assert!(v
        .plain_line(Progress { pct: 11, t: 1.1 }, &run, &trackers)
        .is_some());
}

/// `n` robots, robot i with worst ratio i/100.
fn view_of(n: usize) -> ViewData {
    ViewData {
        head: head(Progress { pct: 40, t: 4.0 }, 10.0, Mode::Lockstep),
        rows: (0..n)
            .map(|i| RobotRow {
                robot: format!("arm-{i:02}"),
                t: 4.0,
                worst_ratio: i as f64 / 100.0,
                saturation_pct: 0.0,
                misses: 0,
                events: 0,
            })
            .collect(),
    }
}

/// The screen's lines, right-trimmed.
fn screen(t: &Terminal<TestBackend>) -> Vec<String> {
    let buf = t.backend().buffer();
    (0..buf.area.height)
        .map(|y| {
            (0..buf.area.width)
                .map(|x| buf[(x, y)].symbol())
                .collect::<String>()
                .trim_end()
                .to_string()
        })
        .collect()
}

fn inline(width: u16, height: u16, view: u16) -> Terminal<TestBackend> {
    Terminal::with_options(
        TestBackend::new(width, height),
        TerminalOptions {
            viewport: Viewport::Inline(view),
        },
    )
    .expect("test terminal")
}

#[test]
fn the_inline_view_shows_every_robot_when_they_fit() {
    let mut t = inline(100, 12, 6);
    t.draw_view(&view_of(4)).expect("drawn");
    let s = screen(&t);
    assert!(s[0].contains("40%  t = 4.00/10.00 s"), "{s:#?}");
    assert!(
        s[1].starts_with("robot") && s[1].contains("worst |e|/rho"),
        "{s:#?}"
    );
    for i in 0..4 {
        assert!(s[2 + i].starts_with(&format!("arm-{i:02}")), "{s:#?}");
    }
}

#[test]
fn robots_outnumbering_the_view_show_the_worst_and_a_count_of_the_rest() {
    let mut t = inline(100, 12, 10);
    t.draw_view(&view_of(20)).expect("drawn");
    let s = screen(&t);
    // head, header, 7 rows, the count line
    assert!(s[1].starts_with("robot"), "{s:#?}");
    let rows: Vec<&String> = s[2..9].iter().collect();
    for (k, r) in rows.iter().enumerate() {
        assert!(
            r.starts_with(&format!("arm-{:02}", 19 - k)),
            "worst first: {s:#?}"
        );
    }
    assert!(s[9].contains("13 more robots (the 7 worst"), "{s:#?}");
}

#[test]
fn lines_printed_above_the_view_leave_it_whole() {
    let mut t = inline(100, 12, 6);
    t.draw_view(&view_of(3)).expect("drawn");
    t.line_above("EVENT [Warning] arm-01: saturated")
        .expect("line");
    t.line_above("plant-0 | a node's log line").expect("line");
    t.draw_view(&view_of(3)).expect("redrawn");
    let s = screen(&t);
    let ev = s
        .iter()
        .position(|l| l.starts_with("EVENT [Warning] arm-01"));
    let log = s.iter().position(|l| l.starts_with("plant-0 | a node's"));
    let head = s.iter().position(|l| l.contains("40%  t = 4.00"));
    assert!(
        matches!((ev, log, head), (Some(a), Some(b), Some(c)) if a < b && b < c),
        "the lines above, in order, then the view: {s:#?}"
    );
    let h = head.unwrap_or(0);
    assert!(
        s[h + 1].starts_with("robot") && s[h + 4].starts_with("arm-02"),
        "{s:#?}"
    );
}
