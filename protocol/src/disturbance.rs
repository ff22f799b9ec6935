//! Disturbance scenarios d(t): none, sinusoid, step, impulse ("sudden jerk"), seeded bounded
//! noise, and sums of these. Per-axis vectors of length 1 apply to every axis.

use serde::{Deserialize, Serialize};

use crate::FieldError as ModelError;

/// A disturbance scenario, evaluated at any time t (deterministic for a given seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Disturbance {
    /// d = 0.
    #[default]
    None,
    /// d_i = A_i sin(ω_i t + φ_i), ω in rad/s.
    Sinusoid {
        /// Amplitudes A.
        amplitude: Vec<f64>,
        /// Angular frequencies ω (rad/s).
        omega: Vec<f64>,
        /// Phases φ (rad).
        #[serde(default)]
        phase: Vec<f64>,
    },
    /// d_i = D_i for t ≥ start.
    Step {
        /// Magnitudes D.
        magnitude: Vec<f64>,
        /// Start time (s).
        start: f64,
    },
    /// A rectangular pulse, the paper's "sudden jerk": d_i = D_i for start ≤ t < start + duration.
    Impulse {
        /// Magnitudes D.
        magnitude: Vec<f64>,
        /// Start time (s).
        start: f64,
        /// Duration (s).
        duration: f64,
    },
    /// Bounded uniform noise d_i ∈ [−B_i, B_i], held constant over intervals of `hold` s,
    /// from a seeded counter-based generator (so d(t) is a pure function of t and seed).
    Noise {
        /// Bounds B.
        bound: Vec<f64>,
        /// Seed.
        seed: u64,
        /// Hold interval (s), > 0.
        hold: f64,
    },
    /// The sum of several scenarios.
    Sum {
        /// The terms.
        terms: Vec<Disturbance>,
    },
}

fn axis(v: &[f64], i: usize) -> f64 {
    match v.len() {
        0 => 0.0,
        1 => v[0],
        _ => v.get(i).copied().unwrap_or(0.0),
    }
}

