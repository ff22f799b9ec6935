//! The run's live terminal view on stderr, on ratatui. On a terminal: an inline viewport
//! (ratatui's `Viewport::Inline`) with the progress head and the per-robot table
//! ([`crate::tui::table`]; the worst N when the robots outnumber its lines), and every other
//! line (events, the session's messages, the nodes' logs) printed above it through a
//! [`LineSink`]. Elsewhere: one progress line per percent, and the lines as they come.

use std::collections::BTreeMap;
use std::io::Stderr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use protocol::manifest::RunSettings;
use protocol::{EventMsg, Mode};
use ratatui::backend::{Backend, CrosstermBackend};
use ratatui::layout::{Constraint, Layout, Position};
use ratatui::text::Line;
use ratatui::widgets::{Paragraph, Wrap};
use ratatui::{Frame, Terminal, TerminalOptions, Viewport};

use crate::summary::RobotTracker;
use crate::tui::{robot_table, worst_first, RobotRow};

/// The fleet's progress: the slowest robot's tick, as a percentage and a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Percent of the run's ticks the slowest robot reached (100 for a run of no ticks).
    pub pct: i64,
    /// The slowest robot's time (s).
    pub t: f64,
}

impl Progress {
    /// The progress of the slowest of `last_seqs` (a robot with no state is at tick 0).
    pub fn of(last_seqs: impl Iterator<Item = Option<u64>>, ticks: u64, dt: f64) -> Progress {
        let min_seq = last_seqs.map(|s| s.unwrap_or(0)).min().unwrap_or(0);
        Progress {
            pct: (min_seq * 100).checked_div(ticks).unwrap_or(100) as i64,
            t: min_seq as f64 * dt,
        }
    }
}

/// `[####......]` of 30 characters for `pct` percent.
pub fn bar(pct: i64) -> String {
    (0..30)
        .map(|i| if i * 100 < pct * 30 { '#' } else { '.' })
        .collect()
}

/// The view's first line: bar, percent, time and mode.
pub fn head(p: Progress, duration: f64, mode: Mode) -> String {
    format!(
        "[{}] {:3}%  t = {:.2}/{duration:.2} s  mode {mode:?}",
        bar(p.pct),
        p.pct,
        p.t
    )
}

/// What the view shows: its head line and every robot's row.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewData {
    /// The progress line.
    pub head: String,
    /// One row per robot, in id order.
    pub rows: Vec<RobotRow>,
}

impl ViewData {
    /// The view of `trackers` at progress `p`.
    pub fn of(p: Progress, run: &RunSettings, trackers: &BTreeMap<String, RobotTracker>) -> Self {
        ViewData {
            head: head(p, run.duration, run.mode),
            rows: trackers
                .values()
                .map(|t| RobotRow::of_stats(&t.stats, run.dt, t.saturation_now()))
                .collect(),
        }
    }
}

/// Draws `view` into the frame: the head, then the table; when the robots outnumber the
/// table's lines, the worst of them (by |e|/ρ) and a last line saying how many are not shown.
pub fn render_view(frame: &mut Frame<'_>, view: &ViewData) {
    let [head, table] =
        Layout::vertical([Constraint::Length(1), Constraint::Fill(1)]).areas(frame.area());
    frame.render_widget(Line::raw(view.head.as_str()), head);
    let fit = table.height.saturating_sub(1) as usize;
    if view.rows.len() <= fit {
        frame.render_widget(robot_table(&view.rows), table);
        return;
    }
    let shown = fit.saturating_sub(1);
    let [rows, foot] = Layout::vertical([Constraint::Fill(1), Constraint::Length(1)]).areas(table);
    frame.render_widget(robot_table(&worst_first(&view.rows, shown)), rows);
    let more = format!(
        "  ... {} more robots (the {shown} worst by |e|/rho shown; `ppc top` scrolls all)",
        view.rows.len() - shown
    );
    frame.render_widget(Line::raw(more), foot);
}

/// An inline terminal the view draws on and prints lines above.
pub trait InlineTerm: Send {
    /// Prints `line` (wrapped to the width) above the view.
    fn line_above(&mut self, line: &str) -> std::io::Result<()>;
    /// Redraws the view.
    fn draw_view(&mut self, view: &ViewData) -> std::io::Result<()>;
    /// Leaves the last view on screen and puts the cursor below it.
    fn leave(&mut self) -> std::io::Result<()>;
}

fn io_err(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

impl<B: Backend + Send> InlineTerm for Terminal<B> {
    fn line_above(&mut self, line: &str) -> std::io::Result<()> {
        let width = self.size().map_err(io_err)?.width.max(1) as usize;
        let height = line
            .split('\n')
            .map(|l| l.chars().count().div_ceil(width).max(1))
            .sum::<usize>();
        let text = line.to_string();
        self.insert_before(height as u16, move |buf| {
            let area = buf.area;
            ratatui::widgets::Widget::render(
                Paragraph::new(text).wrap(Wrap { trim: false }),
                area,
                buf,
            );
        })
        .map_err(io_err)
    }

    fn draw_view(&mut self, view: &ViewData) -> std::io::Result<()> {
        self.draw(|f| render_view(f, view)).map_err(io_err)?;
        Ok(())
    }

    fn leave(&mut self) -> std::io::Result<()> {
        let area = self.get_frame().area();
        self.set_cursor_position(Position::new(0, area.bottom().saturating_sub(1)))
            .map_err(io_err)?;
        self.show_cursor().map_err(io_err)?;
        Ok(())
    }
}

/// Where the run's lines go: above the live view while it is on a terminal, else to stderr.
/// Cloned freely (the session, the watch and anything routing log lines share one).
#[derive(Clone, Default)]
pub struct LineSink(Arc<Mutex<Option<Box<dyn InlineTerm>>>>);

impl std::fmt::Debug for LineSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LineSink")
            .field("inline", &self.inline())
            .finish()
    }
}

