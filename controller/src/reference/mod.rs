//! Reference trajectories x_ref(t) with analytic velocities ẋ_ref(t).
//!
//! * [`TaskPath`]: planar paths in task space (circle, figure-eight, sinusoid).
//! * [`ScaraIk`]: a task path turned into joint references of a two-link arm by inverse
//!   kinematics, with θ̇_ref = J(θ)⁻¹ ṗ.
//! * [`PlanarPose`]: a task path plus a heading, for planar mobile robots (x, y, θ).
//! * [`JointSinusoid`]: per-axis sinusoids in joint (or any) space.
//!
//! Every trajectory is evaluated without allocation into caller buffers.

mod joint;
mod scara_ik;
mod task;

pub use joint::JointSinusoid;
pub use scara_ik::{Elbow, IkError, ScaraIk};
pub use task::{PlanarPose, TaskPath};

/// A reference trajectory of fixed dimension.
pub trait Trajectory {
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
