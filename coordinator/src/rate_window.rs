//! The control period as a design parameter: per robot, the window of periods dt that keep
//! its guarantee on this machine.
//!
//! * **dt_min**, from below: the shortest period this machine holds within the run's miss
//!   budget for the robot's loop, as the realtime [`preflight`](crate::preflight) measured it
//!   (tick wake-ups for a law in the plant's process, Zenoh round trips for a law in a
//!   controller process). Unknown when no probe ran (lockstep, `--no-preflight`, nodes
//!   started elsewhere).
//! * **dt_max**, from above: the longest period whose sampled loop stays contractive for the
//!   whole run, dt·b·sup|Ψ'|/ρ(T) < g_lim on every stage and axis
//!   ([`sampled`](crate::sampled), docs/sampled.md). Unknown for a law without funnels.
//!
//! `run` prints the windows at start and warns about a period outside one (`--strict`
//! refuses it); `check` prints them, with dt_min once `--preflight` has probed.

use std::fmt::Write as _;

use protocol::RobotConfig;
use serde::Serialize;

use crate::preflight::Probe;
use crate::sampled::RobotSampled;

/// Where a robot's law runs, which decides the probe that bounds its period from below.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopPlace {
    /// In its plant-sim's process (`controller = "in-plant"`): the tick thread alone.
    InPlant,
    /// In a controller process: a round trip through Zenoh each tick.
    ControllerProcess,
}

impl LoopPlace {
    fn of(cfg: &RobotConfig) -> LoopPlace {
        if cfg.in_plant() {
            LoopPlace::InPlant
        } else {
            LoopPlace::ControllerProcess
        }
    }

    fn label(self) -> &'static str {
        match self {
            LoopPlace::InPlant => "law in the plant",
            LoopPlace::ControllerProcess => "controller process",
        }
    }
}

/// What this machine's probes found, per loop placement (`None`: not probed).
#[derive(Debug, Clone, Default)]
pub struct Probes {
    /// Tick wake-ups (bounds a law in the plant's process).
    pub tick: Option<Probe>,
    /// Zenoh round trips between two processes (bounds a law in a controller process).
    pub zenoh: Option<Probe>,
}

impl Probes {
    fn of(&self, place: LoopPlace) -> Option<&Probe> {
        match place {
            LoopPlace::InPlant => self.tick.as_ref(),
            LoopPlace::ControllerProcess => self.zenoh.as_ref(),
        }
    }
}

/// One robot's window of periods.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RateWindow {
    /// The robot.
    pub robot: String,
    /// Where its law runs.
    pub place: LoopPlace,
    /// The shortest period (s) this machine holds within the miss budget (`None`: not probed).
    pub dt_min: Option<f64>,
    /// The longest period (s) whose sampled loop stays contractive for the run (`None`: no
    /// funnel law).
    pub dt_max: Option<f64>,
}

/// Where a period lies against a window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fit {
    /// dt_min ≤ dt ≤ dt_max (as far as they are known).
    Inside,
    /// dt < dt_min: this machine misses more deadlines than the budget allows.
    TooShort,
    /// dt > dt_max: the sampled loop stops contracting within the run.
    TooLong,
    /// dt_min > dt_max: no period keeps the guarantee on this machine.
    Empty,
}

/// Relative slack on the bounds, so that a period equal to a bound printed and typed back is
/// inside.
const SLACK: f64 = 1e-9;

impl RateWindow {
    /// Where `dt` lies in this window.
    pub fn fit(&self, dt: f64) -> Fit {
        let short = self.dt_min.is_some_and(|lo| dt < lo * (1.0 - SLACK));
        let long = self.dt_max.is_some_and(|hi| dt > hi * (1.0 + SLACK));
        match (self.dt_min, self.dt_max) {
            (Some(lo), Some(hi)) if lo > hi * (1.0 + SLACK) => Fit::Empty,
            _ if short => Fit::TooShort,
            _ if long => Fit::TooLong,
            _ => Fit::Inside,
        }
    }
}

/// Every robot's window: dt_max from its sampled-data report, dt_min from the probe of its
/// loop's placement.
pub fn windows(
    robots: &[RobotConfig],
    sampled: &[RobotSampled],
    probes: &Probes,
) -> Vec<RateWindow> {
    robots
        .iter()
        .map(|cfg| {
            let place = LoopPlace::of(cfg);
            let dt_max = sampled.iter().find(|s| s.robot == cfg.id).and_then(|s| {
                s.report
                    .axes
                    .iter()
                    .map(|a| a.dt_max)
                    .filter(|d| d.is_finite())
                    .reduce(f64::min)
            });
            RateWindow {
                robot: cfg.id.clone(),
                place,
                dt_min: probes.of(place).map(|p| p.period_that_holds_s),
                dt_max,
            }
        })
        .collect()
}

