//! `ppc top`: a live per-robot table (worst |e|/ρ, saturation share, misses, events, t) on
//! ratatui's full-screen terminal, refreshed from the status queryable; it scrolls (arrows,
//! j/k, PgUp/PgDn, Home/End) when the robots outnumber the terminal's lines; `q` quits.

use std::time::{Duration, Instant};

use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::text::Line;
use ratatui::Frame;

use super::{io_err, status, Client, ClientError};
use crate::session::status::Status;
use crate::tui::{robot_table, Nav, Scroll};

/// What the view shows: the last status (or why there is none) and the scroll.
#[derive(Debug, Default)]
pub struct TopState {
    /// The last status received.
    pub status: Option<Status>,
    /// Why the last query failed, if it did.
    pub error: Option<String>,
    /// The first robot shown.
    pub scroll: Scroll,
    /// Table rows that fit, as last drawn.
    pub visible: usize,
}

/// What a key does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Scroll.
    Nav(Nav),
    /// Leave.
    Quit,
}

/// The action of a key press.
pub fn action(code: KeyCode, mods: KeyModifiers) -> Option<Action> {
    Some(match code {
        KeyCode::Char('q') | KeyCode::Esc => Action::Quit,
        KeyCode::Char('c') if mods.contains(KeyModifiers::CONTROL) => Action::Quit,
        KeyCode::Up | KeyCode::Char('k') => Action::Nav(Nav::Up),
        KeyCode::Down | KeyCode::Char('j') => Action::Nav(Nav::Down),
        KeyCode::PageUp | KeyCode::Char('b') => Action::Nav(Nav::PageUp),
        KeyCode::PageDown | KeyCode::Char(' ') => Action::Nav(Nav::PageDown),
        KeyCode::Home | KeyCode::Char('g') => Action::Nav(Nav::Home),
        KeyCode::End | KeyCode::Char('G') => Action::Nav(Nav::End),
        _ => return None,
    })
}

impl TopState {
    /// Robots in the last status.
    pub fn total(&self) -> usize {
        self.status.as_ref().map_or(0, |s| s.robots.len())
    }

    /// Applies a scroll key.
    pub fn nav(&mut self, nav: Nav) {
        let total = self.total();
        self.scroll.apply(nav, self.visible, total);
    }
}

/// Draws the view: the status head, the table (the scrolled window of it), a help line.
pub fn render(frame: &mut Frame<'_>, st: &mut TopState) {
    let [head, table, help] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Fill(1),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    st.visible = table.height.saturating_sub(1) as usize;
    let head_line = match (&st.status, &st.error) {
        (Some(s), None) => status::head(s),
        (Some(s), Some(e)) => format!("{} (stale: {e})", status::head(s)),
        (None, Some(e)) => format!("no status yet: {e}"),
        (None, None) => "waiting for the fleet's status...".into(),
    };
    frame.render_widget(Line::raw(head_line), head);
    let rows = st.status.as_ref().map(status::rows).unwrap_or_default();
    st.scroll.clamp(st.visible, rows.len());
    let w = st.scroll.window(st.visible, rows.len());
    let shown = format!(
        "robots {}-{} of {}  |  arrows j/k PgUp/PgDn Home/End scroll  |  q quit",
        (w.start + 1).min(rows.len()),
        w.end,
        rows.len()
    );
    frame.render_widget(robot_table(&rows[w]), table);
    frame.render_widget(Line::raw(shown), help);
}

/// Runs the view on the terminal until `q`, refreshing every `interval`.
pub fn run(client: &Client, interval: Duration, timeout: Duration) -> Result<(), ClientError> {
    let mut term = ratatui::try_init().map_err(io_err("opening the terminal"))?;
    let r = run_on(&mut term, client, interval, timeout);
    let restored = ratatui::try_restore().map_err(io_err("restoring the terminal"));
    r.and(restored)
}

