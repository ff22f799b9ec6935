//! The sampled-data condition of each robot (`controller::sampled`), with the velocity
//! stage's input gain b = max λ_max(T^{1/2} M⁻¹ T^{1/2}) estimated from the simulated plant
//! over the reference's tube (x_ref(t) and x_ref(t) ± ρ_x(t) on each axis, where the funnel
//! keeps the robot), or over the model's joint range when the reference is streamed; and the
//! remedy: funnel floors raised to the smallest q that keeps the loop contractive.

use std::fmt::Write as _;

use controller::sampled::{sampled_report, SampledInput, SampledReport, SampledStage, StageGain};
use controller::{Funnel, Law};
use plant_sim::input_gain::max_input_gain;
use plant_sim::model::ElModel;
use plant_sim::PlantModel;
use protocol::manifest::LawSpec;
use protocol::RobotConfig;
use serde::{Deserialize, Serialize};

/// Reference samples of the tube over the run (each with 2n neighbours).
const TUBE_SAMPLES: usize = 600;

/// The remedy's margin over q_min: the floor it sets is FLOOR_MARGIN · q_min, so the gain
/// at the end of the run is g_lim / FLOOR_MARGIN rather than the limit itself.
pub const FLOOR_MARGIN: f64 = 1.1;

/// Where the velocity stage's b came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainSource {
    /// Along the reference's tube (x_ref ± ρ_x).
    ReferenceTube,
    /// Over the model's joint range (no parametric reference).
    JointRange,
    /// Not needed (single-stage law: b = v̄).
    VBar,
}

/// One robot's sampled-data condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotSampled {
    /// Robot id.
    pub robot: String,
    /// Where b of the velocity stage came from.
    pub gain_source: GainSource,
    /// The report.
    pub report: SampledReport,
}

/// The condition for every robot with a funnel law, commands `late_ticks` late.
pub fn fleet_sampled(robots: &[RobotConfig], late_ticks: u32) -> Vec<RobotSampled> {
    robots
        .iter()
        .filter_map(|c| robot_sampled(c, late_ticks))
        .collect()
}

/// One robot's condition (`None` for baselines, or when the law or plant cannot be built).
pub fn robot_sampled(cfg: &RobotConfig, late_ticks: u32) -> Option<RobotSampled> {
    let law = controller::build::law_for(cfg).ok()?;
    let (psi, x_b, v) = match &law {
        Law::TwoStage(l) => {
            let (b, src) = velocity_gain(cfg, l.rho_x(), l.tau_bar().as_slice())?;
            let v = (l.rho_v().clone(), vec![b; cfg.dof()], src);
            (l.transform(), l.v_bar().as_slice().to_vec(), Some(v))
        }
        Law::SingleStage(l) => (l.transform(), l.v_bar().as_slice().to_vec(), None),
        _ => return None,
    };
    let rho_x = match &law {
        Law::TwoStage(l) => l.rho_x().clone(),
        Law::SingleStage(l) => l.rho_x().clone(),
        _ => return None,
    };
    let mut stages = vec![StageGain {
        stage: SampledStage::X,
        funnel: &rho_x,
        b: &x_b,
    }];
    if let Some((fv, bv, _)) = &v {
        stages.push(StageGain {
            stage: SampledStage::V,
            funnel: fv,
            b: bv,
        });
    }
    let report = sampled_report(&SampledInput {
        dt: cfg.run.dt,
        late_ticks,
        duration: cfg.run.duration,
        psi,
        stages,
    });
    Some(RobotSampled {
        robot: cfg.id.clone(),
        gain_source: v.map(|(_, _, s)| s).unwrap_or(GainSource::VBar),
        report,
    })
}

/// b of the velocity stage: the largest λ_max(T^{1/2} M⁻¹ T^{1/2}) over the tube.
fn velocity_gain(cfg: &RobotConfig, rho_x: &Funnel, tau_bar: &[f64]) -> Option<(f64, GainSource)> {
    let PlantModel::El(model) = plant_sim::build::model_for(cfg).ok()? else {
        return None;
    };
    let (configs, src) = match controller::reference::reference_for(cfg).ok().flatten() {
        Some(r) => (tube(cfg, r.as_ref(), rho_x), GainSource::ReferenceTube),
        None => (joint_range(model.as_ref()), GainSource::JointRange),
    };
    let b = max_input_gain(model.as_ref(), configs.iter().map(Vec::as_slice), tau_bar)?;
    Some((b, src))
}

/// x_ref(t_k) and x_ref(t_k) ± ρ_x(t_k) e_i over the run, and the start x0.
fn tube(
    cfg: &RobotConfig,
    r: &dyn controller::reference::Trajectory,
    rho_x: &Funnel,
) -> Vec<Vec<f64>> {
    let n = r.dim();
    let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut out = Vec::with_capacity(TUBE_SAMPLES * (2 * n + 1) + 1);
    out.extend(cfg.x0.clone());
    for k in 0..TUBE_SAMPLES {
        let t = cfg.run.duration * k as f64 / (TUBE_SAMPLES - 1) as f64;
        r.eval(t, &mut x, &mut v);
        out.push(x.clone());
        for i in 0..n {
            for s in [-1.0, 1.0] {
                let mut y = x.clone();
                y[i] += s * rho_x.rho_axis(i, t);
                out.push(y);
            }
        }
    }
    out
}

