//! The paper's feasibility conditions, per axis, as a report with margins and derived limits.
//!
//! Stage I (eq. feas1):  v̄ ⪰ μ_x (p_x − q_x) + v̄_r + p_v
//! Stage II (eq. feas2): τ̄ ⪰ (1/m̲) (max(−V̲_M, V̄_M) + m̲_i d̄ + μ_v (p_v − q_v) + ā_r)
//!
//! For the single-stage (velocity-input) law there is no second stage and the disturbance
//! enters the velocity directly (ẋ = R u + d), so Stage I reads
//! v̄ ⪰ μ_x (p_x − q_x) + v̄_r + d̄ (the paper's Stage I proof with e_v replaced by d).
//!
//! ā_r, the bound on |v̇_r| that feas2 needs, is an input. Its default is the paper's
//! suggestion generalised: ā_r = sup|Ψ'| · v̄ (= 5 v̄ for tanh(5s)). The report also gives
//! the bound that follows rigorously from v_r = −v̄ Ψ(e_x/ρ_x) inside the funnels:
//! |v̇_r| ≤ v̄ sup|Ψ'| |ε̇_x|, |ε̇_x| ≤ (|ẋ| + |ẋ_ref| + |ρ̇_x|)/ρ_x
//!        ≤ (v̄ + p_v + v̄_r + μ_x(p_x − q_x)) / q_x,
//! which is usually far larger: the paper's default is a modelling choice, not a theorem.

use serde::{Deserialize, Serialize};

use crate::error::ParamError;
use crate::funnel::Funnel;
use crate::transform::BoundedTransform;

/// Where the ā_r in the report came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ArSource {
    /// Given by the user.
    Declared,
    /// The default sup|Ψ'| · v̄.
    DefaultSupDpsiVbar,
}

/// One inequality `lhs ≥ rhs` of the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// The available side (v̄ or τ̄).
    pub lhs: f64,
    /// The required side.
    pub rhs: f64,
    /// lhs − rhs; negative means violated.
    pub margin: f64,
    /// margin ≥ 0.
    pub pass: bool,
}

impl Condition {
    fn new(lhs: f64, rhs: f64) -> Self {
        let margin = lhs - rhs;
        Self {
            lhs,
            rhs,
            margin,
            pass: margin >= 0.0,
        }
    }
}

/// The report for one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisFeasibility {
    /// Axis index.
    pub axis: usize,
    /// Stage I (feas1): v̄ ≥ μ_x(p_x − q_x) + v̄_r + p_v (or + d̄ for the single-stage law).
    pub stage1: Condition,
    /// Stage II (feas2): τ̄ ≥ (V_M + m̲_i d̄ + μ_v(p_v − q_v) + ā_r)/m̲. `None` for the single-stage law.
    pub stage2: Option<Condition>,
    /// The largest disturbance bound d̄ both conditions tolerate (negative: none; −∞, JSON
    /// null, when feas1, which d̄ cannot help, fails on a two-stage axis).
    pub d_bar_max: f64,
    /// The smallest τ̄ satisfying feas2 at the declared d̄ (two-stage only).
    pub tau_bar_min: Option<f64>,
    /// The smallest v̄ satisfying feas1. For the default ā_r = sup|Ψ'| v̄, a larger v̄ also
    /// raises feas2's right side; this figure is feas1's alone.
    pub v_bar_min: f64,
    /// The fastest reference, max v̄_r, that feas1 allows.
    pub v_r_max: f64,
    /// The ā_r used in feas2.
    pub a_r: f64,
    /// The rigorous bound on |v̇_r| from sup|Ψ'| and the funnel (see module doc).
    pub a_r_rigorous: f64,
    /// Whether feas2 also holds with the rigorous ā_r.
    pub stage2_rigorous_pass: Option<bool>,
    /// The manifest's scripted disturbance on this axis against d̄ (Assumption 2), once
    /// [`FeasibilityReport::check_scripted_disturbance`] has been given it; `None` before.
    #[serde(default)]
    pub scripted_disturbance: Option<ScriptedDisturbance>,
}

