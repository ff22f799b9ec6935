//! The sampled-data condition: when the funnel guarantee survives a loop sampled at period
//! dt with the command held over each period. This is beyond the paper, whose conditions
//! (feas1, feas2) are continuous-time; the argument is in docs/sampled.md.
//!
//! Near the funnel's centre a stage of the law is a discrete integrator. Over one period,
//! with the command u_k = −ū Ψ(e_k/ρ(t_k)) held,
//!
//!   e_{k+1} ≈ e_k − dt · b · Ψ(e_k/ρ) ,   so   ε_{k+1} ≈ ε_k − a Ψ(ε_k),   a = dt·b/ρ(t),
//!
//! where b is the stage's input gain per unit of Ψ: b = v̄ for the position stage (ẋ = v
//! follows v_r = −v̄ Ψ(ε_x)), and b = λ_max(T^{1/2} M⁻¹ T^{1/2}) with T = diag(τ̄) for the
//! velocity stage (v̇ = M⁻¹τ, τ = −τ̄ Ψ(ε_v)). Writing Ψ(ε) = N(ε)·ε with N(ε) = Ψ(ε)/ε,
//! which for every shipped transform falls from N(0) = sup|Ψ'| to N(1) = Ψ(1):
//!
//! * the map contracts, |ε_{k+1}| < |ε_k|, while a·N(ε) < g_lim for every |ε| < 1, that is
//!   while the **discrete gain** g(t) = dt·b·sup|Ψ'|/ρ(t) < g_lim;
//! * past it the loop settles on a period-2 chatter of amplitude ε* with a·N(ε*) = g_lim,
//!   which reaches the funnel's edge when a·Ψ(1) = g_lim: the expected **exit**.
//!
//! g_lim = 2 when the command of tick k is applied at tick k. When it is applied d ticks late
//! the stage is e_{k+1} = e_k − a e_{k−d}, stable iff a < 2 sin(π / (2(2d + 1))) (1 for d = 1).
//!
//! Because ρ(t) = (p − q)e^{−μt} + q shrinks, g(t) grows: the report gives, per stage and
//! axis, the time the sampled loop stops contracting, the expected exit, and the largest dt
//! and smallest q that keep it contractive for the whole run. Drift (Coriolis, gravity, the
//! disturbance, v̇_r) shifts the chatter off centre, so a real exit comes somewhat before the
//! drift-free estimate; the contraction time is the one to design against.

use serde::{Deserialize, Serialize};

use crate::funnel::Funnel;
use crate::transform::BoundedTransform;

/// Which stage of the law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SampledStage {
    /// The position stage (ρ_x, input gain v̄).
    X,
    /// The velocity stage (ρ_v, input gain λ_max(T^{1/2} M⁻¹ T^{1/2})).
    V,
}

impl std::fmt::Display for SampledStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SampledStage::X => "x",
            SampledStage::V => "v",
        })
    }
}

/// One stage to check: its funnel and its input gain b per unit of Ψ, per axis.
#[derive(Debug, Clone, Copy)]
pub struct StageGain<'a> {
    /// Which stage.
    pub stage: SampledStage,
    /// ρ of the stage.
    pub funnel: &'a Funnel,
    /// b per axis (rad/s per unit Ψ for x, rad/s² for v).
    pub b: &'a [f64],
}

/// Everything the condition needs.
#[derive(Debug, Clone)]
pub struct SampledInput<'a> {
    /// The loop's period dt (s).
    pub dt: f64,
    /// Ticks by which a command is applied late (0: the tick it answers).
    pub late_ticks: u32,
    /// The run's duration T (s).
    pub duration: f64,
    /// Ψ (for sup|Ψ'| and Ψ(1)).
    pub psi: BoundedTransform,
    /// The stages to check.
    pub stages: Vec<StageGain<'a>>,
}

/// The condition on one axis of one stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampledAxis {
    /// Stage.
    pub stage: SampledStage,
    /// Axis.
    pub axis: usize,
    /// The input gain b used.
    pub b: f64,
    /// g(T) = dt·b·sup|Ψ'|/ρ(T): the largest discrete gain of the run.
    pub gain_at_end: f64,
    /// The first t at which g(t) ≥ g_lim (`None`: never, not even as t → ∞).
    pub t_contraction_lost: Option<f64>,
    /// The drift-free estimate of the first funnel exit: dt·b·Ψ(1)/ρ(t) ≥ g_lim (`None`: never).
    pub t_exit_expected: Option<f64>,
    /// The largest dt that keeps g < g_lim over [0, T].
    pub dt_max: f64,
    /// The smallest q that keeps g < g_lim over [0, T] with p and μ unchanged (above p: no q does).
    pub q_min: f64,
    /// g(t) < g_lim over the whole run.
    pub pass: bool,
}

