//! The model bounds the paper's feasibility conditions need (Assumptions 3–5), estimated
//! from a simulated model over its operating region by random sampling plus local
//! refinement (compass search from the worst samples).
//!
//! For robot axis i, with τ̄ and d̄ the manifest's bounds and M⁻¹ = M(q)⁻¹:
//!
//! * m̲ (Assumption 3, as the paper writes it: m̲ τ̄ ⪯ M⁻¹ τ̄):
//!   `m_lower[i]` = min_q (M⁻¹ τ̄)_i / τ̄_i.
//! * m̲ as the proof of Theorem 1 uses it — axis i saturated at ±τ̄_i while the other axes
//!   take any admissible command: `m_lower_any[i]` = min_q [(M⁻¹)_ii τ̄_i −
//!   Σ_{j≠i} |(M⁻¹)_ij| τ̄_j] / τ̄_i. Never above `m_lower`; ≤ 0 means no m̲ > 0 exists for
//!   a coupled arm under independent per-axis limits.
//! * m̲_i (Assumption 5, |M⁻¹ d| ⪯ m̲_i d̄ for every |d| ⪯ d̄):
//!   `m_i[i]` = max_q Σ_j |(M⁻¹)_ij| d̄_j / d̄_i (unit weights where d̄ = 0).
//! * max(−V̲_M, V̄_M) (Assumption 4, V_M = −M⁻¹(V + G)), here with the model's joint
//!   friction in V: `v_m[i]` = max_{q, |v| ⪯ v̄} |(M⁻¹(V + G + τ_f))_i|.
//!
//! Sampling finds the basin of each extremum; the compass search then polishes it, so the
//! estimates are lower bounds on the true extrema that are tight in practice (they are not
//! certified bounds: a narrow extremum that no sample lands near can be missed).

use nalgebra::DMatrix;

use crate::model::ElModel;

/// The operating region: joint box and velocity box |v_i| ≤ v_max\[i\].
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Lower joint limits (finite).
    pub q_min: Vec<f64>,
    /// Upper joint limits (finite).
    pub q_max: Vec<f64>,
    /// Velocity bound per axis.
    pub v_max: Vec<f64>,
}

impl Region {
    /// The model's own joint range (infinite or missing ranges become [−π, π], which
    /// covers every configuration of a revolute joint) and |v| ⪯ `v_max`.
    pub fn of_model(model: &dyn ElModel, v_max: &[f64]) -> Region {
        let n = model.dof();
        let (mut lo, mut hi) = (
            vec![-std::f64::consts::PI; n],
            vec![std::f64::consts::PI; n],
        );
        if let Some((a, b)) = model.q_range() {
            for i in 0..n {
                if a[i].is_finite() && b[i].is_finite() && a[i] < b[i] {
                    lo[i] = a[i];
                    hi[i] = b[i];
                }
            }
        }
        Region {
            q_min: lo,
            q_max: hi,
            v_max: v_max.to_vec(),
        }
    }
}

/// Sampling and refinement effort.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateOptions {
    /// Random (q, v) samples.
    pub samples: usize,
    /// Seed of the sampler (the estimate is deterministic for a seed).
    pub seed: u64,
    /// Evaluation budget of each compass search.
    pub refine_evals: usize,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        Self {
            samples: 20_000,
            seed: 1,
            refine_evals: 4_000,
        }
    }
}

/// The estimated bounds, one value per axis (see the module doc for each definition).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EstimatedBounds {
    /// m̲ as Assumption 3 is written.
    pub m_lower: Vec<f64>,
    /// m̲ when the other axes may take any admissible command.
    pub m_lower_any: Vec<f64>,
    /// m̲_i.
    pub m_i: Vec<f64>,
    /// max(−V̲_M, V̄_M).
    pub v_m: Vec<f64>,
    /// Model evaluations spent.
    pub evaluations: usize,
}

/// Why the bounds cannot be estimated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimateError {
    /// A vector of the wrong length or a bad value.
    #[error("{field}: {message}")]
    Input {
        /// Which input.
        field: &'static str,
        /// Why.
        message: String,
    },
    /// M(q) is singular somewhere in the region.
    #[error("M(q) is not invertible at q = {q:?}")]
    Singular {
        /// Where.
        q: Vec<f64>,
    },
}

/// Everything one evaluation yields, per axis.
struct Eval {
    m_lower: Vec<f64>,
    m_lower_any: Vec<f64>,
    m_i: Vec<f64>,
    v_m: Vec<f64>,
}

