//! The premise of the paper's Theorem 1 at t = 0: every initial error inside its funnel,
//! |e_x,i(0)| < ρ_x,i(0) = p_x,i and, for the two-stage law, |e_v,i(0)| < ρ_v,i(0) = p_v,i,
//! where e_v(0) = v(0) − v_r(0) and v_r(0) = −v̄ ⊙ Ψ(e_x(0)/ρ_x(0)) (eq. velcon).
//!
//! The initial state is the robot's `x0`/`v0` (x0 defaults to x_ref(0), filled in when the
//! fleet loads; v0 to 0), the reference is evaluated at t = 0 and the robot's own law is
//! stepped once at t = 0 on that state, so e(0) and ρ(0) are exactly what the first tick of
//! the run computes. `coordinator check` and `coordinator run` refuse a start with
//! |e(0)| ≥ ρ(0) on some robot, axis and stage, unless `--allow-outside-funnel` makes it a
//! warning. A robot on a streamed reference is skipped: its x_ref(0) is the first sample,
//! unknown before the run, and its controller holds x0 (e(0) = 0) until it arrives.

use std::fmt::Write as _;

use controller::{Law, LawOutput, Measurement};
use protocol::manifest::ResolvedReference;
use protocol::RobotConfig;
use serde::{Deserialize, Serialize};

use crate::fleet::Fleet;

/// Which funnel an initial error belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// The position funnel ρ_x (e_x = x − x_ref).
    X,
    /// The velocity funnel ρ_v of the two-stage law (e_v = v − v_r).
    V,
}

impl Stage {
    fn name(self) -> &'static str {
        match self {
            Stage::X => "x",
            Stage::V => "v",
        }
    }
}

/// One axis of one stage at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StartAxis {
    /// The funnel.
    pub stage: Stage,
    /// Axis index.
    pub axis: usize,
    /// e(0).
    pub e0: f64,
    /// ρ(0).
    pub rho0: f64,
}

impl StartAxis {
    /// |e(0)| / ρ(0) (infinite for a non-finite error).
    pub fn ratio(&self) -> f64 {
        if self.e0.is_finite() {
            self.e0.abs() / self.rho0
        } else {
            f64::INFINITY
        }
    }

    /// Whether the premise holds on this axis: |e(0)| < ρ(0).
    pub fn inside(&self) -> bool {
        self.ratio() < 1.0
    }
}

/// One robot's start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotStart {
    /// Robot id.
    pub robot: String,
    /// Every axis of every stage (x first, then v), empty when skipped.
    pub axes: Vec<StartAxis>,
    /// Why the start was not checked (a streamed reference, a law that cannot be built).
    pub skipped: Option<String>,
}

impl RobotStart {
    /// The axes whose start is outside the funnel.
    pub fn outside(&self) -> impl Iterator<Item = &StartAxis> {
        self.axes.iter().filter(|a| !a.inside())
    }

    /// max |e(0)|/ρ(0) over the robot's axes and stages (0 when skipped).
    pub fn worst(&self) -> f64 {
        self.axes.iter().map(StartAxis::ratio).fold(0.0, f64::max)
    }
}

/// The initial errors of `law` stepped once at t = 0 on state (x0, v0) against x_ref(0):
/// per axis e_x(0) against ρ_x(0), then (two-stage laws) e_v(0) against ρ_v(0).
pub fn initial_errors(law: &mut Law, x0: &[f64], v0: &[f64], x_ref0: &[f64]) -> Vec<StartAxis> {
    let out = law.step(0.0, &Measurement { x: x0, v: v0 }, x_ref0);
    stage_axes(out)
}

fn stage_axes(out: &LawOutput) -> Vec<StartAxis> {
    let stage = |stage, e: &[f64], rho: &[f64]| -> Vec<StartAxis> {
        e.iter()
            .zip(rho)
            .enumerate()
            .map(|(axis, (&e0, &rho0))| StartAxis {
                stage,
                axis,
                e0,
                rho0,
            })
            .collect()
    };
    let mut axes = stage(Stage::X, out.e_x.as_slice(), out.rho_x.as_slice());
    axes.extend(stage(Stage::V, out.e_v.as_slice(), out.rho_v.as_slice()));
    axes
}