/// SplitMix64 finaliser: a well-mixed 64-bit hash.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Disturbance {
    /// Checks every vector has length 1 or `n` and every value is finite.
    pub fn validate(&self, n: usize) -> Result<(), ModelError> {
        let vecs = |name: &str, v: &[f64]| -> Result<(), ModelError> {
            if !(v.len() == 1 || v.len() == n) {
                return Err(ModelError::new(
                    format!("disturbance.{name}"),
                    v.len() as f64,
                    format!("has {} axes, expected 1 or {n}", v.len()),
                ));
            }
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(ModelError::new(
                    format!("disturbance.{name}[{i}]"),
                    *x,
                    "must be finite",
                ));
            }
            Ok(())
        };
        let scalar = |name: &str, x: f64, positive: bool| -> Result<(), ModelError> {
            if !x.is_finite() || (positive && x <= 0.0) {
                return Err(ModelError::new(
                    format!("disturbance.{name}"),
                    x,
                    if positive {
                        "must be finite and > 0"
                    } else {
                        "must be finite"
                    },
                ));
            }
            Ok(())
        };
        match self {
            Disturbance::None => Ok(()),
            Disturbance::Sinusoid {
                amplitude,
                omega,
                phase,
            } => {
                vecs("amplitude", amplitude)?;
                vecs("omega", omega)?;
                if !phase.is_empty() {
                    vecs("phase", phase)?;
                }
                Ok(())
            }
            Disturbance::Step { magnitude, start } => {
                vecs("magnitude", magnitude)?;
                scalar("start", *start, false)
            }
            Disturbance::Impulse {
                magnitude,
                start,
                duration,
            } => {
                vecs("magnitude", magnitude)?;
                scalar("start", *start, false)?;
                scalar("duration", *duration, true)
            }
            Disturbance::Noise { bound, hold, .. } => {
                vecs("bound", bound)?;
                scalar("hold", *hold, true)
            }
            Disturbance::Sum { terms } => terms.iter().try_for_each(|d| d.validate(n)),
        }
    }

    /// d_i(t).
    pub fn axis_at(&self, t: f64, i: usize) -> f64 {
        match self {
            Disturbance::None => 0.0,
            Disturbance::Sinusoid {
                amplitude,
                omega,
                phase,
            } => axis(amplitude, i) * (axis(omega, i) * t + axis(phase, i)).sin(),
            Disturbance::Step { magnitude, start } => {
                if t >= *start {
                    axis(magnitude, i)
                } else {
                    0.0
                }
            }
            Disturbance::Impulse {
                magnitude,
                start,
                duration,
            } => {
                if t >= *start && t < start + duration {
                    axis(magnitude, i)
                } else {
                    0.0
                }
            }
            Disturbance::Noise { bound, seed, hold } => {
                let k = (t / hold).floor() as i64 as u64;
                let h = splitmix(seed ^ splitmix(k ^ splitmix(i as u64 + 1)));
                let u = (h >> 11) as f64 / (1u64 << 53) as f64; // [0, 1)
                axis(bound, i) * (2.0 * u - 1.0)
            }
            Disturbance::Sum { terms } => terms.iter().map(|d| d.axis_at(t, i)).sum(),
        }
    }

    /// Writes d(t) into `out`.
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.axis_at(t, i);
        }
    }

    /// An upper bound on |d_i(t)| over all t (for comparing with a manifest's d̄).
    pub fn bound(&self, i: usize) -> f64 {
        match self {
            Disturbance::None => 0.0,
            Disturbance::Sinusoid { amplitude, .. } => axis(amplitude, i).abs(),
            Disturbance::Step { magnitude, .. } | Disturbance::Impulse { magnitude, .. } => {
                axis(magnitude, i).abs()
            }
            Disturbance::Noise { bound, .. } => axis(bound, i).abs(),
            Disturbance::Sum { terms } => terms.iter().map(|d| d.bound(i)).sum(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenarios_evaluate_as_documented() {
        let s = Disturbance::Sinusoid {
            amplitude: vec![2.0],
            omega: vec![1.0],
            phase: vec![],
        };
        assert!((s.axis_at(std::f64::consts::FRAC_PI_2, 1) - 2.0).abs() < 1e-12);
        let j = Disturbance::Impulse {
            magnitude: vec![30.0, -10.0],
            start: 5.0,
            duration: 0.2,
        };
        assert_eq!(j.axis_at(4.999, 0), 0.0);
        assert_eq!(j.axis_at(5.0, 0), 30.0);
        assert_eq!(j.axis_at(5.1, 1), -10.0);
        assert_eq!(j.axis_at(5.2, 0), 0.0);
        let sum = Disturbance::Sum {
            terms: vec![s.clone(), j.clone()],
        };
        assert!((sum.axis_at(5.1, 0) - (30.0 + 2.0 * 5.1f64.sin())).abs() < 1e-12);
        assert_eq!(sum.bound(0), 32.0);
    }

    #[test]
    fn noise_is_bounded_seeded_and_held() {
        let n = Disturbance::Noise {
            bound: vec![0.5],
            seed: 7,
            hold: 0.01,
        };
        let mut sum = 0.0;
        for k in 0..10_000 {
            let t = k as f64 * 0.001;
            let d = n.axis_at(t, 0);
            assert!(d.abs() <= 0.5);
            sum += d;
        }
        assert!((sum / 10_000.0).abs() < 0.05, "mean {sum}");
        assert_eq!(n.axis_at(0.0101, 0), n.axis_at(0.0199, 0));
        assert_ne!(n.axis_at(0.0101, 0), n.axis_at(0.0201, 0));
        assert_ne!(n.axis_at(0.5, 0), n.axis_at(0.5, 1));
        let other = Disturbance::Noise {
            bound: vec![0.5],
            seed: 8,
            hold: 0.01,
        };
        assert_ne!(n.axis_at(0.5, 0), other.axis_at(0.5, 0));
    }

    #[test]
    fn validation_names_the_field() {
        let e = Disturbance::Impulse {
            magnitude: vec![1.0, 2.0, 3.0],
            start: 1.0,
            duration: 0.1,
        }
        .validate(2)
        .unwrap_err();
        assert_eq!(e.field, "disturbance.magnitude");
        let e = Disturbance::Noise {
            bound: vec![1.0],
            seed: 1,
            hold: 0.0,
        }
        .validate(2)
        .unwrap_err();
        assert_eq!(e.field, "disturbance.hold");
        let e = Disturbance::Sum {
            terms: vec![Disturbance::Step {
                magnitude: vec![f64::NAN],
                start: 0.0,
            }],
        }
        .validate(2)
        .unwrap_err();
        assert_eq!(e.field, "disturbance.magnitude[0]");
    }
}
