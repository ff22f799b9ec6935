//! Disturbance scenarios d(t) as a manifest declares them: none, sinusoid, step, impulse
//! ("sudden jerk"), seeded bounded noise, and sums of these. Per-axis vectors of length 1
//! apply to every axis. Their evaluation is plant math (`plant_sim::disturbance`).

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
}

#[cfg(test)]
mod tests {
    use super::*;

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
