//! The frame a robot takes its command in: world axes, or the body frame of a planar
//! robot with pose (x, y, θ) — the omnidirectional robot, kinematic or dynamic.

use nalgebra::DVector;

use crate::error::ParamError;

/// In which frame the robot takes its command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// The command is applied as is (ẋ = u + d, or M ẍ + V + G = τ + d).
    World,
    /// A planar robot with pose (x, y, θ) at indices (0, 1, `heading`) and body-frame
    /// inputs: ẋ = R(θ) u + d (kinematic) or M ẍ = R(θ) u + d (dynamic), so the law sends
    /// u = R(θ)ᵀ u_w for its world-axis command u_w.
    PlanarBody {
        /// Index of θ in the configuration (2 for (x, y, θ)).
        heading: usize,
    },
}

impl Frame {
    /// Checks the frame fits an n-dimensional configuration.
    pub fn check(self, n: usize) -> Result<(), ParamError> {
        if let Frame::PlanarBody { heading } = self {
            if n < 3 || heading >= n || heading < 2 {
                return Err(ParamError::new(
                    "frame.heading",
                    heading as f64,
                    format!("a planar body frame needs (x, y, θ) with θ at index ≥ 2 < n = {n}"),
                ));
            }
        }
        Ok(())
    }

    /// The largest value each component of the sent command can take when the world-axis
    /// command is bounded by `bar` per axis: `bar` itself in the world frame; in a planar
    /// body frame the rotation keeps ‖(u_x, u_y)‖ but not the per-axis values, so the two
    /// linear axes reach ‖(bar_x, bar_y)‖.
    pub fn sent_bound(self, bar: &DVector<f64>) -> DVector<f64> {
        let mut b = bar.clone();
        if let Frame::PlanarBody { .. } = self {
            let lin = bar[0].hypot(bar[1]);
            b[0] = lin;
            b[1] = lin;
        }
        b
    }

    /// Rotates the world-axis command `u` in place into this frame at configuration `x`:
    /// u ← R(θ)ᵀ u on the linear part, R(θ) = [[c, −s], [s, c]].
    pub fn to_sent(self, x: &[f64], u: &mut DVector<f64>) {
        if let Frame::PlanarBody { heading } = self {
            let (s, c) = x[heading].sin_cos();
            let (wx, wy) = (u[0], u[1]);
            u[0] = c * wx + s * wy;
            u[1] = -s * wx + c * wy;
        }
    }
}
