//! `coordinator check --estimate-bounds`: the feasibility conditions' model bounds (m̲,
//! m̲_i, V_M) estimated from each simulated plant over its operating region, beside the
//! manifest's declared values, with the declared ones that are more optimistic than the
//! model flagged and the feasibility report recomputed under the estimates.

use std::fmt::Write as _;

use plant_sim::bounds::{estimate, EstimateOptions, EstimatedBounds, Region};
use plant_sim::PlantModel;
use protocol::manifest::LawKind;
use protocol::RobotConfig;
use serde::Serialize;

use crate::feasibility::{robot_feasibility, RobotFeasibility};

/// Relative slack before a declared bound counts as optimistic (sampling noise is far
/// below this; a declared value within it is accepted).
pub const TOLERANCE: f64 = 1e-6;

/// One robot's estimate against its declaration.
#[derive(Debug, Clone, Serialize)]
pub struct RobotBounds {
    /// Robot id.
    pub robot: String,
    /// The operating region sampled: joint box and |v| ⪯ v̄.
    pub q_min: Vec<f64>,
    /// Upper joint limits sampled.
    pub q_max: Vec<f64>,
    /// Velocity box.
    pub v_max: Vec<f64>,
    /// The estimates.
    pub estimated: EstimatedBounds,
    /// Declared m̲.
    pub declared_m_lower: Vec<f64>,
    /// Declared m̲_i.
    pub declared_m_i: Vec<f64>,
    /// Declared V_M bound.
    pub declared_v_m: Vec<f64>,
    /// The declared values the model contradicts, as `field[axis]`.
    pub optimistic: Vec<String>,
    /// The feasibility report under the estimated bounds, when they admit one (m̲ > 0).
    pub with_estimates: Option<RobotFeasibility>,
    /// Why there is no report under the estimates.
    pub no_report: Option<String>,
}

/// Why a robot has no estimate.
#[derive(Debug, Clone, Serialize)]
pub struct Skipped {
    /// Robot id.
    pub robot: String,
    /// Why.
    pub reason: String,
}

/// Estimates every two-stage robot's bounds; single-stage robots need none.
pub fn estimate_fleet(
    robots: &[RobotConfig],
    opts: EstimateOptions,
) -> (Vec<RobotBounds>, Vec<Skipped>) {
    let (mut done, mut skipped) = (Vec::new(), Vec::new());
    for cfg in robots {
        match estimate_robot(cfg, opts) {
            Ok(b) => done.push(b),
            Err(reason) => skipped.push(Skipped {
                robot: cfg.id.clone(),
                reason,
            }),
        }
    }
    (done, skipped)
}

fn estimate_robot(cfg: &RobotConfig, opts: EstimateOptions) -> Result<RobotBounds, String> {
    if cfg.law.kind() != LawKind::TwoStage {
        return Err("single-stage law: its feasibility condition needs no model bounds".into());
    }
    let model = plant_sim::build::model_for(cfg).map_err(|e| e.to_string())?;
    let PlantModel::El(model) = model else {
        return Err("not an Euler–Lagrange plant".into());
    };
    let tau_bar = cfg.tau_bar.clone().ok_or("no tau_bar")?;
    let region = Region::of_model(model.as_ref(), &cfg.v_bar);
    let est = estimate(model.as_ref(), &region, &tau_bar, &cfg.bounds.d_bar, opts)
        .map_err(|e| e.to_string())?;
    let b = &cfg.bounds;
    let n = cfg.dof();
    let (dm, di, dv) = (
        b.m_lower.clone().unwrap_or_else(|| vec![f64::NAN; n]),
        b.m_i.clone().unwrap_or_else(|| vec![f64::NAN; n]),
        b.v_m.clone().unwrap_or_else(|| vec![f64::NAN; n]),
    );
    let mut optimistic = Vec::new();
    for i in 0..n {
        let slack = |x: f64| TOLERANCE * x.abs().max(1e-12);
        if dm[i] > est.m_lower[i] + slack(est.m_lower[i]) {
            optimistic.push(format!("m_lower[{i}]"));
        }
        if di[i] < est.m_i[i] - slack(est.m_i[i]) {
            optimistic.push(format!("m_i[{i}]"));
        }
        if dv[i] < est.v_m[i] - slack(est.v_m[i]) {
            optimistic.push(format!("v_m[{i}]"));
        }
    }
    let (with_estimates, no_report) = match est.m_lower.iter().position(|m| *m <= 0.0) {
        Some(i) => (
            None,
            Some(format!(
                "Assumption 3 fails on axis {i}: the model's smallest (M⁻¹τ̄)_{i}/τ̄_{i} is {:.4} ≤ 0",
                est.m_lower[i]
            )),
        ),
        None => {
            let mut c = cfg.clone();
            c.bounds.m_lower = Some(est.m_lower.clone());
            c.bounds.m_i = Some(est.m_i.clone());
            c.bounds.v_m = Some(est.v_m.clone());
            match robot_feasibility(&c) {
                Some(r) => (Some(r), None),
                None => (None, Some("the report could not be built".into())),
            }
        }
    };
    Ok(RobotBounds {
        robot: cfg.id.clone(),
        q_min: region.q_min,
        q_max: region.q_max,
        v_max: region.v_max,
        estimated: est,
        declared_m_lower: dm,
        declared_m_i: di,
        declared_v_m: dv,
        optimistic,
        with_estimates,
        no_report,
    })
}

