//! Classic prescribed performance control (Bechlioulis–Rovithakis 2008), the paper's "PPC"
//! baseline: the same funnels, but the unbounded transform T(ε) = ln((1 + ε)/(1 − ε)).

use nalgebra::DVector;

use super::output::{check_inputs, LawOutput, Measurement};
use super::Frame;
use crate::error::{check_positive, ParamError};
use crate::funnel::Funnel;

/// |ε| is held at 1 − δ when it reaches 1: T(±(1 − δ)) = ±ln((2 − δ)/δ) ≈ ±7.6 for δ = 10⁻³.
pub const CLASSIC_EPS_HOLD_DELTA: f64 = 1e-3;

/// T(ε) = ln((1 + ε)/(1 − ε)) = 2 atanh ε, undefined for |ε| ≥ 1. Here ε is first clamped to
/// ±(1 − δ), the documented bounded fallback, so T is always finite.
pub fn classic_transform(eps: f64) -> f64 {
    let lim = 1.0 - CLASSIC_EPS_HOLD_DELTA;
    2.0 * eps.clamp(-lim, lim).atanh()
}

/// Classic PPC:
///
/// * velocity-input robots: u_w = −k_x ⊙ T(ε_x), ε_x = e_x/ρ_x (rotated into the body frame
///   where needed);
/// * torque-input robots, in two-stage form: v_r = −k_x ⊙ T(ε_x), ε_v = (v − v_r)/ρ_v,
///   τ = −k_v ⊙ T(ε_v).
///
/// There is no input bound: the command grows without limit as ε → ±1 (the point of the
/// paper's comparison). Once |ε| ≥ 1 the transform is undefined; the law reports the axis in
/// [`LawOutput::violation`] and holds ε at ±(1 − δ) ([`CLASSIC_EPS_HOLD_DELTA`]), so the
/// command stays finite: |u_i| ≤ k_i ln((2 − δ)/δ).
#[derive(Debug, Clone)]
pub struct ClassicPpcLaw {
    rho_x: Funnel,
    rho_v: Option<Funnel>,
    k_x: DVector<f64>,
    k_v: DVector<f64>,
    frame: Frame,
    /// The largest command the fallback allows, per axis (in the frame of u).
    u_bound: DVector<f64>,
    /// The robot's declared command bound (v̄ or τ̄ in the frame of u), which this law
    /// does not respect; reported for comparison.
    declared: DVector<f64>,
    out: LawOutput,
}

impl ClassicPpcLaw {
    /// A single-stage classic law (velocity-input robots).
    pub fn single_stage(
        rho_x: Funnel,
        k_x: &[f64],
        v_bar: &[f64],
        frame: Frame,
    ) -> Result<Self, ParamError> {
        let n = rho_x.dim();
        check_positive("classic.k_x", k_x, n)?;
        check_positive("v_bar", v_bar, n)?;
        frame.check(n)?;
        let k_x = DVector::from_column_slice(k_x);
        let t_max = classic_transform(1.0);
        Ok(Self {
            declared: frame.sent_bound(&DVector::from_column_slice(v_bar)),
            u_bound: frame.sent_bound(&(&k_x * t_max)),
            rho_x,
            rho_v: None,
            k_v: DVector::zeros(0),
            k_x,
            frame,
            out: LawOutput::new(n, false),
        })
    }

    /// The two-stage classic law (torque-input robots).
    pub fn two_stage(
        rho_x: Funnel,
        rho_v: Funnel,
        k_x: &[f64],
        k_v: &[f64],
        tau_bar: &[f64],
    ) -> Result<Self, ParamError> {
        let n = rho_x.dim();
        if rho_v.dim() != n {
            return Err(ParamError::new(
                "funnel_v.p",
                rho_v.dim() as f64,
                format!("has {} axes but funnel_x has {n}", rho_v.dim()),
            ));
        }
        check_positive("classic.k_x", k_x, n)?;
        check_positive("classic.k_v", k_v, n)?;
        check_positive("tau_bar", tau_bar, n)?;
        let k_v = DVector::from_column_slice(k_v);
        Ok(Self {
            declared: DVector::from_column_slice(tau_bar),
            u_bound: &k_v * classic_transform(1.0),
            rho_x,
            rho_v: Some(rho_v),
            k_x: DVector::from_column_slice(k_x),
            k_v,
            frame: Frame::World,
            out: LawOutput::new(n, true),
        })
    }

