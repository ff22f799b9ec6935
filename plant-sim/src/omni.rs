//! The kinematic omnidirectional mobile robot of the paper's third platform.

use crate::model::VelocityModel;

pub use protocol::OmniParams;

/// ẋ = R(θ) u + d with pose (x, y, θ), body-frame u = (v_x, v_y, ω) and
/// R(θ) = [[cos θ, −sin θ, 0], [sin θ, cos θ, 0], [0, 0, 1]].
///
/// The paper prints R = [[cos, sin, 0], [sin, −cos, 0], [0, 0, 1]], a reflection
/// (det = −1); the proper rotation is used here.
#[derive(Debug, Clone)]
pub struct OmniKinematic {
    p: OmniParams,
}

impl OmniKinematic {
    /// Builds the model; limits must be finite and positive.
    pub fn new(p: OmniParams) -> Result<Self, crate::ModelError> {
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
}

impl VelocityModel for OmniKinematic {
    fn dof(&self) -> usize {
        3
    }

    fn velocity(&self, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        xdot[0] = c * u[0] - s * u[1];
        xdot[1] = s * u[0] + c * u[1];
        xdot[2] = u[2];
    }

    fn u_limit(&self) -> &[f64] {
        &self.p.u_max
    }
}
