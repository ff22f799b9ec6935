//! Reference trajectories x_ref(t) with analytic velocities ẋ_ref(t).
//!
//! * [`TaskPath`] (from `protocol`): planar paths (circle, figure-eight, sinusoid).
//! * [`ScaraIk`]: a task path turned into joint references of a two-link arm by inverse
//!   kinematics, with θ̇_ref = J(θ)⁻¹ ṗ.
//! * [`PlanarPose`]: a task path plus a heading, for planar mobile robots (x, y, θ).
//! * [`JointSinusoid`] (from `protocol`): per-axis sinusoids in joint (or any) space.
//! * `build`: the reference of a robot's resolved configuration.
//!
//! Every trajectory is evaluated without allocation into caller buffers.

mod build;
mod planar;
mod scara_ik;

pub use build::{reference_for, ReferenceError};
pub use planar::PlanarPose;
pub use protocol::{JointSinusoid, TaskPath};
pub use scara_ik::{Elbow, IkError, ScaraIk};

/// A reference trajectory of fixed dimension.
pub trait Trajectory: Send + Sync + std::fmt::Debug {
    /// Dimension of x_ref.
    fn dim(&self) -> usize;
    /// Writes x_ref(t) into `x` and ẋ_ref(t) into `v` (both of length `dim()`).
    fn eval(&self, t: f64, x: &mut [f64], v: &mut [f64]);

    /// sup over t ∈ [0, horizon] of |ẋ_ref,i(t)| per axis (v̄_r of Assumption 6), by dense
    /// sampling (`samples` points) — the trajectories here are smooth and periodic.
    fn speed_bound(&self, horizon: f64, samples: usize) -> Vec<f64> {
        let n = self.dim();
        let mut x = vec![0.0; n];
        let mut v = vec![0.0; n];
        let mut sup = vec![0.0f64; n];
        let samples = samples.max(2);
        for k in 0..samples {
            let t = horizon * k as f64 / (samples - 1) as f64;
            self.eval(t, &mut x, &mut v);
            for i in 0..n {
                sup[i] = sup[i].max(v[i].abs());
            }
        }
        sup
    }
}

impl Trajectory for TaskPath {
    fn dim(&self) -> usize {
        2
    }

    fn eval(&self, t: f64, x: &mut [f64], v: &mut [f64]) {
        let (p, pd) = self.eval2(t);
        x[..2].copy_from_slice(&p);
        v[..2].copy_from_slice(&pd);
    }
}

impl Trajectory for JointSinusoid {
    fn dim(&self) -> usize {
        JointSinusoid::dim(self)
    }

    fn eval(&self, t: f64, x: &mut [f64], v: &mut [f64]) {
        JointSinusoid::eval(self, t, x, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_bound_of_a_circle_is_r_omega() {
        let c = TaskPath::Circle {
            center: [1.0, 0.5],
            radius: 0.3,
            omega: 2.0,
            phase: 0.0,
        };
        let sup = c.speed_bound(c.period(), 10_001);
        assert!((sup[0] - 0.6).abs() < 1e-6 && (sup[1] - 0.6).abs() < 1e-6);
    }
}
