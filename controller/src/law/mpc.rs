//! Linear MPC with input constraints: the paper's "MPC" baseline, for velocity-input robots.
//! Each step solves a QP with Clarabel (interior point, pure Rust, Apache-2.0, maintained by
//! the Oxford control group; chosen over OSQP's Rust bindings, which wrap C).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use super::output::{check_inputs, LawOutput, Measurement};
use super::Frame;
use crate::error::{check_positive, ParamError};
use crate::funnel::Funnel;

/// Model x_{k+1} = x_k + h u_k (world axes, u the world velocity), horizon N, cost
/// Σ_{k=1..N} (x_k − r_k)ᵀ Q (x_k − r_k) + Σ_{k=0..N−1} u_kᵀ R u_k, subject to |u_k| ⪯ v̄.
///
/// The law sees x_ref(t) only, so the reference over the horizon is extrapolated linearly from
/// the last two samples: r_k = x_ref + k h ṙ. Condensed over U = (u_0, …, u_{N−1}), axis-major:
/// x_k = x_0 + h Σ_{j<k} u_j, so the QP is ½ Uᵀ P U + qᵀ U with P = 2(h² LᵀQ̄L + R̄),
/// q = 2h LᵀQ̄(x_0 1 − r), L the lower-triangular ones. u_0 is applied (rotated into the body
/// frame where needed). If the solver fails, the command is the previous one clamped (counted
/// in [`MpcLaw::solver_failures`]); it is always finite and within v̄.
#[derive(Debug)]
pub struct MpcLaw {
    rho_x: Funnel,
    v_bar: DVector<f64>,
    q: DVector<f64>,
    r: DVector<f64>,
    horizon: usize,
    h: f64,
    frame: Frame,
    u_bound: DVector<f64>,
    /// P (fixed), as an upper-triangular CSC matrix.
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    prev_ref: Option<(f64, DVector<f64>)>,
    last_u: DVector<f64>,
    failures: u64,
    out: LawOutput,
}

impl Clone for MpcLaw {
    fn clone(&self) -> Self {
        Self {
            rho_x: self.rho_x.clone(),
            v_bar: self.v_bar.clone(),
            q: self.q.clone(),
            r: self.r.clone(),
            horizon: self.horizon,
            h: self.h,
            frame: self.frame,
            u_bound: self.u_bound.clone(),
            p: self.p.clone(),
            a: self.a.clone(),
            b: self.b.clone(),
            prev_ref: self.prev_ref.clone(),
            last_u: self.last_u.clone(),
            failures: self.failures,
            out: self.out.clone(),
        }
    }
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .build()
        .unwrap_or_default()
}