fn run_on(
    term: &mut ratatui::DefaultTerminal,
    client: &Client,
    interval: Duration,
    timeout: Duration,
) -> Result<(), ClientError> {
    let mut st = TopState::default();
    let mut next = Instant::now();
    loop {
        if Instant::now() >= next {
            match status::fetch(client, timeout) {
                Ok(s) => (st.status, st.error) = (Some(s), None),
                Err(e) => st.error = Some(e.to_string()),
            }
            next = Instant::now() + interval;
        }
        term.draw(|f| render(f, &mut st))
            .map_err(io_err("drawing"))?;
        let wait = next.saturating_duration_since(Instant::now());
        if !event::poll(wait).map_err(io_err("reading keys"))? {
            continue;
        }
        if let Event::Key(k) = event::read().map_err(io_err("reading keys"))? {
            if k.kind == KeyEventKind::Release {
                continue;
            }
            match action(k.code, k.modifiers) {
                Some(Action::Quit) => return Ok(()),
                Some(Action::Nav(n)) => st.nav(n),
                None => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::status::StatusBoard;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn status_of(n: usize) -> Status {
        let b = StatusBoard::waiting("big");
        b.timing(0.001, 10.0);
        b.running(3);
        let fleet = crate::fleet::Fleet::default_fleet().expect("demo fleet");
        let proto = crate::summary::RobotTracker::new(&fleet.robots[0])
            .expect("tracker")
            .stats
            .clone();
        let robots = (0..n)
            .map(|i| {
                let mut s = proto.clone();
                s.robot = format!("r-{i:02}");
                s.last_seq = Some(1000 + i as u64);
                s
            })
            .collect();
        b.progress(10, 1.0, robots);
        status::decode("k", &b.answer()).expect("status")
    }

    fn screen(t: &Terminal<TestBackend>) -> Vec<String> {
        let buf = t.backend().buffer();
        (0..buf.area.height)
            .map(|y| {
                let l: String = (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect();
                l.trim_end().to_string()
            })
            .collect()
    }

    #[test]
    fn the_table_scrolls_through_more_robots_than_lines() {
        let mut t = Terminal::new(TestBackend::new(110, 12)).expect("terminal");
        let mut st = TopState {
            status: Some(status_of(20)),
            ..TopState::default()
        };
        t.draw(|f| render(f, &mut st)).expect("draw");
        let s = screen(&t);
        assert!(
            s[0].starts_with("fleet big  phase running  run 3"),
            "{s:#?}"
        );
        assert!(s[1].starts_with("robot"), "{s:#?}");
        assert!(
            s[2].starts_with("r-00") && s[10].starts_with("r-08"),
            "{s:#?}"
        );
        assert!(s[11].starts_with("robots 1-9 of 20"), "{s:#?}");
        st.nav(Nav::PageDown);
        t.draw(|f| render(f, &mut st)).expect("draw");
        let s = screen(&t);
        assert!(s[2].starts_with("r-09"), "{s:#?}");
        st.nav(Nav::End);
        t.draw(|f| render(f, &mut st)).expect("draw");
        let s = screen(&t);
        assert!(
            s[10].starts_with("r-19") && s[11].starts_with("robots 12-20 of 20"),
            "{s:#?}"
        );
    }

    #[test]
    fn keys_map_to_scrolls_and_quit() {
        let none = KeyModifiers::NONE;
        assert_eq!(
            action(KeyCode::Char('j'), none),
            Some(Action::Nav(Nav::Down))
        );
        assert_eq!(
            action(KeyCode::PageUp, none),
            Some(Action::Nav(Nav::PageUp))
        );
        assert_eq!(action(KeyCode::Char('q'), none), Some(Action::Quit));
        assert_eq!(
            action(KeyCode::Char('c'), KeyModifiers::CONTROL),
            Some(Action::Quit)
        );
        assert_eq!(action(KeyCode::Char('x'), none), None);
    }
}
