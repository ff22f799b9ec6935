//! The dynamic omnidirectional robot: the mobile robot in Euler–Lagrange form, so the
//! paper's two-stage law runs on it (beside the kinematic [`crate::OmniKinematic`]).

use nalgebra::DMatrix;

use crate::model::ElModel;

pub use protocol::OmniDynamicParams;

/// A rigid planar body with pose q = (x, y, θ) driven by body-frame force and torque
/// u = (F_x, F_y, T):
///
/// M q̈ + D q̇ = R(θ) u + d,  M = diag(m, m, I_z),  D = diag(b, b, b_θ),
/// R(θ) = [[cos θ, −sin θ, 0], [sin θ, cos θ, 0], [0, 0, 1]].
///
/// In the paper's terms V(q, q̇) = D q̇ (no Coriolis term: M is constant), G = 0, and the
/// actuator limit |u_i| ≤ u_max\[i\] holds per *body* axis.
#[derive(Debug, Clone)]
pub struct OmniDynamic {
    p: OmniDynamicParams,
}

impl OmniDynamic {
    /// Builds the model; `Err` names the parameter that is out of range.
    pub fn new(p: OmniDynamicParams) -> Result<Self, crate::ModelError> {
        for (field, v) in [("mass", p.mass), ("inertia_z", p.inertia_z)] {
            if !v.is_finite() || v <= 0.0 {
                return Err(crate::ModelError::new(field, v, "must be finite and > 0"));
            }
        }
        for (field, v) in [("damping", p.damping), ("damping_theta", p.damping_theta)] {
            if !v.is_finite() || v < 0.0 {
                return Err(crate::ModelError::new(field, v, "must be finite and >= 0"));
            }
        }
        for (i, v) in p.u_max.iter().enumerate() {
            if !v.is_finite() || *v <= 0.0 {
                return Err(crate::ModelError::new(
                    format!("u_max[{i}]"),
                    *v,
                    "must be finite and > 0",
                ));
            }
        }
        Ok(Self { p })
    }

    /// The parameters.
    pub fn params(&self) -> &OmniDynamicParams {
        &self.p
    }
}

impl ElModel for OmniDynamic {
    fn dof(&self) -> usize {
        3
    }

    fn mass_matrix(&self, _x: &[f64], m: &mut DMatrix<f64>) {
        m.fill(0.0);
        m[(0, 0)] = self.p.mass;
        m[(1, 1)] = self.p.mass;
        m[(2, 2)] = self.p.inertia_z;
    }

    fn bias(&self, _x: &[f64], v: &[f64], h: &mut [f64]) {
        h[0] = self.p.damping * v[0];
        h[1] = self.p.damping * v[1];
        h[2] = self.p.damping_theta * v[2];
    }

    fn tau_limit(&self) -> &[f64] {
        &self.p.u_max
    }

    fn generalized_input(&self, x: &[f64], u: &[f64], tau: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        tau[0] = c * u[0] - s * u[1];
        tau[1] = s * u[0] + c * u[1];
        tau[2] = u[2];
    }

    fn actuator_input(&self, x: &[f64], tau: &[f64], u: &mut [f64]) {
        // R(θ) is orthogonal: u = R(θ)ᵀ τ
        let (s, c) = x[2].sin_cos();
        u[0] = c * tau[0] + s * tau[1];
        u[1] = -s * tau[0] + c * tau[1];
        u[2] = tau[2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Plant, PlantModel};
    use protocol::Disturbance;

    #[test]
    fn actuator_input_inverts_the_body_frame_map() {
        let m = OmniDynamic::new(OmniDynamicParams::default()).unwrap();
        let x = [0.3, -1.0, 2.1];
        let tau = [1.5, -0.7, 0.2];
        let mut u = [0.0; 3];
        m.actuator_input(&x, &tau, &mut u);
        let mut back = [0.0; 3];
        m.generalized_input(&x, &u, &mut back);
        for (a, b) in back.iter().zip(&tau) {
            assert!((a - b).abs() < 1e-14, "{back:?} vs {tau:?}");
        }
    }

    /// A constant body-frame push on a robot turned by θ accelerates it along R(θ) e_x:
    /// v(t) = (F/b)(1 − e^{−b t/m}) along that direction, closed form.
    #[test]
    fn body_force_accelerates_along_the_heading_with_first_order_damping() {
        let p = OmniDynamicParams::default();
        let (m, b) = (p.mass, p.damping);
        let th = 0.7;
        let mut plant = Plant::new(
            PlantModel::El(Box::new(OmniDynamic::new(p).unwrap())),
            &[0.0, 0.0, th],
            &[0.0; 3],
            1e-3,
            1,
            Disturbance::None,
        )
        .unwrap();
        let f = 10.0;
        for _ in 0..2000 {
            plant.step(&[f, 0.0, 0.0]).unwrap();
        }
        let speed = (f / b) * (1.0 - (-b * 2.0 / m).exp());
        let v = plant.v();
        assert!((v[0] - speed * th.cos()).abs() < 1e-9, "{v}");
        assert!((v[1] - speed * th.sin()).abs() < 1e-9, "{v}");
        assert_eq!(v[2], 0.0);
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = OmniDynamic::new(OmniDynamicParams {
            inertia_z: 0.0,
            ..OmniDynamicParams::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "inertia_z");
        let e = OmniDynamic::new(OmniDynamicParams {
            u_max: [1.0, f64::NAN, 1.0],
            ..OmniDynamicParams::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "u_max[1]");
    }
}
