//! Planar task-space paths p(t) ∈ ℝ² with analytic ṗ(t), as named in the fleet manifest.

use serde::{Deserialize, Serialize};

/// A planar path in task space; ω in rad/s, lengths in m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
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

impl TaskPath {
    /// The same path moved by `offset` and advanced by `phase` radians along its parameter
    /// (how many robots share one named reference).
    pub fn shifted(&self, offset: [f64; 2], phase: f64) -> TaskPath {
        let mut p = self.clone();
        match &mut p {
            TaskPath::Circle {
                center, phase: ph, ..
            }
            | TaskPath::FigureEight {
                center, phase: ph, ..
            } => {
                center[0] += offset[0];
                center[1] += offset[1];
                *ph += phase;
            }
            TaskPath::Sinusoid {
                center, phase: ph, ..
            } => {
                center[0] += offset[0];
                center[1] += offset[1];
                ph[0] += phase;
                ph[1] += phase;
            }
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_velocity_matches_finite_difference() {
        let paths = [
            TaskPath::Circle {
                center: [1.0, 0.2],
                radius: 0.3,
                omega: 0.7,
                phase: 0.4,
            },
            TaskPath::FigureEight {
                center: [1.0, 0.0],
                a: 0.3,
                b: 0.4,
                omega: 0.5,
                phase: 0.0,
            },
            TaskPath::Sinusoid {
                center: [0.0, 1.0],
                amplitude: [0.2, 0.1],
                omega: [1.0, 2.0],
                phase: [0.0, 1.0],
            },
        ];
        let h = 1e-6;
        for p in &paths {
            for k in 0..200 {
                let t = 0.137 * k as f64;
                let (_, v) = p.eval2(t);
                let (a, _) = p.eval2(t + h);
                let (b, _) = p.eval2(t - h);
                for i in 0..2 {
                    let fd = (a[i] - b[i]) / (2.0 * h);
                    assert!((fd - v[i]).abs() < 1e-6, "{p:?} axis {i} at {t}");
                }
            }
        }
    }

    #[test]
    fn circle_stays_on_radius_and_shift_moves_it() {
        let c = TaskPath::Circle {
            center: [1.0, 0.5],
            radius: 0.3,
            omega: 2.0,
            phase: 0.0,
        };
        for k in 0..100 {
            let (p, v) = c.eval2(0.05 * k as f64);
            assert!(((p[0] - 1.0).hypot(p[1] - 0.5) - 0.3).abs() < 1e-12);
            assert!((v[0].hypot(v[1]) - 0.6).abs() < 1e-12);
        }
        let s = c.shifted([0.1, -0.1], std::f64::consts::PI);
        let (p, _) = s.eval2(0.0);
        assert!((p[0] - 0.8).abs() < 1e-12 && (p[1] - 0.4).abs() < 1e-12);
    }
}