    /// Configuration dimension n.
    pub fn dim(&self) -> usize {
        self.k_x.len()
    }

    /// The robot's declared bound (τ̄ or v̄), which classic PPC does not respect.
    pub fn declared_bound(&self) -> &DVector<f64> {
        &self.declared
    }

    /// The largest command the bounded fallback can produce.
    pub fn fallback_bound(&self) -> &DVector<f64> {
        &self.u_bound
    }

    /// One step; no allocation.
    pub fn step(&mut self, t: f64, m: &Measurement<'_>, x_ref: &[f64]) -> &LawOutput {
        let n = self.dim();
        let two = self.rho_v.is_some();
        if let Err(fault) = check_inputs(n, t, m, x_ref, two) {
            return self.out.fail(fault);
        }
        let o = &mut self.out;
        o.fault = None;
        o.violation = None;
        for i in 0..n {
            let e_x = m.x[i] - x_ref[i];
            let rho_x = self.rho_x.rho_axis(i, t);
            let eps_x = e_x / rho_x;
            if eps_x.abs() >= 1.0 && o.violation.is_none() {
                o.violation = Some(i);
            }
            let v_r = -self.k_x[i] * classic_transform(eps_x);
            o.e_x[i] = e_x;
            o.rho_x[i] = rho_x;
            o.eps_x[i] = eps_x;
            o.v_r[i] = v_r;
            o.u[i] = v_r;
            if let Some(fv) = &self.rho_v {
                let e_v = m.v[i] - v_r;
                let rho_v = fv.rho_axis(i, t);
                let eps_v = e_v / rho_v;
                if eps_v.abs() >= 1.0 && o.violation.is_none() {
                    o.violation = Some(i);
                }
                o.e_v[i] = e_v;
                o.rho_v[i] = rho_v;
                o.eps_v[i] = eps_v;
                o.u[i] = -self.k_v[i] * classic_transform(eps_v);
            }
        }
        self.frame.to_sent(m.x, &mut o.u);
        o.u_demand.copy_from(&o.u);
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn transform_is_the_log_ratio_inside_and_held_outside() {
        for e in [-0.9, -0.3, 0.0, 0.5, 0.95] {
            let t: f64 = e;
            assert!((classic_transform(e) - ((1.0 + t) / (1.0 - t)).ln()).abs() < 1e-12);
        }
        let held = ((2.0 - CLASSIC_EPS_HOLD_DELTA) / CLASSIC_EPS_HOLD_DELTA).ln();
        assert!((classic_transform(1.0) - held).abs() < 1e-9);
        assert_eq!(classic_transform(7.0), classic_transform(1.0));
        assert!((classic_transform(-1e300) + classic_transform(1.0)).abs() < 1e-12);
    }

    proptest! {
        /// Any finite state, in or out of the funnel: finite command within the fallback
        /// bound, and the violation reported exactly when some |ε| ≥ 1.
        #[test]
        fn never_nan_and_violation_reported(x in proptest::collection::vec(-100.0f64..100.0, 2), v in proptest::collection::vec(-100.0f64..100.0, 2), t in 0.0f64..30.0) {
            let mut law = ClassicPpcLaw::two_stage(
                Funnel::uniform("x", 2, 0.2, 0.02, 0.1).unwrap(),
                Funnel::uniform("v", 2, 2.0, 0.02, 0.1).unwrap(),
                &[1.0, 1.0],
                &[2.0, 2.0],
                &[10.0, 10.0],
            ).unwrap();
            let bound = law.fallback_bound().clone();
            let out = law.step(t, &Measurement { x: &x, v: &v }, &[0.0, 0.0]);
            let outside = out.eps_x.iter().chain(out.eps_v.iter()).any(|e| e.abs() >= 1.0);
            prop_assert_eq!(out.violation.is_some(), outside);
            for i in 0..2 {
                prop_assert!(out.u[i].is_finite() && out.u[i].abs() <= bound[i] + 1e-12);
            }
        }
    }
}
