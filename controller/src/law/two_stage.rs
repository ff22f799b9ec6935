//! The paper's two-stage law for Euler–Lagrange plants M ẍ + V + G = τ + d.

use nalgebra::DVector;

use super::output::{check_inputs, LawOutput, Measurement};
use crate::error::{check_positive, ParamError};
use crate::funnel::Funnel;
use crate::transform::BoundedTransform;

use super::Frame;

/// The two-stage prescribed performance law under input constraints (paper Sec. III):
///
/// * Stage I (eq. velcon):  ε_x = e_x / ρ_x,  v_r = −v̄ ⊙ Ψ(ε_x)
/// * Stage II (eq. con):    e_v = v − v_r,  ε_v = e_v / ρ_v,  τ = −τ̄ ⊙ Ψ(ε_v)
///
/// For a planar body-frame robot ([`TwoStageLaw::in_frame`]) the world-axis τ is then
/// rotated into the body frame, u = R(θ)ᵀ τ, whose linear components are bounded by
/// ‖(τ̄_x, τ̄_y)‖ ([`TwoStageLaw::body_bound`]).
///
/// Model-free: it uses only x, v and x_ref. Because |Ψ| ≤ 1, |v_r| ≤ v̄ and |τ| ≤ τ̄ for
/// every input; unusable inputs (NaN, wrong length) give τ = 0 and a [`StepFault`](crate::StepFault).
#[derive(Debug, Clone)]
pub struct TwoStageLaw {
    rho_x: Funnel,
    rho_v: Funnel,
    v_bar: DVector<f64>,
    tau_bar: DVector<f64>,
    psi: BoundedTransform,
    frame: Frame,
    u_bound: DVector<f64>,
    out: LawOutput,
}

impl TwoStageLaw {
    /// Builds the law; every vector must have the funnels' dimension and v̄, τ̄ must be
    /// finite and positive (the error names `v_bar[i]` or `tau_bar[i]`).
    pub fn new(
        rho_x: Funnel,
        rho_v: Funnel,
        v_bar: &[f64],
        tau_bar: &[f64],
        psi: BoundedTransform,
    ) -> Result<Self, ParamError> {
        let n = rho_x.dim();
        if rho_v.dim() != n {
            return Err(ParamError::new(
                "p_v",
                rho_v.dim() as f64,
                format!("has {} axes but p_x has {n}", rho_v.dim()),
            ));
        }
        check_positive("v_bar", v_bar, n)?;
        check_positive("tau_bar", tau_bar, n)?;
        Ok(Self {
            rho_x,
            rho_v,
            v_bar: DVector::from_column_slice(v_bar),
            tau_bar: DVector::from_column_slice(tau_bar),
            psi,
            frame: Frame::World,
            u_bound: DVector::from_column_slice(tau_bar),
            out: LawOutput::new(n, true),
        })
    }

    /// Configuration dimension n.
    pub fn dim(&self) -> usize {
        self.v_bar.len()
    }

    /// Position funnel ρ_x.
    pub fn rho_x(&self) -> &Funnel {
        &self.rho_x
    }

    /// Velocity funnel ρ_v.
    pub fn rho_v(&self) -> &Funnel {
        &self.rho_v
    }

    /// Velocity bound v̄.
    pub fn v_bar(&self) -> &DVector<f64> {
        &self.v_bar
    }

    /// Torque bound τ̄.
    pub fn tau_bar(&self) -> &DVector<f64> {
        &self.tau_bar
    }

    /// The transform Ψ.
    pub fn transform(&self) -> BoundedTransform {
        self.psi
    }

    /// The same law sending its command in `frame` (a planar body frame for the dynamic
    /// omnidirectional robot).
    pub fn in_frame(mut self, frame: Frame) -> Result<Self, ParamError> {
        frame.check(self.dim())?;
        self.u_bound = frame.sent_bound(&self.tau_bar);
        self.frame = frame;
        Ok(self)
    }

