//! Prescribed performance funnels, paper eqs. (rhox) and (rhov):
//!
//! ρ(t) = e^{−μ t} (p − q) + q,   with 0 < q < p and μ ≥ 0, per axis.

use nalgebra::DVector;

use crate::error::ParamError;

/// A per-axis exponentially decaying funnel ρ(t) = e^{−μt}(p − q) + q (paper eq. rhox / rhov).
///
/// `p` is the initial width (|e(0)| < p is required by Theorem 1), `q` the steady-state
/// width, `mu` the decay rate. The funnel is strictly positive for all t ≥ 0: ρ(t) ≥ q > 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Funnel {
    p: DVector<f64>,
    q: DVector<f64>,
    mu: DVector<f64>,
}

impl Funnel {
    /// Builds a funnel after checking 0 < q < p, μ ≥ 0 and that every value is finite.
    ///
    /// `stage` names the funnel in errors (`"x"` or `"v"`), so a bad value reads as
    /// `q_x[1] = 0.3: must be < p_x[1] = 0.2`.
    pub fn new(stage: &str, p: &[f64], q: &[f64], mu: &[f64]) -> Result<Self, ParamError> {
        let n = p.len();
        if n == 0 {
            return Err(ParamError::new(
                format!("p_{stage}"),
                f64::NAN,
                "must have at least one axis",
            ));
        }
        for (name, len) in [("q", q.len()), ("mu", mu.len())] {
            if len != n {
                return Err(ParamError::new(
                    format!("{name}_{stage}"),
                    len as f64,
                    format!("has {len} axes but p_{stage} has {n}"),
                ));
            }
        }
        for i in 0..n {
            let field = |name: &str| format!("{name}_{stage}[{i}]");
            for (name, value) in [("p", p[i]), ("q", q[i]), ("mu", mu[i])] {
                if !value.is_finite() {
                    return Err(ParamError::new(field(name), value, "must be finite"));
                }
            }
            if q[i] <= 0.0 {
                return Err(ParamError::new(field("q"), q[i], "must be > 0"));
            }
            if q[i] >= p[i] {
                return Err(ParamError::new(
                    field("q"),
                    q[i],
                    format!("must be < p_{stage}[{i}] = {}", p[i]),
                ));
            }
            if mu[i] < 0.0 {
                return Err(ParamError::new(field("mu"), mu[i], "must be >= 0"));
            }
        }
        Ok(Self {
            p: DVector::from_column_slice(p),
            q: DVector::from_column_slice(q),
            mu: DVector::from_column_slice(mu),
        })
    }

    /// The same p, q, μ on every one of `n` axes.
    pub fn uniform(stage: &str, n: usize, p: f64, q: f64, mu: f64) -> Result<Self, ParamError> {
        Self::new(stage, &vec![p; n], &vec![q; n], &vec![mu; n])
    }

    /// Number of axes.
    pub fn dim(&self) -> usize {
        self.p.len()
    }

    /// Initial widths p.
    pub fn p(&self) -> &DVector<f64> {
        &self.p
    }

    /// Steady-state widths q.
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }

    /// Decay rates μ.
    pub fn mu(&self) -> &DVector<f64> {
        &self.mu
    }

    /// ρ_i(t) = e^{−μ_i t}(p_i − q_i) + q_i. For t < 0 the funnel is held at p_i.
    pub fn rho_axis(&self, i: usize, t: f64) -> f64 {
        let t = t.max(0.0);
        (-self.mu[i] * t).exp() * (self.p[i] - self.q[i]) + self.q[i]
    }

    /// ρ̇_i(t) = −μ_i e^{−μ_i t}(p_i − q_i), the funnel's rate of contraction (≤ 0).
    pub fn rho_dot_axis(&self, i: usize, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        -self.mu[i] * (-self.mu[i] * t).exp() * (self.p[i] - self.q[i])
    }

    /// Writes ρ(t) for every axis into `out` (no allocation).
    pub fn rho_into(&self, t: f64, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.dim()) {
            *o = self.rho_axis(i, t);
        }
    }

    /// ρ(t) as a new vector.
    pub fn rho(&self, t: f64) -> DVector<f64> {
        DVector::from_fn(self.dim(), |i, _| self.rho_axis(i, t))
    }

    /// μ_i (p_i − q_i): the largest contraction speed of the funnel, which appears in both
    /// feasibility conditions (feas1, feas2).
    pub fn max_contraction(&self, i: usize) -> f64 {
        self.mu[i] * (self.p[i] - self.q[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rho_starts_at_p_and_decays_to_q() {
        let f = Funnel::new("x", &[0.2, 1.0], &[0.02, 0.1], &[0.1, 0.5]).unwrap();
        assert!((f.rho_axis(0, 0.0) - 0.2).abs() < 1e-15);
        assert!((f.rho_axis(1, 0.0) - 1.0).abs() < 1e-15);
        assert!((f.rho_axis(1, 200.0) - 0.1).abs() < 1e-12);
        let expected = (-0.1f64 * 3.0).exp() * 0.18 + 0.02;
        assert!((f.rho_axis(0, 3.0) - expected).abs() < 1e-15);
        // derivative against a central difference
        let h = 1e-6;
        let fd = (f.rho_axis(0, 3.0 + h) - f.rho_axis(0, 3.0 - h)) / (2.0 * h);
        assert!((f.rho_dot_axis(0, 3.0) - fd).abs() < 1e-8);
    }

    #[test]
    fn errors_name_the_field_and_value() {
        let e = Funnel::new("x", &[0.2, 0.2], &[0.02, 0.3], &[0.1, 0.1]).unwrap_err();
        assert_eq!(e.field, "q_x[1]");
        assert_eq!(e.value, 0.3);
        assert!(e.to_string().contains("q_x[1] = 0.3"), "{e}");
        assert!(e.to_string().contains("p_x[1]"), "{e}");
        let e = Funnel::new("v", &[2.0], &[0.02], &[-1.0]).unwrap_err();
        assert_eq!(e.field, "mu_v[0]");
        let e = Funnel::new("v", &[f64::NAN], &[0.02], &[1.0]).unwrap_err();
        assert_eq!(e.field, "p_v[0]");
        let e = Funnel::new("v", &[2.0], &[0.0], &[1.0]).unwrap_err();
        assert_eq!(e.field, "q_v[0]");
        let e = Funnel::new("v", &[2.0, 1.0], &[0.1], &[1.0]).unwrap_err();
        assert_eq!(e.field, "q_v");
    }
}
