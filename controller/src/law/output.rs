//! Inputs and outputs of a law step.

use nalgebra::DVector;

use crate::error::StepFault;

/// What the controller measures: configuration x and velocity v (both length n).
/// A single-stage law ignores `v`.
#[derive(Debug, Clone, Copy)]
pub struct Measurement<'a> {
    /// Configuration x (joint angles, or planar pose (x, y, θ)).
    pub x: &'a [f64],
    /// Velocity v = ẋ.
    pub v: &'a [f64],
}

/// The command of one step together with every internal signal a monitor or a plot needs.
///
/// Buffers are allocated once, when the law is built; `step` overwrites them in place.
#[derive(Debug, Clone, PartialEq)]
pub struct LawOutput {
    /// The command: τ for the two-stage law, body-frame velocity for the single-stage law.
    /// Always finite and within its bound; all zeros when `fault` is set.
    pub u: DVector<f64>,
    /// e_x = x − x_ref.
    pub e_x: DVector<f64>,
    /// ρ_x(t).
    pub rho_x: DVector<f64>,
    /// ε_x = e_x / ρ_x (eq. norm_err).
    pub eps_x: DVector<f64>,
    /// v_r = −v̄ ⊙ Ψ(ε_x) (eq. velcon); for the single-stage law, the world-frame velocity command.
    pub v_r: DVector<f64>,
    /// e_v = v − v_r (two-stage only; empty for the single-stage law).
    pub e_v: DVector<f64>,
    /// ρ_v(t) (two-stage only).
    pub rho_v: DVector<f64>,
    /// ε_v = e_v / ρ_v (eq. norm_err2; two-stage only).
    pub eps_v: DVector<f64>,
    /// What the law asked for before its own output limit (PID), in the frame of `u`;
    /// equal to `u` for the laws without one. The comparison table's max‖u‖.
    pub u_demand: DVector<f64>,
    /// Classic PPC only: the first axis whose |ε| ≥ 1 this step, where its transform
    /// ln((1 + ε)/(1 − ε)) is undefined (the law then holds its bounded fallback).
    pub violation: Option<usize>,
    /// Set when the inputs were unusable; the command is then zero.
    pub fault: Option<StepFault>,
}

impl LawOutput {
    pub(crate) fn new(n: usize, two_stage: bool) -> Self {
        let m = if two_stage { n } else { 0 };
        Self {
            u: DVector::zeros(n),
            e_x: DVector::zeros(n),
            rho_x: DVector::zeros(n),
            eps_x: DVector::zeros(n),
            v_r: DVector::zeros(n),
            e_v: DVector::zeros(m),
            rho_v: DVector::zeros(m),
            eps_v: DVector::zeros(m),
            u_demand: DVector::zeros(n),
            violation: None,
            fault: None,
        }
    }

    /// Zero every signal and record the fault: the command sent is u = 0.
    pub(crate) fn fail(&mut self, fault: StepFault) -> &Self {
        for v in [
            &mut self.u,
            &mut self.u_demand,
            &mut self.e_x,
            &mut self.eps_x,
            &mut self.v_r,
            &mut self.e_v,
            &mut self.eps_v,
        ] {
            v.fill(0.0);
        }
        self.violation = None;
        self.fault = Some(fault);
        self
    }
}

/// Checks time, dimensions and finiteness of the inputs, in that order.
pub(crate) fn check_inputs(
    n: usize,
    t: f64,
    m: &Measurement<'_>,
    x_ref: &[f64],
    needs_v: bool,
) -> Result<(), StepFault> {
    if !t.is_finite() {
        return Err(StepFault::NonFiniteTime);
    }
    let dims = [("x", m.x.len()), ("x_ref", x_ref.len())];
    for (field, got) in dims {
        if got != n {
            return Err(StepFault::DimensionMismatch {
                field,
                expected: n,
                got,
            });
        }
    }
    if needs_v && m.v.len() != n {
        return Err(StepFault::DimensionMismatch {
            field: "v",
            expected: n,
            got: m.v.len(),
        });
    }
    if let Some(axis) = m.x.iter().position(|x| !x.is_finite()) {
        return Err(StepFault::NonFiniteMeasurement { field: "x", axis });
    }
    if needs_v {
        if let Some(axis) = m.v.iter().position(|x| !x.is_finite()) {
            return Err(StepFault::NonFiniteMeasurement { field: "v", axis });
        }
    }
    if let Some(axis) = x_ref.iter().position(|x| !x.is_finite()) {
        return Err(StepFault::NonFiniteReference { axis });
    }
    Ok(())
}
