//! Planar pose references (x, y, θ) for mobile robots.

use super::{TaskPath, Trajectory};

/// A planar pose reference: a task path for the position and θ_ref(t) = θ0 + ω_θ t.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarPose {
    /// The position path.
    pub path: TaskPath,
    /// Initial heading θ0 (rad).
    pub heading: f64,
    /// Heading rate ω_θ (rad/s).
    pub heading_rate: f64,
}

impl Trajectory for PlanarPose {
    fn dim(&self) -> usize {
        3
    }

    fn eval(&self, t: f64, x: &mut [f64], v: &mut [f64]) {
        let (p, pd) = self.path.eval2(t);
        x[0] = p[0];
        x[1] = p[1];
        x[2] = self.heading + self.heading_rate * t;
        v[0] = pd[0];
        v[1] = pd[1];
        v[2] = self.heading_rate;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_and_position_derivatives() {
        let p = PlanarPose {
            path: TaskPath::Circle {
                center: [0.0, 0.0],
                radius: 0.5,
                omega: 0.1,
                phase: 0.0,
            },
            heading: 0.3,
            heading_rate: 0.02,
        };
        let (mut x, mut v, mut a, mut b, mut s) =
            ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
        let h = 1e-6;
        for k in 0..50 {
            let t = 0.7 * k as f64;
            p.eval(t, &mut x, &mut v);
            p.eval(t + h, &mut a, &mut s);
            p.eval(t - h, &mut b, &mut s);
            for i in 0..3 {
                assert!(((a[i] - b[i]) / (2.0 * h) - v[i]).abs() < 1e-7);
            }
        }
    }
}
