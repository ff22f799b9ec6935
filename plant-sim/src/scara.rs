//! The two-link SCARA arm of the paper (after Spong): two uniform rods of mass m, length l.

use nalgebra::DMatrix;

use crate::model::ElModel;

pub use protocol::Scara2Params;

/// The paper's SCARA model:
///
/// M(θ) = m l² [[5/3 + c2, 1/3 + c2/2], [1/3 + c2/2, 1/3]]
/// V(θ, θ̇) = m l² s2 [−θ̇2²/2 − θ̇1 θ̇2, θ̇1²/2]
/// G(θ) = m g l [3/2 c1 + 1/2 c12, 1/2 c12]
#[derive(Debug, Clone)]
pub struct Scara2 {
    p: Scara2Params,
}

impl Scara2 {
    /// Builds the model; `Err` names the parameter that is not finite or not positive.
    pub fn new(p: Scara2Params) -> Result<Self, crate::ModelError> {
        for (field, v) in [
            ("m", p.m),
            ("l", p.l),
            ("tau_max[0]", p.tau_max[0]),
            ("tau_max[1]", p.tau_max[1]),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(crate::ModelError::new(field, v, "must be finite and > 0"));
            }
        }
        if !p.g.is_finite() {
            return Err(crate::ModelError::new("g", p.g, "must be finite"));
        }
        Ok(Self { p })
    }

    /// The parameters.
    pub fn params(&self) -> &Scara2Params {
        &self.p
    }
}

impl ElModel for Scara2 {
    fn dof(&self) -> usize {
        2
    }

    fn mass_matrix(&self, x: &[f64], m: &mut DMatrix<f64>) {
        let k = self.p.m * self.p.l * self.p.l;
        let c2 = x[1].cos();
        m[(0, 0)] = k * (5.0 / 3.0 + c2);
        m[(0, 1)] = k * (1.0 / 3.0 + 0.5 * c2);
        m[(1, 0)] = m[(0, 1)];
        m[(1, 1)] = k / 3.0;
    }

    fn bias(&self, x: &[f64], v: &[f64], h: &mut [f64]) {
        let k = self.p.m * self.p.l * self.p.l;
        let s2 = x[1].sin();
        let c1 = x[0].cos();
        let c12 = (x[0] + x[1]).cos();
        let mgl = self.p.m * self.p.g * self.p.l;
        h[0] = k * s2 * (-0.5 * v[1] * v[1] - v[0] * v[1]) + mgl * (1.5 * c1 + 0.5 * c12);
        h[1] = k * s2 * (0.5 * v[0] * v[0]) + mgl * 0.5 * c12;
    }

    fn tau_limit(&self) -> &[f64] {
        &self.p.tau_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's M is Spong's general form for two uniform rods (lc = l/2, I = m l²/12).
    #[test]
    fn mass_matrix_is_spongs_for_uniform_rods() {
        let s = Scara2::new(Scara2Params {
            m: 1.3,
            l: 0.7,
            ..Default::default()
        })
        .unwrap();
        let (m, l) = (1.3, 0.7);
        let (lc, i) = (l / 2.0, m * l * l / 12.0);
        let mut mm = DMatrix::zeros(2, 2);
        for th2 in [-2.0f64, -0.3, 0.0, 0.9, 2.5] {
            s.mass_matrix(&[0.4, th2], &mut mm);
            let c2 = th2.cos();
            let m11 = m * lc * lc + m * (l * l + lc * lc + 2.0 * l * lc * c2) + 2.0 * i;
            let m12 = m * (lc * lc + l * lc * c2) + i;
            let m22 = m * lc * lc + i;
            assert!((mm[(0, 0)] - m11).abs() < 1e-12);
            assert!((mm[(0, 1)] - m12).abs() < 1e-12);
            assert!((mm[(1, 1)] - m22).abs() < 1e-12);
        }
    }

    /// V must be the Christoffel form of M: for the kinetic energy K = ½ v'Mv,
    /// V_i = Σ_jk (∂M_ij/∂x_k − ½ ∂M_jk/∂x_i) v_j v_k. Checked by finite differences of M.
    #[test]
    fn coriolis_terms_follow_from_mass_matrix() {
        let s = Scara2::new(Scara2Params::default()).unwrap();
        let x = [0.3, 0.8];
        let v = [1.1, -0.7];
        let h = 1e-6;
        let mut dm = [DMatrix::zeros(2, 2), DMatrix::zeros(2, 2)];
        for k in 0..2 {
            let (mut a, mut b) = (DMatrix::zeros(2, 2), DMatrix::zeros(2, 2));
            let mut xp = x;
            xp[k] += h;
            s.mass_matrix(&xp, &mut a);
            let mut xm = x;
            xm[k] -= h;
            s.mass_matrix(&xm, &mut b);
            dm[k] = (a - b) / (2.0 * h);
        }
        let mut bias = [0.0; 2];
        s.bias(&x, &v, &mut bias);
        for i in 0..2 {
            let mut c = 0.0;
            for j in 0..2 {
                for k in 0..2 {
                    c += (dm[k][(i, j)] - 0.5 * dm[i][(j, k)]) * v[j] * v[k];
                }
            }
            assert!((bias[i] - c).abs() < 1e-7, "axis {i}: {} vs {c}", bias[i]);
        }
    }

    #[test]
    fn holding_the_vertical_arm_needs_2mgl() {
        let s = Scara2::new(Scara2Params {
            g: 9.81,
            ..Default::default()
        })
        .unwrap();
        let mut h = [0.0; 2];
        s.bias(&[0.0, 0.0], &[0.0, 0.0], &mut h);
        assert!((h[0] - 2.0 * 9.81).abs() < 1e-12);
        assert!(Scara2::new(Scara2Params {
            m: -1.0,
            ..Default::default()
        })
        .is_err());
    }
}