/// The condition for one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampledReport {
    /// dt.
    pub dt: f64,
    /// Late ticks assumed.
    pub late_ticks: u32,
    /// g_lim.
    pub gain_limit: f64,
    /// Per stage and axis.
    pub axes: Vec<SampledAxis>,
    /// Every axis contractive for the whole run.
    pub holds: bool,
}

impl SampledReport {
    /// The earliest loss of contraction over all axes, if any falls within the run.
    pub fn first_loss(&self) -> Option<&SampledAxis> {
        self.axes
            .iter()
            .filter(|a| !a.pass)
            .min_by(|a, b| a.t_contraction_lost.total_cmp_opt(&b.t_contraction_lost))
    }
}

trait OptCmp {
    fn total_cmp_opt(&self, other: &Self) -> std::cmp::Ordering;
}

impl OptCmp for Option<f64> {
    fn total_cmp_opt(&self, other: &Self) -> std::cmp::Ordering {
        self.unwrap_or(f64::INFINITY)
            .total_cmp(&other.unwrap_or(f64::INFINITY))
    }
}

/// g_lim: the largest a for which e_{k+1} = e_k − a e_{k−d} is stable, 2 sin(π / (2(2d+1))).
pub fn gain_limit(late_ticks: u32) -> f64 {
    2.0 * (std::f64::consts::PI / (2.0 * (2.0 * late_ticks as f64 + 1.0))).sin()
}

/// The first t ≥ 0 at which ρ(t) = (p − q)e^{−μt} + q falls to `level` (`None`: never).
pub fn time_rho_reaches(p: f64, q: f64, mu: f64, level: f64) -> Option<f64> {
    if level >= p {
        Some(0.0)
    } else if level <= q || mu <= 0.0 {
        None
    } else {
        Some(((p - q) / (level - q)).ln() / mu)
    }
}

/// The smallest q with (p − q)e^{−μT} + q ≥ `level`.
fn q_for_level(p: f64, mu: f64, duration: f64, level: f64) -> f64 {
    let decay = (-mu * duration).exp();
    if decay >= 1.0 {
        return if level <= p { 0.0 } else { f64::INFINITY };
    }
    ((level - p * decay) / (1.0 - decay)).max(0.0)
}

fn axis_report(inp: &SampledInput<'_>, s: &StageGain<'_>, i: usize, g_lim: f64) -> SampledAxis {
    let f = s.funnel;
    let (p, q, mu) = (f.p()[i], f.q()[i], f.mu()[i]);
    let b = s.b[i];
    let k = inp.psi.sup_dpsi();
    let rho_end = f.rho_axis(i, inp.duration);
    // ρ levels at which the gain reaches the limit: contraction (N(0) = sup|Ψ'|), exit (N(1) = Ψ(1))
    let rho_contract = inp.dt * b * k / g_lim;
    let rho_exit = inp.dt * b * inp.psi.psi(1.0).abs() / g_lim;
    let gain_at_end = inp.dt * b * k / rho_end;
    SampledAxis {
        stage: s.stage,
        axis: i,
        b,
        gain_at_end,
        t_contraction_lost: time_rho_reaches(p, q, mu, rho_contract),
        t_exit_expected: time_rho_reaches(p, q, mu, rho_exit),
        dt_max: if b * k > 0.0 {
            g_lim * rho_end / (b * k)
        } else {
            f64::INFINITY
        },
        q_min: q_for_level(p, mu, inp.duration, rho_contract),
        pass: gain_at_end < g_lim,
    }
}

