//! The control laws: the paper's two-stage law for Euler–Lagrange plants and the
//! single-stage law for velocity-input robots. Both are plain structs with
//! `step(t, measurement, reference) -> &LawOutput`, no I/O and no allocation per step.

mod classic;
mod frame;
mod mpc;
mod output;
mod pid;
mod single_stage;
mod two_stage;

pub use classic::{classic_transform, ClassicPpcLaw, CLASSIC_EPS_HOLD_DELTA};
pub use frame::Frame;
pub use mpc::MpcLaw;
pub use output::{LawOutput, Measurement};
pub use pid::PidLaw;
pub use single_stage::SingleStageLaw;
pub use two_stage::TwoStageLaw;

/// Any of the laws, so a node can host a mixed fleet behind one type.
#[derive(Debug, Clone)]
pub enum Law {
    /// Torque-input law, paper eqs. (velcon) and (con).
    TwoStage(TwoStageLaw),
    /// Velocity-input law u = −v̄ ⊙ Ψ(ε_x), rotated into the body frame where needed.
    SingleStage(SingleStageLaw),
    /// Baseline: classic PPC with T(ε) = ln((1 + ε)/(1 − ε)).
    Classic(ClassicPpcLaw),
    /// Baseline: PID with output limits and anti-windup.
    Pid(PidLaw),
    /// Baseline: linear MPC (velocity-input robots).
    Mpc(Box<MpcLaw>),
}

impl Law {
    /// One control step; see [`TwoStageLaw::step`] and [`SingleStageLaw::step`].
    pub fn step(&mut self, t: f64, m: &Measurement<'_>, x_ref: &[f64]) -> &LawOutput {
        match self {
            Law::TwoStage(l) => l.step(t, m, x_ref),
            Law::SingleStage(l) => l.step(t, m, x_ref),
            Law::Classic(l) => l.step(t, m, x_ref),
            Law::Pid(l) => l.step(t, m, x_ref),
            Law::Mpc(l) => l.step(t, m, x_ref),
        }
    }

    /// Configuration dimension n.
    pub fn dim(&self) -> usize {
        match self {
            Law::TwoStage(l) => l.dim(),
            Law::SingleStage(l) => l.dim(),
            Law::Classic(l) => l.dim(),
            Law::Pid(l) => l.dim(),
            Law::Mpc(l) => l.dim(),
        }
    }

    /// The bound ū of the sent command: τ̄ (two-stage) or v̄ (single-stage) per axis, or
    /// ‖(·_x, ·_y)‖ on the linear axes of a body-frame robot; the PID's output limit; the
    /// MPC's v̄. Classic PPC does not respect any bound: for it this is the robot's declared
    /// bound (τ̄ or v̄), which the monitors then find it exceeding.
    pub fn u_bar(&self) -> &[f64] {
        match self {
            Law::TwoStage(l) => l.body_bound().as_slice(),
            Law::SingleStage(l) => l.body_bound().as_slice(),
            Law::Classic(l) => l.declared_bound().as_slice(),
            Law::Pid(l) => l.body_bound().as_slice(),
            Law::Mpc(l) => l.body_bound().as_slice(),
        }
    }
}