impl AxisFeasibility {
    /// feas1, feas2 (when there is one) and the scripted disturbance (when checked) hold.
    pub fn holds(&self) -> bool {
        self.stage1.pass
            && self.stage2.map(|c| c.pass).unwrap_or(true)
            && self
                .scripted_disturbance
                .as_ref()
                .map(|d| d.within)
                .unwrap_or(true)
    }
}

/// What the disturbance d of a plant acts on, and so which d̄ bounds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceEnters {
    /// The generalized force of an EL plant, M ẍ + V + G = τ + d (joint torque for an arm):
    /// the d̄ of feas2.
    GeneralizedForce,
    /// The velocity of a velocity-input plant, ẋ = R(θ) u + d, world frame: the d̄ of the
    /// single-stage Stage I.
    WorldVelocity,
}

/// A scripted disturbance's bound on one axis, compared with the declared d̄_i that the
/// conditions assume (Assumption 2: |d_i(t)| ≤ d̄_i for all t).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScriptedDisturbance {
    /// What d acts on.
    pub enters: DisturbanceEnters,
    /// sup over the run of the bound on |d_i(t)| (the terms acting together).
    pub bound: f64,
    /// The declared d̄_i.
    pub d_bar: f64,
    /// The bound stays within d̄_i over the whole run (equal is within).
    pub within: bool,
    /// Where the bound first exceeds d̄_i (`None` when it never does).
    pub excess: Option<DisturbanceExcess>,
}

/// The first time a scripted disturbance's bound exceeds d̄_i.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisturbanceExcess {
    /// Run time (s) at which it starts.
    pub t: f64,
    /// The bound on |d_i| from then on (until a term stops).
    pub bound: f64,
    /// The terms starting to act then, named as in the manifest:
    /// `disturbance.terms[1] (impulse)`.
    pub terms: Vec<String>,
}

/// The per-axis report for one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeasibilityReport {
    /// Per-axis conditions and derived limits.
    pub axes: Vec<AxisFeasibility>,
    /// Where ā_r came from.
    pub a_r_source: ArSource,
    /// Every condition holds on every axis.
    pub feasible: bool,
}

impl FeasibilityReport {
    /// Axes whose conditions fail.
    pub fn failing_axes(&self) -> impl Iterator<Item = &AxisFeasibility> {
        self.axes.iter().filter(|a| !a.holds())
    }

    /// Records the scripted disturbance's bound on each axis (`per_axis[i]` for axis i) and
    /// makes the report infeasible where it exceeds d̄: the conditions assume |d| ≤ d̄, so a
    /// scenario that scripts more voids them. Axes beyond `per_axis` are left unchecked.
    pub fn check_scripted_disturbance(&mut self, per_axis: Vec<ScriptedDisturbance>) {
        for (a, d) in self.axes.iter_mut().zip(per_axis) {
            a.scripted_disturbance = Some(d);
        }
        self.feasible = self.axes.iter().all(AxisFeasibility::holds);
    }
}

/// The model bounds of Assumptions 2–5, per axis. The paper writes m̲ and m̲_i as scalars;
/// give the same value on each axis to follow it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelBounds {
    /// m̲ (Assumption 3): m̲ τ̄ ⪯ M⁻¹ τ̄.
    pub m_lower: Vec<f64>,
    /// m̲_i (Assumption 5): |M⁻¹ d| ⪯ m̲_i d̄.
    pub m_i: Vec<f64>,
    /// max(−V̲_M, V̄_M) (Assumption 4), V_M = −M⁻¹(V + G).
    pub v_m: Vec<f64>,
}

/// Everything the two-stage conditions need.
#[derive(Debug, Clone)]
pub struct TwoStageFeasibilityInput<'a> {
    /// ρ_x.
    pub rho_x: &'a Funnel,
    /// ρ_v.
    pub rho_v: &'a Funnel,
    /// v̄.
    pub v_bar: &'a [f64],
    /// τ̄.
    pub tau_bar: &'a [f64],
    /// Ψ (for sup|Ψ'|).
    pub psi: BoundedTransform,
    /// Model bounds.
    pub bounds: &'a ModelBounds,
    /// d̄ (Assumption 2).
    pub d_bar: &'a [f64],
    /// v̄_r: sup |ẋ_ref| per axis (Assumption 6).
    pub v_r_bar: &'a [f64],
    /// ā_r, or `None` for the default sup|Ψ'| · v̄.
    pub a_r: Option<&'a [f64]>,
}