struct Evaluator<'a> {
    model: &'a dyn ElModel,
    tau_bar: &'a [f64],
    d_w: Vec<f64>,
    d_bar: &'a [f64],
    m: DMatrix<f64>,
    h: Vec<f64>,
    f: Vec<f64>,
    evals: usize,
}

impl Evaluator<'_> {
    /// The four quantities at (q, v).
    fn eval(&mut self, q: &[f64], v: &[f64]) -> Option<Eval> {
        let n = q.len();
        self.evals += 1;
        self.model.mass_matrix(q, &mut self.m);
        let minv = self.m.clone().try_inverse()?;
        self.model.bias(q, v, &mut self.h);
        self.f.fill(0.0);
        self.model.friction(v, &mut self.f);
        let mut out = Eval {
            m_lower: vec![0.0; n],
            m_lower_any: vec![0.0; n],
            m_i: vec![0.0; n],
            v_m: vec![0.0; n],
        };
        for i in 0..n {
            let (mut lit, mut any, mut dist, mut vm) = (0.0, 0.0, 0.0, 0.0);
            for j in 0..n {
                let a = minv[(i, j)];
                lit += a * self.tau_bar[j];
                any += if i == j {
                    a * self.tau_bar[j]
                } else {
                    -a.abs() * self.tau_bar[j]
                };
                dist += a.abs() * self.d_w[j];
                vm += a * (self.h[j] + self.f[j]);
            }
            out.m_lower[i] = lit / self.tau_bar[i];
            out.m_lower_any[i] = any / self.tau_bar[i];
            out.m_i[i] = if self.d_bar[i] > 0.0 {
                dist / self.d_bar[i]
            } else {
                dist
            };
            out.v_m[i] = vm.abs();
        }
        if out
            .m_lower
            .iter()
            .chain(&out.m_lower_any)
            .chain(&out.m_i)
            .chain(&out.v_m)
            .all(|x| x.is_finite())
        {
            Some(out)
        } else {
            None
        }
    }
}

/// Which quantity, on which axis, and whether it is minimised.
#[derive(Clone, Copy)]
enum Goal {
    MLower(usize),
    MLowerAny(usize),
    MI(usize),
    VM(usize),
}

impl Goal {
    /// The value to *minimise*.
    fn cost(self, e: &Eval) -> f64 {
        match self {
            Goal::MLower(i) => e.m_lower[i],
            Goal::MLowerAny(i) => e.m_lower_any[i],
            Goal::MI(i) => -e.m_i[i],
            Goal::VM(i) => -e.v_m[i],
        }
    }
    /// Whether the velocity matters (only V_M depends on v).
    fn uses_v(self) -> bool {
        matches!(self, Goal::VM(_))
    }
}

/// SplitMix64: a small, good, seedable generator for the sampler.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Estimates m̲, m̲_i and V_M of `model` over `region` for the bounds τ̄ and d̄.
pub fn estimate(
    model: &dyn ElModel,
    region: &Region,
    tau_bar: &[f64],
    d_bar: &[f64],
    opts: EstimateOptions,
) -> Result<EstimatedBounds, EstimateError> {
    let n = model.dof();
    check_inputs(n, region, tau_bar, d_bar)?;
    let d_w = if d_bar.iter().all(|d| *d == 0.0) {
        vec![1.0; n]
    } else {
        d_bar.to_vec()
    };
    let mut ev = Evaluator {
        model,
        tau_bar,
        d_w,
        d_bar,
        m: DMatrix::zeros(n, n),
        h: vec![0.0; n],
        f: vec![0.0; n],
        evals: 0,
    };
    let goals: Vec<Goal> = (0..n)
        .flat_map(|i| {
            [
                Goal::MLower(i),
                Goal::MLowerAny(i),
                Goal::MI(i),
                Goal::VM(i),
            ]
        })
        .collect();
    let mut best = sample_region(&mut ev, region, &goals, opts)?;
    // compass search from each goal's best sample, within the region
    for (g, b) in goals.iter().zip(best.iter_mut()) {
        b.cost = compass_search(&mut ev, region, *g, b, opts.refine_evals);
    }
    // goals are laid out per axis as [m_lower, m_lower_any, m_i, v_m]
    let pick =
        |k: usize, sign: f64| -> Vec<f64> { (0..n).map(|i| sign * best[4 * i + k].cost).collect() };
    Ok(EstimatedBounds {
        m_lower: pick(0, 1.0),
        m_lower_any: pick(1, 1.0),
        m_i: pick(2, -1.0),
        v_m: pick(3, -1.0),
        evaluations: ev.evals,
    })
}