fn ms(v: Option<f64>, unknown: &str) -> String {
    v.map(|s| format!("{:.2} ms", s * 1e3))
        .unwrap_or_else(|| unknown.to_string())
}

fn verdict(fit: Fit, w: &RateWindow, dt: f64) -> String {
    match fit {
        Fit::Inside => "inside".to_string(),
        Fit::TooShort => format!(
            "OUTSIDE: this machine does not hold {:.2} ms for a {} within the miss budget",
            dt * 1e3,
            w.place.label()
        ),
        Fit::TooLong => format!(
            "OUTSIDE: at {:.2} ms the sampled loop stops contracting within the run",
            dt * 1e3
        ),
        Fit::Empty => {
            "EMPTY: no period keeps the guarantee on this machine (raise the funnel floors, e.g. --sampled-floor, or move the law into the plant)".to_string()
        }
    }
}

/// The robots' names, at most four of them (the first two, the last, how many).
pub fn names(robots: &[&str]) -> String {
    if robots.len() <= 4 {
        robots.join(", ")
    } else {
        format!(
            "{}, {} … {} ({} robots)",
            robots[0],
            robots[1],
            robots[robots.len() - 1],
            robots.len()
        )
    }
}

/// The windows against `dt` as text, robots with the same window and verdict on one line.
pub fn table(windows: &[RateWindow], dt: f64) -> String {
    let mut groups: Vec<(String, Vec<&str>)> = Vec::new();
    for w in windows {
        let line = format!(
            "({}) {} ≤ dt ≤ {}: {}",
            w.place.label(),
            ms(w.dt_min, "not probed"),
            ms(w.dt_max, "no bound"),
            verdict(w.fit(dt), w, dt)
        );
        match groups.iter_mut().find(|(l, _)| *l == line) {
            Some((_, robots)) => robots.push(&w.robot),
            None => groups.push((line, vec![&w.robot])),
        }
    }
    let mut s = String::new();
    if groups.is_empty() {
        return s;
    }
    let _ = writeln!(s, "rate window per robot (dt = {:.2} ms):", dt * 1e3);
    for (line, robots) in groups {
        let _ = writeln!(s, "  {} {line}", names(&robots));
    }
    s
}

/// The windows `dt` lies outside of.
pub fn outside(windows: &[RateWindow], dt: f64) -> Vec<&RateWindow> {
    windows
        .iter()
        .filter(|w| w.fit(dt) != Fit::Inside)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(dt_min: Option<f64>, dt_max: Option<f64>) -> RateWindow {
        RateWindow {
            robot: "arm-0".into(),
            place: LoopPlace::ControllerProcess,
            dt_min,
            dt_max,
        }
    }

    #[test]
    fn a_period_fits_between_what_the_machine_holds_and_what_the_sampled_loop_allows() {
        let win = w(Some(1.3e-3), Some(4e-3));
        assert_eq!(win.fit(1e-3), Fit::TooShort);
        assert_eq!(win.fit(1.3e-3), Fit::Inside, "a bound itself is inside");
        assert_eq!(win.fit(2e-3), Fit::Inside);
        assert_eq!(win.fit(4e-3), Fit::Inside);
        assert_eq!(win.fit(5e-3), Fit::TooLong);
        assert_eq!(w(Some(5e-3), Some(4e-3)).fit(4.5e-3), Fit::Empty);
        // unknown bounds do not judge
        assert_eq!(w(None, None).fit(1.0), Fit::Inside);
        assert_eq!(w(None, Some(4e-3)).fit(5e-3), Fit::TooLong);
        assert_eq!(w(Some(1.3e-3), None).fit(1e-3), Fit::TooShort);
    }

    #[test]
    fn the_table_folds_robots_with_one_window_and_names_the_outside_ones() {
        let mut ws: Vec<RateWindow> = (0..6)
            .map(|i| RateWindow {
                robot: format!("scara-{i}"),
                ..w(Some(1e-4), Some(4e-3))
            })
            .collect();
        ws.push(RateWindow {
            robot: "omni-0".into(),
            ..w(Some(1.3e-3), Some(7e-3))
        });
        let t = table(&ws, 1e-3);
        assert!(t.contains("scara-0, scara-1 … scara-5 (6 robots)"), "{t}");
        assert!(t.contains("0.10 ms ≤ dt ≤ 4.00 ms: inside"), "{t}");
        assert!(
            t.contains("omni-0 (controller process) 1.30 ms ≤ dt ≤ 7.00 ms: OUTSIDE"),
            "{t}"
        );
        let out = outside(&ws, 1e-3);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].robot, "omni-0");
    }
}
