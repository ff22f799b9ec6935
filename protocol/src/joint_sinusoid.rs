//! Per-axis sinusoids x_ref,i(t) = c_i + A_i sin(ω_i t + φ_i).

use serde::{Deserialize, Serialize};

/// Per-axis sinusoids in joint space (or any space): x_ref,i = c_i + A_i sin(ω_i t + φ_i),
/// ẋ_ref,i = A_i ω_i cos(ω_i t + φ_i).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSinusoid {
    /// Offsets c.
    pub offset: Vec<f64>,
    /// Amplitudes A.
    pub amplitude: Vec<f64>,
    /// Rates ω (rad/s).
    pub omega: Vec<f64>,
    /// Phases φ.
    #[serde(default)]
    pub phase: Vec<f64>,
}

impl JointSinusoid {
    /// `None` unless every vector has the same length (phase may be empty: all zero) and
    /// every value is finite.
    pub fn checked(self) -> Option<Self> {
        let n = self.offset.len();
        let ok_len = self.amplitude.len() == n
            && self.omega.len() == n
            && (self.phase.is_empty() || self.phase.len() == n);
        let finite = self
            .offset
            .iter()
            .chain(&self.amplitude)
            .chain(&self.omega)
            .chain(&self.phase)
            .all(|v| v.is_finite());
        (ok_len && finite && n > 0).then_some(self)
    }
}

impl JointSinusoid {
    /// Dimension n.
    pub fn dim(&self) -> usize {
        self.offset.len()
    }

    /// Writes x_ref(t) and ẋ_ref(t).
    pub fn eval(&self, t: f64, x: &mut [f64], v: &mut [f64]) {
        for i in 0..self.offset.len() {
            let phase = self.phase.get(i).copied().unwrap_or(0.0);
            let (s, c) = (self.omega[i] * t + phase).sin_cos();
            x[i] = self.offset[i] + self.amplitude[i] * s;
            v[i] = self.amplitude[i] * self.omega[i] * c;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_finite_difference() {
        let j = JointSinusoid {
            offset: vec![0.1, -0.2, 0.0],
            amplitude: vec![0.3, 0.2, 0.5],
            omega: vec![1.0, 0.5, 2.0],
            phase: vec![],
        }
        .checked()
        .unwrap();
        let (mut x, mut v, mut a, mut b, mut s) =
            ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
        let h = 1e-6;
        for k in 0..50 {
            let t = 0.31 * k as f64;
            j.eval(t, &mut x, &mut v);
            j.eval(t + h, &mut a, &mut s);
            j.eval(t - h, &mut b, &mut s);
            for i in 0..3 {
                assert!(((a[i] - b[i]) / (2.0 * h) - v[i]).abs() < 1e-7);
            }
        }
        assert!(JointSinusoid {
            offset: vec![0.0],
            amplitude: vec![],
            omega: vec![1.0],
            phase: vec![]
        }
        .checked()
        .is_none());
    }
}
