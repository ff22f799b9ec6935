//! The fleet's feasibility report: one [`FeasibilityReport`] per robot, as a table and JSON.

use std::fmt::Write as _;

use controller::feasibility::{DisturbanceEnters, DisturbanceExcess, ScriptedDisturbance};
use controller::FeasibilityReport;
use plant_sim::disturbance::{envelope_peak, first_excess, TermBound};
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
    let mut report = controller::build::feasibility_for(cfg, &v_r_bar).ok()?;
    report.check_scripted_disturbance(scripted_disturbance(cfg));
    Some(RobotFeasibility {
        robot: cfg.id.clone(),
        v_r_bar,
        v_r_measured: measured,
        report,
    })
}

/// The manifest's scripted disturbance of `cfg` against its declared d̄, per axis, over the
/// run [0, duration]. plant-sim adds d to the generalized force of a torque-input plant
/// (M v̇ = τ + d − V − G, so the d̄ of feas2) and to the world-frame velocity of the kinematic
/// omni robot (ẋ = R(θ)u + d, the d̄ of its single-stage Stage I), so d_i is compared with
/// d̄_i on the same axis in both cases.
pub fn scripted_disturbance(cfg: &protocol::RobotConfig) -> Vec<ScriptedDisturbance> {
    let enters = if cfg.kind.torque_input() {
        DisturbanceEnters::GeneralizedForce
    } else {
        DisturbanceEnters::WorldVelocity
    };
    let horizon = cfg.run.duration;
    (0..cfg.dof())
        .map(|i| {
            let d_bar = cfg.bounds.d_bar.get(i).copied().unwrap_or(0.0);
            let excess = first_excess(&cfg.disturbance, i, d_bar, horizon);
            ScriptedDisturbance {
                enters,
                bound: envelope_peak(&cfg.disturbance, i, horizon).0,
                d_bar,
                within: excess.is_none(),
                excess: excess.map(|e| DisturbanceExcess {
                    t: e.t,
                    bound: e.bound,
                    terms: e.terms.iter().map(TermBound::name).collect(),
                }),
            }
        })
        .collect()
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
            let ok = a.holds();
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
    s.push_str(&disturbance_table(reports));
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

fn joined(v: impl Iterator<Item = f64>) -> String {
    v.map(f).collect::<Vec<_>>().join(", ")
}

/// A robot's checked scripted disturbance per axis, `None` when it scripts none.
fn scripted(r: &RobotFeasibility) -> Option<Vec<&ScriptedDisturbance>> {
    let d: Vec<&ScriptedDisturbance> = r
        .report
        .axes
        .iter()
        .filter_map(|a| a.scripted_disturbance.as_ref())
        .collect();
    d.iter().any(|d| d.bound > 0.0).then_some(d)
}

/// The scripted disturbances against d̄ (Assumption 2), one line per robot that scripts one,
/// and one more per axis where the bound exceeds d̄: from when, and which terms.
pub fn disturbance_table(reports: &[RobotFeasibility]) -> String {
    let mut s = String::new();
    let rows: Vec<_> = reports
        .iter()
        .filter_map(|r| Some((r, scripted(r)?)))
        .collect();
    if rows.is_empty() {
        return s;
    }
    let _ = writeln!(
        s,
        "scripted disturbance: sup |d_i(t)| over the run against the declared d_bar"
    );
    for (r, d) in rows {
        let within = d.iter().all(|d| d.within);
        let _ = writeln!(
            s,
            "{:<12} {:<18} bound {:<22} d_bar {:<22} {}",
            r.robot,
            match d[0].enters {
                DisturbanceEnters::GeneralizedForce => "generalized force",
                DisturbanceEnters::WorldVelocity => "velocity (world)",
            },
            joined(d.iter().map(|d| d.bound)),
            joined(d.iter().map(|d| d.d_bar)),
            if within { "within" } else { "INFEASIBLE" }
        );
        for (axis, e) in d
            .iter()
            .enumerate()
            .filter_map(|(i, d)| Some((i, d.excess.as_ref()?)))
        {
            let _ = writeln!(
                s,
                "{:<12} axis {axis}: above d_bar from t = {} s, when {} starts (bound {})",
                "",
                f(e.t),
                e.terms.join(" + "),
                f(e.bound)
            );
        }
    }
    s
}