/// The inputs' lengths (one value per axis), finiteness and signs, and the joint box.
fn check_inputs(
    n: usize,
    region: &Region,
    tau_bar: &[f64],
    d_bar: &[f64],
) -> Result<(), EstimateError> {
    let bad = |field: &'static str, message: String| EstimateError::Input { field, message };
    for (field, v) in [
        ("q_min", region.q_min.as_slice()),
        ("q_max", &region.q_max),
        ("v_max", &region.v_max),
        ("tau_bar", tau_bar),
        ("d_bar", d_bar),
    ] {
        if v.len() != n {
            return Err(bad(field, format!("has {} values for {n} axes", v.len())));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(bad(field, "must be finite".into()));
        }
    }
    if tau_bar.iter().any(|t| *t <= 0.0) {
        return Err(bad("tau_bar", "must be > 0".into()));
    }
    if d_bar.iter().any(|d| *d < 0.0) || region.v_max.iter().any(|v| *v < 0.0) {
        return Err(bad("d_bar / v_max", "must be >= 0".into()));
    }
    if (0..n).any(|i| region.q_min[i] > region.q_max[i]) {
        return Err(bad("q_min", "must be <= q_max".into()));
    }
    Ok(())
}

/// The best point found for one goal: its cost and where.
#[derive(Clone)]
struct Best {
    cost: f64,
    q: Vec<f64>,
    v: Vec<f64>,
}

/// The random sampling stage: the best sample of each goal.
fn sample_region(
    ev: &mut Evaluator<'_>,
    region: &Region,
    goals: &[Goal],
    opts: EstimateOptions,
) -> Result<Vec<Best>, EstimateError> {
    let n = region.q_min.len();
    let start = Best {
        cost: f64::INFINITY,
        q: vec![0.0; n],
        v: vec![0.0; n],
    };
    let mut best = vec![start; goals.len()];
    let mut rng = SplitMix(opts.seed);
    let (mut q, mut v) = (vec![0.0; n], vec![0.0; n]);
    for s in 0..opts.samples.max(1) {
        draw_sample(&mut rng, region, s, &mut q, &mut v);
        let e = ev
            .eval(&q, &v)
            .ok_or_else(|| EstimateError::Singular { q: q.clone() })?;
        for (g, b) in goals.iter().zip(best.iter_mut()) {
            let c = g.cost(&e);
            if c < b.cost {
                *b = Best {
                    cost: c,
                    q: q.clone(),
                    v: v.clone(),
                };
            }
        }
    }
    Ok(best)
}

/// Sample `s`: q uniform in the joint box; v uniform in the velocity box for even `s`, on
/// its corners for odd `s` (half the samples where |V| peaks).
fn draw_sample(rng: &mut SplitMix, region: &Region, s: usize, q: &mut [f64], v: &mut [f64]) {
    for i in 0..q.len() {
        q[i] = region.q_min[i] + rng.next_f64() * (region.q_max[i] - region.q_min[i]);
        let u = rng.next_f64();
        v[i] = region.v_max[i]
            * if s.is_multiple_of(2) {
                2.0 * u - 1.0
            } else if u < 0.5 {
                -1.0
            } else {
                1.0
            };
    }
}

/// The range of coordinate `k` of a compass search: q_k for k < n, then v_(k−n).
fn search_range(region: &Region, k: usize) -> (f64, f64) {
    let n = region.q_min.len();
    if k < n {
        (region.q_min[k], region.q_max[k])
    } else {
        (-region.v_max[k - n], region.v_max[k - n])
    }
}