/// One robot's start: its law stepped at t = 0 on (x0, v0) against its reference at t = 0.
pub fn robot_start(cfg: &RobotConfig) -> RobotStart {
    let skip = |why: String| RobotStart {
        robot: cfg.id.clone(),
        axes: Vec::new(),
        skipped: Some(why),
    };
    if let ResolvedReference::Streamed { name, .. } = &cfg.reference {
        return skip(format!(
            "streamed reference {name:?}: x_ref(0) is its first sample (the controller holds x0 until then)"
        ));
    }
    let reference = match controller::reference::reference_for(cfg) {
        Ok(Some(r)) => r,
        Ok(None) => return skip("no reference to evaluate at t = 0".into()),
        Err(e) => return skip(format!("reference: {e}")),
    };
    let mut law = match controller::build::law_for(cfg) {
        Ok(l) => l,
        Err(e) => return skip(format!("law: {e}")),
    };
    let n = cfg.dof();
    let (mut x_ref, mut v_ref) = (vec![0.0; n], vec![0.0; n]);
    reference.eval(0.0, &mut x_ref, &mut v_ref);
    let x0 = cfg.x0.clone().unwrap_or_else(|| x_ref.clone());
    let v0 = cfg.v0.clone().unwrap_or_else(|| vec![0.0; n]);
    RobotStart {
        robot: cfg.id.clone(),
        axes: initial_errors(&mut law, &x0, &v0, &x_ref),
        skipped: None,
    }
}

/// Every robot's start.
pub fn fleet_start(fleet: &Fleet) -> Vec<RobotStart> {
    fleet.robots.iter().map(robot_start).collect()
}

/// Whether every checked start is inside its funnels.
pub fn all_inside(starts: &[RobotStart]) -> bool {
    starts.iter().all(|s| s.outside().next().is_none())
}

/// One line per axis outside its funnel: `robot scara axis 1: |e_v(0)| = 4.7520 ≥ ρ_v(0) = 2.0000`.
pub fn outside_lines(starts: &[RobotStart]) -> Vec<String> {
    starts
        .iter()
        .flat_map(|s| {
            s.outside().map(move |a| {
                let st = a.stage.name();
                format!(
                    "robot {} axis {}: |e_{st}(0)| = {:.4} ≥ ρ_{st}(0) = {:.4}",
                    s.robot,
                    a.axis,
                    a.e0.abs(),
                    a.rho0
                )
            })
        })
        .collect()
}

/// The start report: a line for a fleet that starts on its references, else a table of the
/// robots that start off theirs (e(0), ρ(0) and their ratio per axis and stage), and the
/// axes outside their funnels.
pub fn table(starts: &[RobotStart]) -> String {
    let mut s = String::new();
    let off: Vec<&RobotStart> = starts.iter().filter(|r| r.worst() > 0.0).collect();
    for r in starts.iter().filter(|r| r.skipped.is_some()) {
        let why = r.skipped.as_deref().unwrap_or_default();
        let _ = writeln!(s, "start: {} not checked: {why}", r.robot);
    }
    if off.is_empty() {
        let _ = writeln!(
            s,
            "start: every robot on its reference (e(0) = 0, inside its funnels)"
        );
        return s;
    }
    let _ = writeln!(
        s,
        "{:<12} {:>5} {:>4} {:>11} {:>9} {:>9}  start",
        "robot", "stage", "axis", "e(0)", "ρ(0)", "|e|/ρ"
    );
    for r in off {
        for a in &r.axes {
            let _ = writeln!(
                s,
                "{:<12} {:>5} {:>4} {:>11.4} {:>9.4} {:>9.3}  {}",
                r.robot,
                a.stage.name(),
                a.axis,
                a.e0,
                a.rho0,
                a.ratio(),
                if a.inside() { "inside" } else { "OUTSIDE" }
            );
        }
    }
    let lines = outside_lines(starts);
    if lines.is_empty() {
        let _ = writeln!(
            s,
            "start: every initial error inside its funnel (|e(0)| < ρ(0))"
        );
    } else {
        let _ = writeln!(
            s,
            "!!! START OUTSIDE THE FUNNEL — Theorem 1 assumes |e(0)| < ρ(0):"
        );
        for l in lines {
            let _ = writeln!(s, "  {l}");
        }
    }
    s
}

/// What a start outside the funnel does: refuse (the default) or, with
/// `--allow-outside-funnel`, a warning.
pub fn verdict_line(starts: &[RobotStart], allow: bool) -> Option<&'static str> {
    if all_inside(starts) {
        None
    } else if allow {
        Some("--allow-outside-funnel: only a warning; the funnel guarantee does not hold for these robots")
    } else {
        Some("refused: a start outside its funnel (--allow-outside-funnel makes this a warning)")
    }
}

/// The start gate of `coordinator run`: prints the start report to stderr; `true` when the
/// run must be refused (a start outside its funnel without `allow`).
pub fn refuse_start(fleet: &Fleet, allow: bool) -> bool {
    let starts = fleet_start(fleet);
    eprint!("{}", table(&starts));
    match verdict_line(&starts, allow) {
        Some(l) => {
            eprintln!("{l}");
            !allow
        }
        None => false,
    }
}

#[cfg(test)]
mod tests;
