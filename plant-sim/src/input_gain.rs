//! The velocity stage's input gain for the sampled-data condition
//! (`controller::sampled`): b(q) = λ_max(T^{1/2} M(q)⁻¹ T^{1/2}), T = diag(τ̄).
//!
//! Linearised about ε_v = 0, the velocity stage is ė_v = −(sup|Ψ'|/ρ_v) M⁻¹ T e_v; the
//! eigenvalues of M⁻¹T are those of the symmetric T^{1/2} M⁻¹ T^{1/2}, so b(q) is the
//! fastest mode's rate per unit of Ψ. For a diagonal M it is max_i τ̄_i / M_ii.

use nalgebra::DMatrix;

use crate::model::ElModel;

/// b(q) for the model at configuration `q` and the torque bounds τ̄ (`None` when M(q) is
/// singular or a value is not finite).
pub fn input_gain(model: &dyn ElModel, q: &[f64], tau_bar: &[f64]) -> Option<f64> {
    let n = model.dof();
    if q.len() != n || tau_bar.len() != n {
        return None;
    }
    let mut m = DMatrix::zeros(n, n);
    model.mass_matrix(q, &mut m);
    let minv = m.try_inverse()?;
    let s = DMatrix::from_fn(n, n, |i, j| {
        tau_bar[i].max(0.0).sqrt() * minv[(i, j)] * tau_bar[j].max(0.0).sqrt()
    });
    let s = (&s + s.transpose()) * 0.5;
    let top = s.symmetric_eigenvalues().max();
    top.is_finite().then_some(top)
}

/// The largest b(q) over `configs` (`None` when any is singular, or there are none).
pub fn max_input_gain<'a>(
    model: &dyn ElModel,
    configs: impl IntoIterator<Item = &'a [f64]>,
    tau_bar: &[f64],
) -> Option<f64> {
    let mut worst: Option<f64> = None;
    for q in configs {
        let b = input_gain(model, q, tau_bar)?;
        worst = Some(worst.map_or(b, |w| w.max(b)));
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scara::{Scara2, Scara2Params};

    #[test]
    fn the_scara_gain_is_the_top_eigenvalue_of_m_inverse_times_tau_bar() {
        let arm = Scara2::new(Scara2Params::default()).unwrap();
        // q2 = π/2: M = [[5/3, 1/3], [1/3, 1/3]], det = 4/9, M⁻¹ = [[3/4, −3/4], [−3/4, 15/4]]
        // λ_max(M⁻¹) = 9/4 + sqrt(9/4 + 9/16) = 2.25 + 1.677 = 3.927; τ̄ = 10 on both joints
        let b = input_gain(&arm, &[0.3, std::f64::consts::FRAC_PI_2], &[10.0, 10.0]).unwrap();
        let expect = 10.0 * (2.25 + (2.25f64 + 0.5625).sqrt());
        assert!((b - expect).abs() < 1e-9, "{b} vs {expect}");
        // the stretched arm (q2 = 0) is the stiffest direction: 15.09 τ̄
        let b0 = input_gain(&arm, &[0.0, 0.0], &[10.0, 10.0]).unwrap();
        assert!(b0 > 150.0 && b0 < 151.0, "{b0}");
        let worst = max_input_gain(
            &arm,
            [[0.0, 0.0].as_slice(), [0.0, 1.57].as_slice()],
            &[10.0, 10.0],
        );
        assert_eq!(worst, Some(b0));
    }

    #[test]
    fn unequal_limits_weight_the_joints() {
        let arm = Scara2::new(Scara2Params::default()).unwrap();
        let q = [0.0, 2.0];
        let even = input_gain(&arm, &q, &[10.0, 10.0]).unwrap();
        let weak = input_gain(&arm, &q, &[10.0, 1.0]).unwrap();
        assert!(weak < even);
        assert_eq!(input_gain(&arm, &q, &[10.0]), None);
    }
}