/// Compass search for goal `g` from `start` within the region (over q, and v when the goal
/// depends on it), with `budget` evaluations; the best cost found.
fn compass_search(
    ev: &mut Evaluator<'_>,
    region: &Region,
    g: Goal,
    start: &Best,
    mut budget: usize,
) -> f64 {
    let n = start.q.len();
    let dims = if g.uses_v() { 2 * n } else { n };
    let lo = |k: usize| search_range(region, k).0;
    let hi = |k: usize| search_range(region, k).1;
    let mut step: Vec<f64> = (0..dims).map(|k| 0.1 * (hi(k) - lo(k))).collect();
    let mut point: Vec<f64> = start.q.iter().chain(&start.v).copied().collect();
    let mut cost = start.cost;
    while budget > 0 && step.iter().any(|s| *s > 1e-7) {
        let mut improved = false;
        for k in 0..dims {
            if step[k] <= 1e-7 {
                continue;
            }
            for dir in [1.0, -1.0] {
                if budget == 0 {
                    break;
                }
                let old = point[k];
                point[k] = (old + dir * step[k]).clamp(lo(k), hi(k));
                if point[k] == old {
                    continue;
                }
                budget -= 1;
                let c = ev.eval(&point[..n], &point[n..2 * n]).map(|e| g.cost(&e));
                match c {
                    Some(c) if c < cost => {
                        cost = c;
                        improved = true;
                        break;
                    }
                    _ => point[k] = old,
                }
            }
        }
        if !improved {
            for s in step.iter_mut() {
                *s *= 0.5;
            }
        }
    }
    cost
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{OmniDynamic, OmniDynamicParams, Scara2, Scara2Params};

    fn scara() -> Scara2 {
        Scara2::new(Scara2Params::default()).unwrap()
    }

    /// The SCARA closed form: M⁻¹ = (1/det) [[1/3, −(1/3 + c/2)], [−(1/3 + c/2), 5/3 + c]],
    /// det = 4/9 − c²/4 (m = l = 1). With τ̄ = (10, 10):
    /// row 0 of M⁻¹(1, 1)ᵀ = −(c/2)/det, smallest at c = 1: −0.5/(7/36) = −2.571 (Assumption 3
    /// as written fails on axis 0); with d̄ = (2, 2) the row-sum m̲_i on axis 1 is
    /// (|1/3 + c/2| + 5/3 + c)/det, largest at c = 1: 3.5/(7/36) = 18.
    #[test]
    fn scara_estimates_match_the_closed_form() {
        let model = scara();
        let region = Region::of_model(&model, &[6.0, 6.0]);
        let b = estimate(
            &model,
            &region,
            &[10.0, 10.0],
            &[2.0, 2.0],
            EstimateOptions {
                samples: 2000,
                ..EstimateOptions::default()
            },
        )
        .unwrap();
        let det = |c: f64| 4.0 / 9.0 - c * c / 4.0;
        let m_lower0 = (0..=20_000)
            .map(|k| {
                let c = (k as f64 / 20_000.0 * std::f64::consts::TAU).cos();
                (1.0 / 3.0 - (1.0 / 3.0 + c / 2.0)) / det(c)
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            (b.m_lower[0] - m_lower0).abs() < 1e-6,
            "{b:?} vs {m_lower0}"
        );
        let m_i1 = (1.0 / 3.0 + 0.5 + 5.0 / 3.0 + 1.0) / det(1.0);
        assert!((b.m_i[1] - m_i1).abs() < 1e-6, "{b:?} vs {m_i1}");
        assert!(b.m_lower_any.iter().zip(&b.m_lower).all(|(a, l)| a <= l));
        // V_M: V = s2 [−v2²/2 − v1 v2, v1²/2]: with |v| ≤ 6 it is large
        assert!(b.v_m.iter().all(|v| *v > 10.0), "{b:?}");
    }

    /// M constant and diagonal: m̲ = m̲_i = 1/m (1/I_z), V_M = b v̄ / m, exactly.
    #[test]
    fn dynamic_omni_bounds_are_exact() {
        let p = OmniDynamicParams::default();
        let model = OmniDynamic::new(p.clone()).unwrap();
        let region = Region::of_model(&model, &[0.3, 0.3, 0.5]);
        let b = estimate(
            &model,
            &region,
            &[14.0, 14.0, 5.0],
            &[1.0, 1.0, 0.2],
            EstimateOptions {
                samples: 200,
                ..EstimateOptions::default()
            },
        )
        .unwrap();
        let inv = [1.0 / p.mass, 1.0 / p.mass, 1.0 / p.inertia_z];
        for i in 0..3 {
            assert!((b.m_lower[i] - inv[i]).abs() < 1e-12);
            assert!((b.m_lower_any[i] - inv[i]).abs() < 1e-12);
            assert!((b.m_i[i] - inv[i]).abs() < 1e-12);
        }
        assert!((b.v_m[0] - p.damping * 0.3 / p.mass).abs() < 1e-9, "{b:?}");
        assert!((b.v_m[2] - p.damping_theta * 0.5 / p.inertia_z).abs() < 1e-9);
    }

    #[test]
    fn mismatched_inputs_are_named() {
        let model = scara();
        let region = Region::of_model(&model, &[1.0, 1.0]);
        let e = estimate(
            &model,
            &region,
            &[10.0],
            &[1.0, 1.0],
            EstimateOptions::default(),
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                EstimateError::Input {
                    field: "tau_bar",
                    ..
                }
            ),
            "{e}"
        );
    }
}