/// A seeded spread of configurations over the model's joint range.
fn joint_range(model: &dyn ElModel) -> Vec<Vec<f64>> {
    let n = model.dof();
    let region = plant_sim::bounds::Region::of_model(model, &vec![0.0; n]);
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..4000)
        .map(|_| {
            (0..n)
                .map(|i| region.q_min[i] + next() * (region.q_max[i] - region.q_min[i]))
                .collect()
        })
        .collect()
}

/// One funnel floor the remedy raised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RaisedFloor {
    /// Robot id.
    pub robot: String,
    /// The field, `q_x[i]` or `q_v[i]`.
    pub field: String,
    /// The declared q.
    pub from: f64,
    /// The q the run uses.
    pub to: f64,
}

impl std::fmt::Display for RaisedFloor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} raised {} -> {:.4} (the sampled loop's floor for the run)",
            self.robot, self.field, self.from, self.to
        )
    }
}

/// The remedy: every funnel floor q raised to the smallest value that keeps its stage
/// contractive over the run, times `margin` ≥ 1 (a floor at or above p cannot be had by q
/// alone and is left, still flagged). Configs that already hold are left alone.
pub fn raise_floors(robots: &mut [RobotConfig], late_ticks: u32, margin: f64) -> Vec<RaisedFloor> {
    let mut raised = Vec::new();
    for cfg in robots.iter_mut() {
        let Some(rs) = robot_sampled(cfg, late_ticks) else {
            continue;
        };
        for a in rs.report.axes.iter().filter(|a| !a.pass) {
            let to = a.q_min * margin;
            if let Some(from) = set_floor(cfg, a.stage, a.axis, to) {
                raised.push(RaisedFloor {
                    robot: cfg.id.clone(),
                    field: format!("q_{}[{}]", a.stage, a.axis),
                    from,
                    to,
                });
            }
        }
    }
    raised
}

/// Sets q of `stage`, `axis` to `q` when that raises it and stays below p; returns the old q.
fn set_floor(cfg: &mut RobotConfig, stage: SampledStage, axis: usize, q: f64) -> Option<f64> {
    let f = match (stage, &mut cfg.law) {
        (SampledStage::X, _) => &mut cfg.funnel_x,
        (SampledStage::V, LawSpec::TwoStage { funnel_v }) => funnel_v,
        (SampledStage::V, _) => return None,
    };
    let (old, p) = (*f.q.get(axis)?, *f.p.get(axis)?);
    if q <= old || q >= p {
        return None;
    }
    f.q[axis] = q;
    Some(old)
}

fn t(v: Option<f64>) -> String {
    v.map(|t| format!("{t:.2}"))
        .unwrap_or_else(|| "never".into())
}

/// The condition as a text table, robots that lose contraction within the run flagged.
pub fn table(reports: &[RobotSampled]) -> String {
    let mut s = String::new();
    let Some(first) = reports.first() else {
        return s;
    };
    let _ = writeln!(
        s,
        "sampled-data condition (dt as run, commands {} tick(s) late, gain limit {:.3}):",
        first.report.late_ticks, first.report.gain_limit
    );
    let _ = writeln!(
        s,
        "{:<12} {:>5} {:>4} {:>10} {:>9} {:>10} {:>10} {:>10} {:>10}  verdict",
        "robot", "stage", "axis", "b", "g(T)", "t_contract", "t_exit~", "dt_max", "q_min"
    );
    for r in reports {
        for a in &r.report.axes {
            let _ = writeln!(
                s,
                "{:<12} {:>5} {:>4} {:>10.3} {:>9.3} {:>10} {:>10} {:>10.3e} {:>10.4}  {}",
                r.robot,
                a.stage,
                a.axis,
                a.b,
                a.gain_at_end,
                t(a.t_contraction_lost),
                t(a.t_exit_expected),
                a.dt_max,
                a.q_min,
                if a.pass { "ok" } else { "LOSES CONTRACTION" }
            );
        }
    }
    let bad: Vec<_> = reports
        .iter()
        .filter(|r| !r.report.holds)
        .map(|r| r.robot.as_str())
        .collect();
    if bad.is_empty() {
        let _ = writeln!(s, "every sampled loop stays contractive for the whole run");
    } else {
        let _ = writeln!(
            s,
            "!!! SAMPLED LOOP: {} stop(s) contracting within the run (raise q to q_min, e.g. with --sampled-floor, or lower dt to dt_max)",
            bad.join(", ")
        );
    }
    s
}

#[cfg(test)]
mod tests;