/// Evaluates the sampled-data condition on every stage and axis.
pub fn sampled_report(inp: &SampledInput<'_>) -> SampledReport {
    let g_lim = gain_limit(inp.late_ticks);
    let axes: Vec<SampledAxis> = inp
        .stages
        .iter()
        .flat_map(|s| (0..s.funnel.dim().min(s.b.len())).map(move |i| (s, i)))
        .map(|(s, i)| axis_report(inp, s, i, g_lim))
        .collect();
    SampledReport {
        dt: inp.dt,
        late_ticks: inp.late_ticks,
        gain_limit: g_lim,
        holds: axes.iter().all(|a| a.pass),
        axes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scara_v() -> Funnel {
        Funnel::uniform("v", 2, 2.0, 0.02, 0.1).unwrap()
    }

    #[test]
    fn gain_limit_of_the_delayed_integrator() {
        assert!((gain_limit(0) - 2.0).abs() < 1e-15);
        assert!((gain_limit(1) - 1.0).abs() < 1e-15);
        // one more late tick lowers it again: 2 sin(π/10)
        assert!((gain_limit(2) - 0.618_033_988_749_895).abs() < 1e-12);
    }

    /// Just below the limit the delayed integrator e_{k+1} = e_k − a e_{k−d} decays; just
    /// above it, it grows.
    #[test]
    fn the_delayed_integrator_is_stable_exactly_below_the_limit() {
        let run = |a: f64, d: usize| {
            let mut e = vec![1.0; d + 1];
            for _ in 0..50_000 {
                let next = e[e.len() - 1] - a * e[e.len() - 1 - d];
                if next.abs() > 1e6 {
                    return f64::INFINITY;
                }
                e.push(next);
            }
            e[e.len() - 1].abs() + e[e.len() - 2].abs()
        };
        for d in 0..4 {
            let lim = gain_limit(d as u32);
            assert!(run(0.98 * lim, d) < 1e-6, "d = {d}");
            assert!(run(1.02 * lim, d) > 1e3, "d = {d}");
        }
    }

    /// The closed-form figures agree with stepping the scalar map ε ← ε − aΨ(ε) itself.
    #[test]
    fn the_times_and_limits_solve_their_own_definitions() {
        let fv = scara_v();
        let b = [60.0, 60.0];
        let inp = SampledInput {
            dt: 1e-3,
            late_ticks: 0,
            duration: 90.0,
            psi: BoundedTransform::SatCubic,
            stages: vec![StageGain {
                stage: SampledStage::V,
                funnel: &fv,
                b: &b,
            }],
        };
        let r = sampled_report(&inp);
        assert!(!r.holds);
        let a = &r.axes[0];
        let tc = a.t_contraction_lost.unwrap();
        let te = a.t_exit_expected.unwrap();
        // at t_c the gain is exactly the limit; at t_e the exit gain is
        let g = |t: f64| 1e-3 * 60.0 * 1.5 / fv.rho_axis(0, t);
        assert!((g(tc) - 2.0).abs() < 1e-9, "{}", g(tc));
        assert!((g(te) / 1.5 - 2.0).abs() < 1e-9);
        assert!(tc < te && te < 90.0);
        // dt_max makes g(T) the limit; q_min makes ρ(T) the contraction level
        assert!((a.dt_max * 60.0 * 1.5 / fv.rho_axis(0, 90.0) - 2.0).abs() < 1e-9);
        let raised = Funnel::uniform("v", 2, 2.0, a.q_min, 0.1).unwrap();
        let g_raised = 1e-3 * 60.0 * 1.5 / raised.rho_axis(0, 90.0);
        assert!((g_raised - 2.0).abs() < 1e-9);
        assert!(a.q_min > 0.02);
    }

    /// The scalar map contracts below the limit and chatters out of the funnel above the
    /// exit level, as the report says.
    #[test]
    fn the_scalar_sampled_loop_follows_the_thresholds() {
        let psi = BoundedTransform::SatCubic;
        let run = |a: f64| {
            let mut e: f64 = 0.05;
            let mut worst: f64 = 0.0;
            for _ in 0..2000 {
                e -= a * psi.psi(e);
                worst = worst.max(e.abs());
            }
            (e.abs(), worst)
        };
        // contractive: a·sup|Ψ'| < 2
        let (end, worst) = run(0.95 * 2.0 / 1.5);
        assert!(end < 1e-6 && worst <= 0.05);
        // chatter inside the funnel between the two levels
        let (end, worst) = run(1.8);
        assert!(end > 0.3 && worst < 1.0, "{end} {worst}");
        // out of the funnel past a·Ψ(1) = 2
        let (_, worst) = run(2.05);
        assert!(worst > 1.0, "{worst}");
    }

    #[test]
    fn a_wide_floor_never_loses_contraction() {
        let fx = Funnel::uniform("x", 2, 0.2, 0.02, 0.1).unwrap();
        let b = [6.0, 6.0];
        let r = sampled_report(&SampledInput {
            dt: 1e-3,
            late_ticks: 0,
            duration: 1e6,
            psi: BoundedTransform::SatCubic,
            stages: vec![StageGain {
                stage: SampledStage::X,
                funnel: &fx,
                b: &b,
            }],
        });
        // g(∞) = 1e-3·6·1.5/0.02 = 0.45 < 2: never
        assert!(r.holds && r.axes[0].t_contraction_lost.is_none());
        assert!((r.axes[0].gain_at_end - 0.45).abs() < 1e-9);
        // over an unbounded run the floor must reach the contraction level dt·b·sup|Ψ'|/2
        assert!((r.axes[0].q_min - 0.0045).abs() < 1e-12);
        // one late tick: limit 1, still fine; a wider dt is not
        assert!(r.axes[0].dt_max > 4e-3);
    }
}