fn g(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "-".into()
    }
}

/// The estimates as a text table: declared / estimated per bound and axis, flags.
pub fn table(bounds: &[RobotBounds], skipped: &[Skipped]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "model bounds over each robot's joint range and |v| <= v_bar (declared / estimated):"
    );
    let _ = writeln!(
        s,
        "{:<12} {:>4} {:>21} {:>10} {:>21} {:>21}  flags",
        "robot", "axis", "m_lower", "(any cmd)", "m_i", "v_m"
    );
    for r in bounds {
        let e = &r.estimated;
        for i in 0..e.m_lower.len() {
            axis_row(&mut s, r, i);
        }
        let verdict = verdict(r);
        let _ = writeln!(
            s,
            "{:<12} {} model evaluations; {verdict}",
            r.robot, e.evaluations
        );
    }
    for k in skipped {
        let _ = writeln!(s, "{:<12} skipped: {}", k.robot, k.reason);
    }
    let flagged: Vec<&str> = bounds
        .iter()
        .filter(|r| !r.optimistic.is_empty())
        .map(|r| r.robot.as_str())
        .collect();
    if flagged.is_empty() {
        let _ = writeln!(s, "declared bounds are consistent with the models");
    } else {
        let _ = writeln!(
            s,
            "!!! OPTIMISTIC declared bounds: {} — the model allows worse than the manifest says",
            flagged.join(", ")
        );
    }
    s
}

/// One axis's row of [`table`]: declared / estimated per bound, and the optimistic flags.
fn axis_row(s: &mut String, r: &RobotBounds, i: usize) {
    let e = &r.estimated;
    let flags: Vec<&str> = r
        .optimistic
        .iter()
        .filter(|f| f.ends_with(&format!("[{i}]")))
        .map(|f| f.split('[').next().unwrap_or(f))
        .collect();
    let _ = writeln!(
        s,
        "{:<12} {:>4} {:>10} / {:>8} {:>10} {:>10} / {:>8} {:>10} / {:>8}  {}",
        r.robot,
        i,
        g(r.declared_m_lower[i]),
        g(e.m_lower[i]),
        g(e.m_lower_any[i]),
        g(r.declared_m_i[i]),
        g(e.m_i[i]),
        g(r.declared_v_m[i]),
        g(e.v_m[i]),
        if flags.is_empty() {
            "ok".to_string()
        } else {
            format!("OPTIMISTIC {}", flags.join(", "))
        }
    );
}

/// The feasibility verdict of [`table`] for a robot under its estimated bounds.
fn verdict(r: &RobotBounds) -> String {
    match (&r.with_estimates, &r.no_report) {
        (Some(f), _) if f.report.feasible => "feasible under the estimated bounds".to_string(),
        (Some(f), _) => {
            let axes: Vec<String> = f
                .report
                .failing_axes()
                .map(|a| a.axis.to_string())
                .collect();
            format!(
                "INFEASIBLE under the estimated bounds (axes {})",
                axes.join(", ")
            )
        }
        (None, Some(why)) => format!("no report under the estimates: {why}"),
        (None, None) => String::new(),
    }
}