impl LineSink {
    fn with<R>(&self, f: impl FnOnce(&mut Option<Box<dyn InlineTerm>>) -> R) -> R {
        f(&mut self.0.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// Prints `line` above the view (or on stderr when no view is on a terminal).
    pub fn print(&self, line: &str) {
        let printed = self.with(|t| t.as_mut().map(|t| t.line_above(line).is_ok()));
        if printed != Some(true) {
            eprintln!("{line}");
        }
    }

    /// Whether an inline view is on.
    pub fn inline(&self) -> bool {
        self.with(|t| t.is_some())
    }

    /// Draws on `term` from now on.
    pub fn attach(&self, term: Box<dyn InlineTerm>) {
        self.with(|t| *t = Some(term));
    }

    /// Redraws the view, when one is on.
    fn draw(&self, view: &ViewData) {
        self.with(|t| {
            if let Some(term) = t {
                if let Err(e) = term.draw_view(view) {
                    tracing::debug!("live view: {e}");
                }
            }
        })
    }

    /// Leaves the view on screen, the cursor below it; later lines go to stderr.
    pub fn detach(&self) {
        if let Some(mut term) = self.with(Option::take) {
            let _ = term.leave();
            eprintln!();
        }
    }
}

/// An inline viewport on stderr for a view of `robots` rows (at most the terminal's height
/// less one line, so that lines printed above it show).
pub fn open_inline(robots: usize) -> std::io::Result<Terminal<CrosstermBackend<Stderr>>> {
    let (_, rows) = ratatui::crossterm::terminal::size()?;
    let height = (2 + robots as u16).min(rows.saturating_sub(1)).max(3);
    Terminal::with_options(
        CrosstermBackend::new(std::io::stderr()),
        TerminalOptions {
            viewport: Viewport::Inline(height),
        },
    )
}

/// The live view's state.
#[derive(Debug)]
pub struct LiveView {
    sink: LineSink,
    /// The percentage last printed (off a terminal).
    printed_pct: i64,
}

impl LiveView {
    /// The plain view (progress lines on stderr), printing through a sink of its own.
    pub fn plain() -> LiveView {
        LiveView::with_sink(LineSink::default())
    }

    /// A view printing through `sink`: inline when `sink` has a terminal attached.
    pub fn with_sink(sink: LineSink) -> LiveView {
        LiveView {
            sink,
            printed_pct: -1,
        }
    }

    /// On a terminal (`tty`): opens the inline viewport for `robots` rows on stderr and
    /// attaches it to `sink` (the plain view if it cannot be opened).
    pub fn open(sink: LineSink, tty: bool, robots: usize) -> LiveView {
        if tty && !sink.inline() {
            match open_inline(robots) {
                Ok(term) => sink.attach(Box::new(term)),
                Err(e) => eprintln!("live view: no inline terminal ({e}): progress lines"),
            }
        }
        LiveView::with_sink(sink)
    }

    /// Whether it draws on a terminal.
    pub fn tty(&self) -> bool {
        self.sink.inline()
    }

    /// Where its lines go.
    pub fn sink(&self) -> &LineSink {
        &self.sink
    }

    /// How often it is drawn.
    pub fn period(&self) -> Duration {
        Duration::from_millis(if self.tty() { 250 } else { 2000 })
    }

    /// Prints a node's event above the view.
    pub fn node_event(&mut self, e: &EventMsg) {
        self.sink.print(&event_line(e));
    }

    /// The progress line to print off a terminal for `p`: `Some` when the percentage
    /// changed.
    pub fn plain_line(
        &mut self,
        p: Progress,
        run: &RunSettings,
        trackers: &BTreeMap<String, RobotTracker>,
    ) -> Option<String> {
        if p.pct == self.printed_pct {
            return None;
        }
        self.printed_pct = p.pct;
        let worst = trackers
            .values()
            .map(|t| t.stats.worst_ex_ratio)
            .fold(0.0, f64::max);
        let misses: u64 = trackers.values().map(|t| t.stats.deadline_misses).sum();
        Some(format!(
            "{}  worst |e_x|/rho_x = {worst:.3}  deadline misses = {misses}",
            head(p, run.duration, run.mode)
        ))
    }

    /// Draws the view for `p`: redrawn in place on a terminal, else a line per percent.
    pub fn draw(
        &mut self,
        p: Progress,
        run: &RunSettings,
        trackers: &BTreeMap<String, RobotTracker>,
    ) {
        if self.tty() {
            self.sink.draw(&ViewData::of(p, run, trackers));
        } else if let Some(line) = self.plain_line(p, run, trackers) {
            eprintln!("{line}");
        }
    }

    /// The run is over: the last view stays on screen, later lines print below it.
    pub fn close(&self) {
        self.sink.detach();
    }
}

/// A node's or a monitor's event as the view prints it.
pub fn event_line(e: &EventMsg) -> String {
    format!(
        "EVENT [{:?}] {}: {}",
        e.severity,
        e.robot.as_deref().unwrap_or("-"),
        e.message
    )
}

#[cfg(test)]
mod tests;
