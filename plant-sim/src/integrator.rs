//! Fixed-step RK4 with a zero-order hold on the input.

use nalgebra::DMatrix;

use crate::cholesky::{cholesky_solve_in_place, NotPositiveDefinite};
use crate::disturbance::DisturbanceEval;
use crate::model::PlantModel;
use protocol::Disturbance;

/// Classic fourth-order Runge–Kutta over one control period `dt`, split into `substeps`
/// equal steps. The input u is held constant over the period (ZOH); the disturbance is
/// evaluated at each stage time. All scratch space is allocated once.
#[derive(Debug, Clone)]
pub struct Rk4 {
    dt: f64,
    substeps: usize,
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
    mass: DMatrix<f64>,
    rhs: Vec<f64>,
    d: Vec<f64>,
    fric: Vec<f64>,
    tau: Vec<f64>,
}

impl Rk4 {
    /// An integrator for state vectors of length `state_len` of a model with `dof` axes.
    pub fn new(dt: f64, substeps: usize, state_len: usize, dof: usize) -> Self {
        Self {
            dt,
            substeps: substeps.max(1),
            k: std::array::from_fn(|_| vec![0.0; state_len]),
            tmp: vec![0.0; state_len],
            mass: DMatrix::zeros(dof, dof),
            rhs: vec![0.0; dof],
            d: vec![0.0; dof],
            fric: vec![0.0; dof],
            tau: vec![0.0; dof],
        }
    }

    /// The control period.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Substeps per period.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Integrates `state` from t to t + dt under input `u` (held) and disturbance `dist`.
    pub fn step(
        &mut self,
        model: &PlantModel,
        t: f64,
        state: &mut [f64],
        u: &[f64],
        dist: &Disturbance,
    ) -> Result<(), NotPositiveDefinite> {
        let h = self.dt / self.substeps as f64;
        let n = state.len();
        for s in 0..self.substeps {
            let t0 = t + s as f64 * h;
            for stage in 0..4 {
                let (ts, c) = match stage {
                    0 => (t0, 0.0),
                    1 | 2 => (t0 + 0.5 * h, 0.5 * h),
                    _ => (t0 + h, h),
                };
                for i in 0..n {
                    self.tmp[i] = if stage == 0 {
                        state[i]
                    } else {
                        state[i] + c * self.k[stage - 1][i]
                    };
                }
                let mut out = std::mem::take(&mut self.k[stage]);
                let r = self.derivative(model, ts, u, dist, &mut out);
                self.k[stage] = out;
                r?;
            }
            for i in 0..n {
                state[i] += h / 6.0
                    * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
            }
        }
        Ok(())
    }

    /// The state derivative at `self.tmp`, written into `out`.
    fn derivative(
        &mut self,
        model: &PlantModel,
        t: f64,
        u: &[f64],
        dist: &Disturbance,
        out: &mut [f64],
    ) -> Result<(), NotPositiveDefinite> {
        let n = model.dof();
        dist.eval(t, &mut self.d);
        match model {
            PlantModel::El(m) => {
                let (x, v) = self.tmp.split_at(n);
                // M v̇ = τ + d − (V + G) − friction
                m.bias(x, v, &mut self.rhs);
                self.fric.fill(0.0);
                m.friction(v, &mut self.fric);
                m.generalized_input(x, u, &mut self.tau);
                for i in 0..n {
                    self.rhs[i] = self.tau[i] + self.d[i] - self.rhs[i] - self.fric[i];
                }
                m.mass_matrix(x, &mut self.mass);
                cholesky_solve_in_place(&mut self.mass, &mut self.rhs)?;
                out[..n].copy_from_slice(v);
                out[n..2 * n].copy_from_slice(&self.rhs);
            }
            PlantModel::Velocity(m) => {
                m.velocity(&self.tmp, u, out);
                for i in 0..n {
                    out[i] += self.d[i];
                }
            }
        }
        Ok(())
    }
}
