//! The fleet's feasibility report: one [`FeasibilityReport`] per robot, as a table and JSON.

use std::fmt::Write as _;

use controller::FeasibilityReport;
use serde::{Deserialize, Serialize};

use crate::fleet::Fleet;

/// One robot's report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotFeasibility {
    /// Robot id.
    pub robot: String,
    /// v̄_r used (declared, or measured from the reference over the run).
    pub v_r_bar: Vec<f64>,
    /// Whether v̄_r was measured from the reference.
    pub v_r_measured: bool,
    /// The report.
    pub report: FeasibilityReport,
}

/// The reports of every robot of the fleet.
pub fn fleet_feasibility(fleet: &Fleet) -> Vec<RobotFeasibility> {
    fleet.robots.iter().filter_map(robot_feasibility).collect()
}

/// One robot's report (`None` when its law cannot be built).
pub fn robot_feasibility(cfg: &protocol::RobotConfig) -> Option<RobotFeasibility> {
    let (v_r_bar, measured) = match (
        &cfg.bounds.v_r_bar,
        controller::reference::reference_for(cfg).ok().flatten(),
    ) {
        (Some(v), _) => (v.clone(), false),
        (None, Some(r)) => {
            let samples = ((cfg.run.duration / cfg.run.dt) as usize).clamp(1000, 200_000);
            (r.speed_bound(cfg.run.duration, samples), true)
        }
        (None, None) => (vec![0.0; cfg.dof()], false),
    };
    let report = controller::build::feasibility_for(cfg, &v_r_bar).ok()?;
    Some(RobotFeasibility {
        robot: cfg.id.clone(),
        v_r_bar,
        v_r_measured: measured,
        report,
    })
}

fn f(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        format!("{v}")
    }
}

/// The reports as a text table, infeasible robots flagged.
pub fn table(reports: &[RobotFeasibility]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>4} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10}  verdict",
        "robot",
        "axis",
        "feas1 mrg",
        "feas2 mrg",
        "d_bar_max",
        "tau_min",
        "v_bar_min",
        "v_r_max",
        "a_r",
        "a_r rigor."
    );
    for r in reports {
        for a in &r.report.axes {
            let ok = a.stage1.pass && a.stage2.map(|c| c.pass).unwrap_or(true);
            let _ = writeln!(
                s,
                "{:<12} {:>4} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10}  {}",
                r.robot,
                a.axis,
                f(a.stage1.margin),
                a.stage2.map(|c| f(c.margin)).unwrap_or_else(|| "-".into()),
                f(a.d_bar_max),
                a.tau_bar_min.map(f).unwrap_or_else(|| "-".into()),
                f(a.v_bar_min),
                f(a.v_r_max),
                if a.stage2.is_some() {
                    f(a.a_r)
                } else {
                    "-".into()
                },
                if a.stage2.is_some() {
                    f(a.a_r_rigorous)
                } else {
                    "-".into()
                },
                if ok { "ok" } else { "INFEASIBLE" }
            );
        }
    }
    let bad: Vec<_> = reports
        .iter()
        .filter(|r| !r.report.feasible)
        .map(|r| r.robot.as_str())
        .collect();
    if bad.is_empty() {
        let _ = writeln!(
            s,
            "all {} robot(s) feasible under their declared bounds",
            reports.len()
        );
    } else {
        let _ = writeln!(
            s,
            "!!! INFEASIBLE: {} — the funnel guarantee does not hold for them",
            bad.join(", ")
        );
    }
    s
}