fn check_len(field: &str, v: &[f64], n: usize) -> Result<(), ParamError> {
    if v.len() != n {
        return Err(ParamError::new(
            field,
            v.len() as f64,
            format!("has {} axes, expected {n}", v.len()),
        ));
    }
    if let Some((i, &x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !x.is_finite() || **x < 0.0)
    {
        return Err(ParamError::new(
            format!("{field}[{i}]"),
            x,
            "must be finite and >= 0",
        ));
    }
    Ok(())
}

/// Evaluates feas1 and feas2 on every axis.
pub fn two_stage_report(
    inp: &TwoStageFeasibilityInput<'_>,
) -> Result<FeasibilityReport, ParamError> {
    let n = inp.rho_x.dim();
    check_len("v_bar", inp.v_bar, n)?;
    check_len("tau_bar", inp.tau_bar, n)?;
    check_len("m_lower", &inp.bounds.m_lower, n)?;
    check_len("m_i", &inp.bounds.m_i, n)?;
    check_len("v_m", &inp.bounds.v_m, n)?;
    check_len("d_bar", inp.d_bar, n)?;
    check_len("v_r_bar", inp.v_r_bar, n)?;
    if let Some(a) = inp.a_r {
        check_len("a_r", a, n)?;
    }
    if let Some((i, &m)) = inp
        .bounds
        .m_lower
        .iter()
        .enumerate()
        .find(|(_, m)| **m <= 0.0)
    {
        return Err(ParamError::new(format!("m_lower[{i}]"), m, "must be > 0"));
    }
    let k = inp.psi.sup_dpsi();
    let mut axes = Vec::with_capacity(n);
    for i in 0..n {
        let cx = inp.rho_x.max_contraction(i);
        let cv = inp.rho_v.max_contraction(i);
        let p_v = inp.rho_v.p()[i];
        let v_bar = inp.v_bar[i];
        let tau_bar = inp.tau_bar[i];
        let m = inp.bounds.m_lower[i];
        let m_i = inp.bounds.m_i[i];
        let v_m = inp.bounds.v_m[i];
        let d_bar = inp.d_bar[i];
        let v_r_bar = inp.v_r_bar[i];
        let a_r = inp.a_r.map(|a| a[i]).unwrap_or(k * v_bar);
        let a_r_rigorous = v_bar * k * (v_bar + p_v + v_r_bar + cx) / inp.rho_x.q()[i];

        let stage1 = Condition::new(v_bar, cx + v_r_bar + p_v);
        let need = |a_r: f64| (v_m + m_i * d_bar + cv + a_r) / m;
        let stage2 = Condition::new(tau_bar, need(a_r));
        let d_bar_max = two_stage_d_bar_max(stage1.pass, m * tau_bar - v_m - cv - a_r, m_i);
        axes.push(AxisFeasibility {
            axis: i,
            stage1,
            stage2: Some(stage2),
            d_bar_max,
            tau_bar_min: Some(need(a_r)),
            v_bar_min: cx + v_r_bar + p_v,
            v_r_max: v_bar - cx - p_v,
            a_r,
            a_r_rigorous,
            stage2_rigorous_pass: Some(tau_bar >= need(a_r_rigorous)),
            scripted_disturbance: None,
        });
    }
    let feasible = axes.iter().all(AxisFeasibility::holds);
    Ok(FeasibilityReport {
        axes,
        a_r_source: if inp.a_r.is_some() {
            ArSource::Declared
        } else {
            ArSource::DefaultSupDpsiVbar
        },
        feasible,
    })
}

/// feas2 solved for d̄: d̄_max = (m̲τ̄ − V_M − μ_v(p_v − q_v) − ā_r)/m̲_i, given feas2's
/// room `room` = m̲τ̄ − V_M − μ_v(p_v − q_v) − ā_r. feas1 does not contain d̄, so when it
/// fails no d̄ is tolerated: −∞ (JSON null). With m̲_i = 0 the disturbance does not reach
/// feas2: any d̄ (∞, JSON null) when the room is ≥ 0, none otherwise.
fn two_stage_d_bar_max(stage1_pass: bool, room: f64, m_i: f64) -> f64 {
    if !stage1_pass {
        f64::NEG_INFINITY
    } else if m_i > 0.0 {
        room / m_i
    } else if room >= 0.0 {
        f64::INFINITY
    } else {
        f64::NEG_INFINITY
    }
}

/// The single-stage condition v̄ ⪰ μ_x(p_x − q_x) + v̄_r + d̄, per axis, with d̄ the bound on
/// the velocity disturbance (world frame).
pub fn single_stage_report(
    rho_x: &Funnel,
    v_bar: &[f64],
    d_bar: &[f64],
    v_r_bar: &[f64],
) -> Result<FeasibilityReport, ParamError> {
    let n = rho_x.dim();
    check_len("v_bar", v_bar, n)?;
    check_len("d_bar", d_bar, n)?;
    check_len("v_r_bar", v_r_bar, n)?;
    let axes: Vec<_> = (0..n)
        .map(|i| {
            let cx = rho_x.max_contraction(i);
            AxisFeasibility {
                axis: i,
                stage1: Condition::new(v_bar[i], cx + v_r_bar[i] + d_bar[i]),
                stage2: None,
                d_bar_max: v_bar[i] - cx - v_r_bar[i],
                tau_bar_min: None,
                v_bar_min: cx + v_r_bar[i] + d_bar[i],
                v_r_max: v_bar[i] - cx - d_bar[i],
                a_r: 0.0,
                a_r_rigorous: 0.0,
                stage2_rigorous_pass: None,
                scripted_disturbance: None,
            }
        })
        .collect();
    let feasible = axes.iter().all(AxisFeasibility::holds);
    Ok(FeasibilityReport {
        axes,
        a_r_source: ArSource::Declared,
        feasible,
    })
}

/// Solves feas2 for ā_r: the ā_r at which the configuration tolerates exactly `d_bar`,
/// ā_r = m̲ τ̄ − V_M − m̲_i d̄ − μ_v(p_v − q_v). Used to show which ā_r the paper's
/// "d̄ = 2 N·m" figure implies.
pub fn a_r_for_disturbance(
    tau_bar: f64,
    m_lower: f64,
    m_i: f64,
    v_m: f64,
    rho_v_contraction: f64,
    d_bar: f64,
) -> f64 {
    m_lower * tau_bar - v_m - m_i * d_bar - rho_v_contraction
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Paper {
        fx: Funnel,
        fv: Funnel,
        bounds: ModelBounds,
    }

    fn paper() -> Paper {
        Paper {
            fx: Funnel::uniform("x", 2, 0.2, 0.02, 0.1).unwrap(),
            fv: Funnel::uniform("v", 2, 2.0, 0.02, 0.1).unwrap(),
            bounds: ModelBounds {
                m_lower: vec![1.5; 2],
                m_i: vec![1.6; 2],
                v_m: vec![5.0; 2],
            },
        }
    }

    fn report(
        p: &Paper,
        v_bar: f64,
        d_bar: f64,
        v_r_bar: f64,
        a_r: Option<f64>,
    ) -> FeasibilityReport {
        let a = a_r.map(|a| vec![a; 2]);
        two_stage_report(&TwoStageFeasibilityInput {
            rho_x: &p.fx,
            rho_v: &p.fv,
            v_bar: &[v_bar; 2],
            tau_bar: &[10.0; 2],
            psi: BoundedTransform::Tanh { k: 5.0 },
            bounds: &p.bounds,
            d_bar: &[d_bar; 2],
            v_r_bar: &[v_r_bar; 2],
            a_r: a.as_deref(),
        })
        .unwrap()
    }

    /// The paper states d̄ = 2 N·m follows from feas1–feas2 for its SCARA parameters. feas2
    /// gives d̄_max = (m̲ τ̄ − V_M − μ_v(p_v − q_v) − ā_r)/m̲_i = (15 − 5 − 0.198 − ā_r)/1.6,
    /// so d̄ = 2 needs ā_r = 6.602 rad/s² (≈ 1.1 v̄). With the paper's own suggestion
    /// ā_r = 5 v̄ = 30 no d̄ ≥ 0 is feasible; with ā_r = v̄ = 6, d̄_max = 2.376 and d̄ = 2 fits.
    #[test]
    fn paper_d_bar_of_2_needs_a_r_of_6_602() {
        let p = paper();
        let cv = p.fv.max_contraction(0);
        assert!((cv - 0.198).abs() < 1e-12);
        let a_r = a_r_for_disturbance(10.0, 1.5, 1.6, 5.0, cv, 2.0);
        assert!((a_r - 6.602).abs() < 1e-9, "{a_r}");
        let r = report(&p, 6.0, 2.0, 1.0, Some(a_r));
        assert!((r.axes[0].d_bar_max - 2.0).abs() < 1e-9);
        assert!(r.feasible);
        assert!(r.axes[0].stage2.unwrap().margin.abs() < 1e-9);
        // with ā_r = v̄ the paper's d̄ = 2 fits with room to spare
        let r = report(&p, 6.0, 2.0, 1.0, Some(6.0));
        assert!(r.feasible && (r.axes[0].d_bar_max - 2.37625).abs() < 1e-9);
        // with the paper's ā_r = 5 v̄ suggestion the run is not feasible at all
        let r = report(&p, 6.0, 2.0, 1.0, None);
        assert_eq!(r.a_r_source, ArSource::DefaultSupDpsiVbar);
        assert_eq!(r.axes[0].a_r, 30.0);
        assert!(!r.feasible && r.axes[0].d_bar_max < 0.0);
        assert!(r.axes[0].stage1.pass && !r.axes[0].stage2.unwrap().pass);
        // rigorous ā_r is orders of magnitude larger
        assert!(r.axes[0].a_r_rigorous > 1000.0);
        assert_eq!(r.axes[0].stage2_rigorous_pass, Some(false));
    }

    #[test]
    fn stage1_flags_v_bar_below_requirement() {
        let p = paper();
        // μ_x(p_x − q_x) + v̄_r + p_v = 0.018 + 3 + 2 = 5.018
        let ok = report(&p, 6.0, 2.0, 3.0, Some(6.0));
        assert!(ok.axes[0].stage1.pass);
        assert!((ok.axes[0].v_bar_min - 5.018).abs() < 1e-12);
        assert!((ok.axes[0].v_r_max - 3.982).abs() < 1e-12);
        let bad = report(&p, 5.0, 2.0, 3.0, Some(6.0));
        assert!(!bad.feasible);
        assert!(!bad.axes[0].stage1.pass);
        assert!((bad.axes[0].stage1.margin + 0.018).abs() < 1e-12);
        assert_eq!(bad.failing_axes().count(), 2);
    }

    /// feas1 holds no d̄: when it fails on a two-stage axis, d̄_max is −∞ there however much
    /// room feas2 has, and the axis next to it keeps feas2's figure.
    #[test]
    fn d_bar_max_is_none_when_stage1_fails() {
        let p = paper();
        let ok = report(&p, 6.0, 2.0, 3.0, Some(6.0));
        assert!(ok.axes[0].stage1.pass && ok.axes[0].d_bar_max > 2.0);
        // v̄ = 5 < 5.018: feas1 fails; feas2's own room would still allow d̄ > 0
        let bad = report(&p, 5.0, 2.0, 3.0, Some(6.0));
        let a = &bad.axes[0];
        assert!(!a.stage1.pass && a.stage2.unwrap().pass, "{a:?}");
        assert_eq!(a.d_bar_max, f64::NEG_INFINITY);
        let room = 1.5 * 10.0 - 5.0 - p.fv.max_contraction(0) - 6.0;
        assert!(
            room / 1.6 > 2.0,
            "feas2 alone would tolerate {}",
            room / 1.6
        );
        // one axis failing feas1 leaves the other's figure
        let r = two_stage_report(&TwoStageFeasibilityInput {
            rho_x: &p.fx,
            rho_v: &p.fv,
            v_bar: &[6.0, 5.0],
            tau_bar: &[10.0; 2],
            psi: BoundedTransform::Tanh { k: 5.0 },
            bounds: &p.bounds,
            d_bar: &[2.0; 2],
            v_r_bar: &[3.0; 2],
            a_r: Some(&[6.0; 2]),
        })
        .unwrap();
        assert!((r.axes[0].d_bar_max - room / 1.6).abs() < 1e-12);
        assert_eq!(r.axes[1].d_bar_max, f64::NEG_INFINITY);
        assert_eq!(two_stage_d_bar_max(true, 1.0, 0.0), f64::INFINITY);
        assert_eq!(two_stage_d_bar_max(true, -1.0, 0.0), f64::NEG_INFINITY);
        assert_eq!(two_stage_d_bar_max(false, 1.0, 0.0), f64::NEG_INFINITY);
    }

    fn scripted(bound: f64, d_bar: f64) -> ScriptedDisturbance {
        ScriptedDisturbance {
            enters: DisturbanceEnters::GeneralizedForce,
            bound,
            d_bar,
            within: bound <= d_bar,
            excess: None,
        }
    }

    /// A scripted disturbance above d̄ on one axis makes that axis, and the report, fail;
    /// one within d̄ leaves a feasible report feasible.
    #[test]
    fn a_scripted_disturbance_above_d_bar_fails_its_axis() {
        let p = paper();
        let mut r = report(&p, 6.0, 2.0, 1.0, Some(6.0));
        assert!(r.feasible);
        r.check_scripted_disturbance(vec![scripted(2.0, 2.0), scripted(2.0, 2.0)]);
        assert!(r.feasible && r.failing_axes().count() == 0);
        r.check_scripted_disturbance(vec![scripted(2.0, 2.0), scripted(17.0, 2.0)]);
        assert!(!r.feasible);
        let failing: Vec<usize> = r.failing_axes().map(|a| a.axis).collect();
        assert_eq!(failing, [1]);
        assert!(r.axes[0].holds() && !r.axes[1].holds());
    }

    #[test]
    fn tau_bar_min_makes_stage2_hold_exactly() {
        let p = paper();
        let r = report(&p, 6.0, 2.0, 1.0, None);
        let tmin = r.axes[0].tau_bar_min.unwrap();
        // (5 + 3.2 + 0.198 + 30)/1.5
        assert!((tmin - 38.398 / 1.5).abs() < 1e-12);
    }

    #[test]
    fn single_stage_condition() {
        let f = Funnel::uniform("x", 3, 0.3, 0.03, 0.1).unwrap();
        let r = single_stage_report(&f, &[0.07, 0.07, 0.1], &[0.0; 3], &[0.02, 0.02, 0.0]).unwrap();
        assert!(r.feasible);
        assert!((r.axes[0].d_bar_max - (0.07 - 0.027 - 0.02)).abs() < 1e-12);
        let r =
            single_stage_report(&f, &[0.07, 0.07, 0.1], &[0.05; 3], &[0.02, 0.02, 0.0]).unwrap();
        assert!(!r.feasible);
    }

    #[test]
    fn bad_inputs_name_the_field() {
        let p = paper();
        let e = two_stage_report(&TwoStageFeasibilityInput {
            rho_x: &p.fx,
            rho_v: &p.fv,
            v_bar: &[6.0; 2],
            tau_bar: &[10.0; 2],
            psi: BoundedTransform::SatCubic,
            bounds: &p.bounds,
            d_bar: &[2.0, f64::NAN],
            v_r_bar: &[1.0; 2],
            a_r: None,
        })
        .unwrap_err();
        assert_eq!(e.field, "d_bar[1]");
    }
}