impl MpcLaw {
    /// Builds the law; `h` is the prediction step (the control period by default).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        rho_x: Funnel,
        v_bar: &[f64],
        q: &[f64],
        r: &[f64],
        horizon: usize,
        h: f64,
        frame: Frame,
    ) -> Result<Self, ParamError> {
        let n = rho_x.dim();
        check_positive("v_bar", v_bar, n)?;
        check_positive("mpc.q", q, n)?;
        check_positive("mpc.r", r, n)?;
        if !(1..=200).contains(&horizon) {
            return Err(ParamError::new(
                "mpc.horizon",
                horizon as f64,
                "must be 1 to 200 steps",
            ));
        }
        if !h.is_finite() || h <= 0.0 {
            return Err(ParamError::new("mpc.dt", h, "must be finite and > 0"));
        }
        frame.check(n)?;
        let nv = n * horizon;
        // P = 2 (h² Lᵀ Q̄ L + R̄), block-diagonal per axis; (LᵀL)_{jk} = N − max(j, k)
        let mut pd = DMatrix::zeros(nv, nv);
        for a in 0..n {
            for j in 0..horizon {
                for k in 0..horizon {
                    let ltl = (horizon - j.max(k)) as f64;
                    let mut v = 2.0 * h * h * q[a] * ltl;
                    if j == k {
                        v += 2.0 * r[a];
                    }
                    pd[(a * horizon + j, a * horizon + k)] = v;
                }
            }
        }
        let rows: Vec<Vec<f64>> = (0..nv)
            .map(|i| {
                (0..nv)
                    .map(|j| if j >= i { pd[(i, j)] } else { 0.0 })
                    .collect()
            })
            .collect();
        let p = CscMatrix::from(rows.iter().map(|r| r.iter()));
        // [I; −I] U ≤ [v̄; v̄]
        let a_rows: Vec<Vec<f64>> = (0..2 * nv)
            .map(|i| {
                (0..nv)
                    .map(|j| {
                        if i == j {
                            1.0
                        } else if i == j + nv {
                            -1.0
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let a = CscMatrix::from(a_rows.iter().map(|r| r.iter()));
        let b: Vec<f64> = (0..2 * nv).map(|i| v_bar[(i % nv) / horizon]).collect();
        let v_bar = DVector::from_column_slice(v_bar);
        Ok(Self {
            u_bound: frame.sent_bound(&v_bar),
            rho_x,
            v_bar,
            q: DVector::from_column_slice(q),
            r: DVector::from_column_slice(r),
            horizon,
            h,
            frame,
            p,
            a,
            b,
            prev_ref: None,
            last_u: DVector::zeros(n),
            failures: 0,
            out: LawOutput::new(n, false),
        })
    }

    /// Configuration dimension n.
    pub fn dim(&self) -> usize {
        self.v_bar.len()
    }

    /// The bound of the sent command.
    pub fn body_bound(&self) -> &DVector<f64> {
        &self.u_bound
    }

    /// Steps at which the QP solver did not return a solution.
    pub fn solver_failures(&self) -> u64 {
        self.failures
    }

    /// One step: builds the linear term and solves the QP (allocates: the solver does).
    pub fn step(&mut self, t: f64, m: &Measurement<'_>, x_ref: &[f64]) -> &LawOutput {
        let n = self.dim();
        if let Err(fault) = check_inputs(n, t, m, x_ref, false) {
            return self.out.fail(fault);
        }
        let (nh, h) = (self.horizon, self.h);
        let rdot: Vec<f64> = match &self.prev_ref {
            Some((t0, r0)) if t > *t0 => (0..n).map(|i| (x_ref[i] - r0[i]) / (t - t0)).collect(),
            _ => vec![0.0; n],
        };
        // q = 2h Lᵀ Q̄ (x0 − r): entry j of axis a = 2 h q_a Σ_{k=j+1..N} (x0 − r_k)
        let mut lin = vec![0.0; n * nh];
        for a in 0..n {
            let mut acc = 0.0;
            for k in (1..=nh).rev() {
                acc += m.x[a] - (x_ref[a] + k as f64 * h * rdot[a]);
                lin[a * nh + k - 1] = 2.0 * h * self.q[a] * acc;
            }
        }
        let cones = [SupportedConeT::NonnegativeConeT(2 * n * nh)];
        let solved = DefaultSolver::new(&self.p, &lin, &self.a, &self.b, &cones, settings())
            .ok()
            .and_then(|mut s| {
                s.solve();
                matches!(
                    s.solution.status,
                    SolverStatus::Solved | SolverStatus::AlmostSolved
                )
                .then(|| (0..n).map(|a| s.solution.x[a * nh]).collect::<Vec<f64>>())
            });
        let o = &mut self.out;
        o.fault = None;
        match solved {
            Some(u0) if u0.iter().all(|u| u.is_finite()) => {
                for a in 0..n {
                    self.last_u[a] = u0[a].clamp(-self.v_bar[a], self.v_bar[a]);
                }
            }
            _ => self.failures += 1,
        }
        for i in 0..n {
            let e = m.x[i] - x_ref[i];
            let rho = self.rho_x.rho_axis(i, t);
            o.e_x[i] = e;
            o.rho_x[i] = rho;
            o.eps_x[i] = e / rho;
            o.v_r[i] = self.last_u[i];
            o.u[i] = self.last_u[i];
        }
        match &mut self.prev_ref {
            Some((t0, r0)) => {
                *t0 = t;
                r0.copy_from_slice(x_ref);
            }
            None => self.prev_ref = Some((t, DVector::from_column_slice(x_ref))),
        }
        self.frame.to_sent(m.x, &mut o.u);
        o.u_demand.copy_from(&o.u);
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(v_bar: f64) -> MpcLaw {
        MpcLaw::new(
            Funnel::uniform("x", 1, 1.0, 0.1, 0.1).unwrap(),
            &[v_bar],
            &[10.0],
            &[0.01],
            20,
            0.05,
            Frame::World,
        )
        .unwrap()
    }

    /// Unconstrained by a far-away bound, one step of MPC on x⁺ = x + h u matches the
    /// closed-form LQ solution of the condensed problem: U* = −P⁻¹q.
    #[test]
    fn unconstrained_step_is_the_least_squares_solution() {
        let mut l = law(1e6);
        let out = l.step(
            0.0,
            &Measurement {
                x: &[1.0],
                v: &[0.0],
            },
            &[0.0],
        );
        let (nh, h, q, r) = (20usize, 0.05, 10.0, 0.01);
        let p = DMatrix::from_fn(nh, nh, |j, k| {
            2.0 * h * h * q * (nh - j.max(k)) as f64 + if j == k { 2.0 * r } else { 0.0 }
        });
        let lin = DVector::from_fn(nh, |j, _| 2.0 * h * q * (nh - j) as f64 * 1.0);
        let u = -p.lu().solve(&lin).unwrap();
        assert!(
            (out.u[0] - u[0]).abs() < 1e-6 * u[0].abs(),
            "{} vs {}",
            out.u[0],
            u[0]
        );
    }

    #[test]
    fn constrained_step_respects_the_bound() {
        let mut l = law(0.1);
        let out = l.step(
            0.0,
            &Measurement {
                x: &[5.0],
                v: &[0.0],
            },
            &[0.0],
        );
        assert!((out.u[0] + 0.1).abs() < 1e-6, "{}", out.u[0]);
        assert_eq!(l.solver_failures(), 0);
    }
}
