//! Planar task-space paths p(t) ∈ ℝ² with analytic ṗ(t), and planar poses.

use serde::{Deserialize, Serialize};

use super::Trajectory;

/// A planar path in task space; ω in rad/s, lengths in m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "path", rename_all = "kebab-case")]
pub enum TaskPath {
    /// p(t) = c + r (cos(ωt + φ), sin(ωt + φ)).
    Circle {
        /// Centre c.
        center: [f64; 2],
        /// Radius r.
        radius: f64,
        /// Angular rate ω.
        omega: f64,
        /// Phase φ.
        #[serde(default)]
        phase: f64,
    },
    /// Lemniscate of Gerono: p(t) = c + (a sin s, b sin s cos s), s = ωt + φ.
    FigureEight {
        /// Centre c.
        center: [f64; 2],
        /// Half-width a (along x).
        a: f64,
        /// Height scale b (along y; the lobes reach ±b/2).
        b: f64,
        /// Rate ω.
        omega: f64,
        /// Phase φ.
        #[serde(default)]
        phase: f64,
    },
    /// p_i(t) = c_i + A_i sin(ω_i t + φ_i), per task axis.
    Sinusoid {
        /// Centre c.
        center: [f64; 2],
        /// Amplitudes A.
        amplitude: [f64; 2],
        /// Rates ω.
        omega: [f64; 2],
        /// Phases φ.
        #[serde(default)]
        phase: [f64; 2],
    },
}

impl TaskPath {
    /// p(t) and ṗ(t).
    pub fn eval2(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        match *self {
            TaskPath::Circle {
                center,
                radius,
                omega,
                phase,
            } => {
                let (s, c) = (omega * t + phase).sin_cos();
                (
                    [center[0] + radius * c, center[1] + radius * s],
                    [-radius * omega * s, radius * omega * c],
                )
            }
            TaskPath::FigureEight {
                center,
                a,
                b,
                omega,
                phase,
            } => {
                let (s, c) = (omega * t + phase).sin_cos();
                // y = b sin s cos s = (b/2) sin 2s; ẏ = b ω cos 2s
                let cos2 = c * c - s * s;
                (
                    [center[0] + a * s, center[1] + b * s * c],
                    [a * omega * c, b * omega * cos2],
                )
            }
            TaskPath::Sinusoid {
                center,
                amplitude,
                omega,
                phase,
            } => {
                let mut p = [0.0; 2];
                let mut v = [0.0; 2];
                for i in 0..2 {
                    let (s, c) = (omega[i] * t + phase[i]).sin_cos();
                    p[i] = center[i] + amplitude[i] * s;
                    v[i] = amplitude[i] * omega[i] * c;
                }
                (p, v)
            }
        }
    }

    /// The centre of the path.
    pub fn center(&self) -> [f64; 2] {
        match self {
            TaskPath::Circle { center, .. }
            | TaskPath::FigureEight { center, .. }
            | TaskPath::Sinusoid { center, .. } => *center,
        }
    }

    /// The slowest period of the path (s); `f64::INFINITY` for a still path.
    pub fn period(&self) -> f64 {
        let w = match self {
            TaskPath::Circle { omega, .. } | TaskPath::FigureEight { omega, .. } => omega.abs(),
            TaskPath::Sinusoid { omega, .. } => omega
                .iter()
                .map(|w| w.abs())
                .filter(|w| *w > 0.0)
                .fold(f64::INFINITY, f64::min),
        };
        if w > 0.0 && w.is_finite() {
            2.0 * std::f64::consts::PI / w
        } else {
            f64::INFINITY
        }
    }

    /// Every parameter finite.
    pub fn is_finite(&self) -> bool {
        let vals: Vec<f64> = match self {
            TaskPath::Circle {
                center,
                radius,
                omega,
                phase,
            } => vec![center[0], center[1], *radius, *omega, *phase],
            TaskPath::FigureEight {
                center,
                a,
                b,
                omega,
                phase,
            } => vec![center[0], center[1], *a, *b, *omega, *phase],
            TaskPath::Sinusoid {
                center,
                amplitude,
                omega,
                phase,
            } => [*center, *amplitude, *omega, *phase].concat(),
        };
        vals.iter().all(|v| v.is_finite())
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

/// A planar pose reference (x, y, θ): a task path for the position and
/// θ_ref(t) = θ0 + ω_θ t for the heading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanarPose {
    /// The position path.
    pub path: TaskPath,
    /// Initial heading θ0 (rad).
    #[serde(default)]
    pub heading: f64,
    /// Heading rate ω_θ (rad/s).
    #[serde(default)]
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

    fn check_derivative(tr: &dyn Trajectory) {
        let n = tr.dim();
        let (mut x1, mut x2, mut x, mut v, mut scratch) = (
            vec![0.0; n],
            vec![0.0; n],
            vec![0.0; n],
            vec![0.0; n],
            vec![0.0; n],
        );
        let h = 1e-6;
        for k in 0..200 {
            let t = 0.137 * k as f64;
            tr.eval(t, &mut x, &mut v);
            tr.eval(t + h, &mut x1, &mut scratch);
            tr.eval(t - h, &mut x2, &mut scratch);
            for i in 0..n {
                let fd = (x1[i] - x2[i]) / (2.0 * h);
                assert!(
                    (fd - v[i]).abs() < 1e-6,
                    "axis {i} at t = {t}: {} vs {fd}",
                    v[i]
                );
            }
        }
    }

    #[test]
    fn paths_have_analytic_derivatives() {
        check_derivative(&TaskPath::Circle {
            center: [1.0, 0.2],
            radius: 0.3,
            omega: 0.7,
            phase: 0.4,
        });
        check_derivative(&TaskPath::FigureEight {
            center: [1.0, 0.0],
            a: 0.3,
            b: 0.4,
            omega: 0.5,
            phase: 0.0,
        });
        check_derivative(&TaskPath::Sinusoid {
            center: [0.0, 1.0],
            amplitude: [0.2, 0.1],
            omega: [1.0, 2.0],
            phase: [0.0, 1.0],
        });
        check_derivative(&PlanarPose {
            path: TaskPath::Circle {
                center: [0.0, 0.0],
                radius: 0.5,
                omega: 0.1,
                phase: 0.0,
            },
            heading: 0.3,
            heading_rate: 0.02,
        });
    }

    #[test]
    fn circle_stays_on_its_radius_and_speed_bound_is_r_omega() {
        let c = TaskPath::Circle {
            center: [1.0, 0.5],
            radius: 0.3,
            omega: 2.0,
            phase: 0.0,
        };
        for k in 0..100 {
            let (p, _) = c.eval2(0.05 * k as f64);
            assert!(((p[0] - 1.0).hypot(p[1] - 0.5) - 0.3).abs() < 1e-12);
        }
        let sup = c.speed_bound(c.period(), 10_001);
        assert!((sup[0] - 0.6).abs() < 1e-6 && (sup[1] - 0.6).abs() < 1e-6);
    }
}