    /// The frame of the sent command.
    pub fn frame(&self) -> Frame {
        self.frame
    }

    /// The largest value each component of the sent command can take: τ̄, or
    /// ‖(τ̄_x, τ̄_y)‖ on the linear axes of a body-frame robot.
    pub fn body_bound(&self) -> &DVector<f64> {
        &self.u_bound
    }

    /// One step at run time `t` (s since the run's t = 0) with measurement (x, v) and
    /// reference x_ref(t). Returns the command τ and the internals. No allocation.
    pub fn step(&mut self, t: f64, m: &Measurement<'_>, x_ref: &[f64]) -> &LawOutput {
        let n = self.dim();
        if let Err(fault) = check_inputs(n, t, m, x_ref, true) {
            return self.out.fail(fault);
        }
        let o = &mut self.out;
        o.fault = None;
        for i in 0..n {
            let e_x = m.x[i] - x_ref[i];
            let rho_x = self.rho_x.rho_axis(i, t);
            let eps_x = e_x / rho_x;
            let v_r = -self.v_bar[i] * self.psi.psi(eps_x);
            let e_v = m.v[i] - v_r;
            let rho_v = self.rho_v.rho_axis(i, t);
            let eps_v = e_v / rho_v;
            let tau = -self.tau_bar[i] * self.psi.psi(eps_v);
            o.e_x[i] = e_x;
            o.rho_x[i] = rho_x;
            o.eps_x[i] = eps_x;
            o.v_r[i] = v_r;
            o.e_v[i] = e_v;
            o.rho_v[i] = rho_v;
            o.eps_v[i] = eps_v;
            o.u[i] = tau;
        }
        self.frame.to_sent(m.x, &mut o.u);
        o.u_demand.copy_from(&o.u);
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::StepFault;
    use proptest::prelude::*;

    fn paper_scara(psi: BoundedTransform) -> TwoStageLaw {
        TwoStageLaw::new(
            Funnel::uniform("x", 2, 0.2, 0.02, 0.1).unwrap(),
            Funnel::uniform("v", 2, 2.0, 0.02, 0.1).unwrap(),
            &[6.0, 6.0],
            &[10.0, 10.0],
            psi,
        )
        .unwrap()
    }

    #[test]
    fn zero_error_gives_zero_command() {
        let mut law = paper_scara(BoundedTransform::SatCubic);
        let out = law.step(
            1.0,
            &Measurement {
                x: &[0.3, 0.4],
                v: &[0.0, 0.0],
            },
            &[0.3, 0.4],
        );
        assert_eq!(out.u.as_slice(), &[0.0, 0.0]);
        assert!(out.fault.is_none());
    }

    #[test]
    fn sign_pushes_error_back() {
        let mut law = paper_scara(BoundedTransform::SatCubic);
        // ahead of the reference: v_r negative, and with v = 0, e_v > 0 so τ < 0.
        let out = law.step(
            0.0,
            &Measurement {
                x: &[0.1, -0.1],
                v: &[0.0, 0.0],
            },
            &[0.0, 0.0],
        );
        assert!(out.v_r[0] < 0.0 && out.v_r[1] > 0.0);
        assert!(out.u[0] < 0.0 && out.u[1] > 0.0);
        // eps_x = 0.1/0.2 = 0.5: v_r = -6 * (3*0.5 - 0.125)/2
        assert!((out.v_r[0] + 6.0 * 0.6875).abs() < 1e-12);
    }

    #[test]
    fn nan_measurement_gives_zero_command_and_fault() {
        let mut law = paper_scara(BoundedTransform::Tanh { k: 5.0 });
        let out = law.step(
            0.0,
            &Measurement {
                x: &[0.1, f64::NAN],
                v: &[0.0, 0.0],
            },
            &[0.0, 0.0],
        );
        assert_eq!(out.u.as_slice(), &[0.0, 0.0]);
        assert_eq!(
            out.fault,
            Some(StepFault::NonFiniteMeasurement {
                field: "x",
                axis: 1
            })
        );
        let out = law.step(
            0.0,
            &Measurement {
                x: &[0.1, 0.0],
                v: &[f64::INFINITY, 0.0],
            },
            &[0.0, 0.0],
        );
        assert_eq!(
            out.fault,
            Some(StepFault::NonFiniteMeasurement {
                field: "v",
                axis: 0
            })
        );
        let out = law.step(
            0.0,
            &Measurement {
                x: &[0.1, 0.0],
                v: &[0.0, 0.0],
            },
            &[0.0],
        );
        assert!(matches!(
            out.fault,
            Some(StepFault::DimensionMismatch { field: "x_ref", .. })
        ));
        let out = law.step(
            f64::NAN,
            &Measurement {
                x: &[0.1, 0.0],
                v: &[0.0, 0.0],
            },
            &[0.0, 0.0],
        );
        assert_eq!(out.fault, Some(StepFault::NonFiniteTime));
        // and a good step afterwards clears the fault
        let out = law.step(
            0.0,
            &Measurement {
                x: &[0.1, 0.0],
                v: &[0.0, 0.0],
            },
            &[0.0, 0.0],
        );
        assert!(out.fault.is_none() && out.u[0] < 0.0);
    }

    #[test]
    fn bad_limits_name_the_field() {
        let fx = Funnel::uniform("x", 2, 0.2, 0.02, 0.1).unwrap();
        let fv = Funnel::uniform("v", 2, 2.0, 0.02, 0.1).unwrap();
        let e = TwoStageLaw::new(
            fx.clone(),
            fv.clone(),
            &[6.0, 0.0],
            &[10.0, 10.0],
            BoundedTransform::SatCubic,
        )
        .unwrap_err();
        assert_eq!(e.field, "v_bar[1]");
        let e = TwoStageLaw::new(
            fx.clone(),
            fv.clone(),
            &[6.0, 6.0],
            &[f64::INFINITY, 10.0],
            BoundedTransform::SatCubic,
        )
        .unwrap_err();
        assert_eq!(e.field, "tau_bar[0]");
        let e = TwoStageLaw::new(fx, fv, &[6.0], &[10.0, 10.0], BoundedTransform::SatCubic)
            .unwrap_err();
        assert_eq!(e.field, "v_bar");
    }

    fn wild() -> impl Strategy<Value = f64> {
        prop_oneof![
            -10.0f64..10.0,
            -1e300f64..1e300,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(f64::MAX),
            Just(f64::MIN_POSITIVE),
        ]
    }

    proptest! {
        #[test]
        fn command_is_bounded_and_finite_for_any_input(
            psi in prop_oneof![Just(BoundedTransform::SatCubic), Just(BoundedTransform::Tanh{k:5.0}), Just(BoundedTransform::ZeroGauss), Just(BoundedTransform::ZeroRational), Just(BoundedTransform::SatSine)],
            t in prop_oneof![0.0f64..100.0, Just(f64::NAN), Just(1e300)],
            x in proptest::collection::vec(wild(), 2),
            v in proptest::collection::vec(wild(), 2),
            r in proptest::collection::vec(wild(), 2),
        ) {
            let mut law = paper_scara(psi);
            let out = law.step(t, &Measurement { x: &x, v: &v }, &r);
            for i in 0..2 {
                prop_assert!(out.u[i].is_finite());
                prop_assert!(out.u[i].abs() <= 10.0);
                prop_assert!(out.v_r[i].is_finite());
                prop_assert!(out.v_r[i].abs() <= 6.0);
            }
            let all_finite = t.is_finite() && x.iter().chain(&v).chain(&r).all(|a| a.is_finite());
            prop_assert_eq!(out.fault.is_none(), all_finite);
        }
    }
}
