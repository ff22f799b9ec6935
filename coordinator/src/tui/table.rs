//! The per-robot table: one [`RobotRow`] per robot, drawn as a ratatui table
//! ([`robot_table`]) or as text ([`text_table`]).

use ratatui::layout::Constraint;
use ratatui::style::{Modifier, Style};
use ratatui::widgets::{Row, Table};

use crate::summary::RobotStats;

/// The column titles.
pub const HEADER: [&str; 6] = [
    "robot",
    "t (s)",
    "worst |e|/rho",
    "saturated %",
    "misses",
    "events",
];

/// The column widths (characters).
const WIDTHS: [u16; 6] = [16, 9, 13, 11, 8, 7];

/// One robot's figures so far.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRow {
    /// The robot's id.
    pub robot: String,
    /// Its last tick's time (s).
    pub t: f64,
    /// max(|e_x|/ρ_x, |e_v|/ρ_v) so far.
    pub worst_ratio: f64,
    /// Share of commands at the input bound (%).
    pub saturation_pct: f64,
    /// Deadline misses.
    pub misses: u64,
    /// Monitor events (intervals opened).
    pub events: u64,
}

impl RobotRow {
    /// The row of `st` in a run of tick `dt`, `saturation` (0 to 1) its saturation share.
    pub fn of_stats(st: &RobotStats, dt: f64, saturation: f64) -> RobotRow {
        RobotRow {
            robot: st.robot.clone(),
            t: st.last_seq.unwrap_or(0) as f64 * dt,
            worst_ratio: st.worst_ex_ratio.max(st.worst_ev_ratio),
            saturation_pct: 100.0 * saturation,
            misses: st.deadline_misses,
            events: st.events.values().sum(),
        }
    }

    /// The cells, formatted.
    pub fn cells(&self) -> [String; 6] {
        [
            self.robot.clone(),
            format!("{:.2}", self.t),
            format!("{:.4}", self.worst_ratio),
            format!("{:.1}", self.saturation_pct),
            self.misses.to_string(),
            self.events.to_string(),
        ]
    }
}

/// The rows sorted worst first (by |e|/ρ, then by id), at most `n`.
pub fn worst_first(rows: &[RobotRow], n: usize) -> Vec<RobotRow> {
    let mut v = rows.to_vec();
    v.sort_by(|a, b| {
        b.worst_ratio
            .total_cmp(&a.worst_ratio)
            .then_with(|| a.robot.cmp(&b.robot))
    });
    v.truncate(n);
    v
}

/// A ratatui table of `rows` with its header (one line each).
pub fn robot_table(rows: &[RobotRow]) -> Table<'static> {
    let header = Row::new(HEADER).style(Style::new().add_modifier(Modifier::BOLD));
    let body = rows.iter().map(|r| Row::new(r.cells()));
    Table::new(body, WIDTHS.map(Constraint::Length)).header(header)
}

/// The table as text, one line per robot under the header.
pub fn text_table(rows: &[RobotRow]) -> String {
    let line = |cells: &[String]| {
        let mut s = String::new();
        for (i, (c, w)) in cells.iter().zip(WIDTHS).enumerate() {
            if i == 0 {
                s += &format!("{c:<w$} ", w = w as usize);
            } else {
                s += &format!("{c:>w$} ", w = w as usize);
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = line(&HEADER.map(String::from));
    for r in rows {
        out += &line(&r.cells());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(robot: &str, worst: f64) -> RobotRow {
        RobotRow {
            robot: robot.into(),
            t: 1.5,
            worst_ratio: worst,
            saturation_pct: 12.5,
            misses: 3,
            events: 2,
        }
    }

    #[test]
    fn the_worst_come_first_and_ties_go_by_id() {
        let rows = [row("b", 0.5), row("a", 0.9), row("c", 0.5), row("d", 0.1)];
        let w: Vec<String> = worst_first(&rows, 3).into_iter().map(|r| r.robot).collect();
        assert_eq!(w, ["a", "b", "c"]);
    }

    #[test]
    fn the_text_table_has_a_header_and_a_line_per_robot() {
        let t = text_table(&[row("arm-0", 0.25), row("omni-1", 0.5)]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3, "{t}");
        assert!(lines[0].starts_with("robot") && lines[0].contains("worst |e|/rho"));
        assert!(
            lines[1].starts_with("arm-0") && lines[1].contains("0.2500"),
            "{t}"
        );
        assert!(lines[2].contains("12.5") && lines[2].ends_with(" 2"), "{t}");
    }
}
