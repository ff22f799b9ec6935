//! The single-stage law for velocity-input robots (the omnidirectional robot).

use nalgebra::DVector;

use super::output::{check_inputs, LawOutput, Measurement};
use crate::error::{check_positive, ParamError};
use crate::funnel::Funnel;
use crate::transform::BoundedTransform;

use super::Frame;

/// u_w = −v̄ ⊙ Ψ(ε_x), ε_x = e_x / ρ_x, then u = R(θ)ᵀ u_w for a body-frame robot
/// (the paper's Stage I applied directly as the input, as for its mobile robot).
///
/// |u_w| ≤ v̄ per world axis by construction. The rotation keeps the linear speed
/// ‖(u_x, u_y)‖ but not the per-axis values: a body-frame component can reach
/// ‖(v̄_x, v̄_y)‖. So for a body-frame robot whose hardware bounds each body axis by
/// ū, choose v̄_x, v̄_y with ‖(v̄_x, v̄_y)‖ ≤ ū ([`SingleStageLaw::body_bound`] tells).
#[derive(Debug, Clone)]
pub struct SingleStageLaw {
    rho_x: Funnel,
    v_bar: DVector<f64>,
    psi: BoundedTransform,
    frame: Frame,
    /// The largest value each component of the sent command can take.
    u_bound: DVector<f64>,
    out: LawOutput,
}

impl SingleStageLaw {
    /// Builds the law; v̄ must be finite and positive on each axis.
    pub fn new(
        rho_x: Funnel,
        v_bar: &[f64],
        psi: BoundedTransform,
        frame: Frame,
    ) -> Result<Self, ParamError> {
        let n = rho_x.dim();
        check_positive("v_bar", v_bar, n)?;
        frame.check(n)?;
        let v_bar = DVector::from_column_slice(v_bar);
        let u_bound = frame.sent_bound(&v_bar);
        Ok(Self {
            rho_x,
            v_bar,
            psi,
            frame,
            u_bound,
            out: LawOutput::new(n, false),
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

    /// World-frame velocity bound v̄.
    pub fn v_bar(&self) -> &DVector<f64> {
        &self.v_bar
    }

    /// The transform Ψ.
    pub fn transform(&self) -> BoundedTransform {
        self.psi
    }

    /// The frame of the command.
    pub fn frame(&self) -> Frame {
        self.frame
    }

    /// The largest value any component of the sent command u can take: v̄ per axis for a
    /// world-frame robot; for a body frame, ‖(v̄_x, v̄_y)‖ on the two linear axes.
    pub fn body_bound(&self) -> &DVector<f64> {
        &self.u_bound
    }

    /// One step: the body- (or world-) frame velocity command and internals. No allocation.
    pub fn step(&mut self, t: f64, m: &Measurement<'_>, x_ref: &[f64]) -> &LawOutput {
        let n = self.dim();
        if let Err(fault) = check_inputs(n, t, m, x_ref, false) {
            return self.out.fail(fault);
        }
        let o = &mut self.out;
        o.fault = None;
        for i in 0..n {
            let e_x = m.x[i] - x_ref[i];
            let rho_x = self.rho_x.rho_axis(i, t);
            let eps_x = e_x / rho_x;
            o.e_x[i] = e_x;
            o.rho_x[i] = rho_x;
            o.eps_x[i] = eps_x;
            o.v_r[i] = -self.v_bar[i] * self.psi.psi(eps_x);
        }
        o.u.copy_from(&o.v_r);
        self.frame.to_sent(m.x, &mut o.u);
        o.u_demand.copy_from(&o.u);
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn omni() -> SingleStageLaw {
        SingleStageLaw::new(
            Funnel::new("x", &[0.3, 0.3, 0.3], &[0.03, 0.03, 0.03], &[0.2, 0.2, 0.2]).unwrap(),
            &[0.07, 0.07, 0.1],
            BoundedTransform::SatCubic,
            Frame::PlanarBody { heading: 2 },
        )
        .unwrap()
    }

    #[test]
    fn body_frame_command_rotates_back_to_world_command() {
        let mut law = omni();
        let theta = 0.7f64;
        let out = law
            .step(
                0.0,
                &Measurement {
                    x: &[0.1, -0.05, theta],
                    v: &[],
                },
                &[0.0, 0.0, theta],
            )
            .clone();
        let (s, c) = theta.sin_cos();
        let wx = c * out.u[0] - s * out.u[1];
        let wy = s * out.u[0] + c * out.u[1];
        assert!((wx - out.v_r[0]).abs() < 1e-15 && (wy - out.v_r[1]).abs() < 1e-15);
        assert!(out.v_r[0] < 0.0 && out.v_r[1] > 0.0);
        assert_eq!(out.u[2], 0.0);
    }

    proptest! {
        #[test]
        fn body_command_within_body_bound(x in proptest::collection::vec(-10.0f64..10.0, 3), r in proptest::collection::vec(-10.0f64..10.0, 3), t in 0.0f64..50.0) {
            let mut law = omni();
            let b = law.body_bound().clone();
            let out = law.step(t, &Measurement { x: &x, v: &[] }, &r);
            for i in 0..3 {
                prop_assert!(out.u[i].abs() <= b[i] + 1e-15);
                prop_assert!(out.v_r[i].abs() <= 0.1);
            }
            prop_assert!(b[0] <= 0.1 + 1e-12);
        }
    }
}
