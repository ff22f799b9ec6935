//! The control laws: the paper's two-stage law for Euler–Lagrange plants and the
//! single-stage law for velocity-input robots. Both are plain structs with
//! `step(t, measurement, reference) -> &LawOutput`, no I/O and no allocation per step.

mod frame;
mod output;
mod single_stage;
mod two_stage;

pub use frame::Frame;
pub use output::{LawOutput, Measurement};
pub use single_stage::SingleStageLaw;
pub use two_stage::TwoStageLaw;

/// Any of the laws, so a node can host a mixed fleet behind one type.
#[derive(Debug, Clone)]
pub enum Law {
    /// Torque-input law, paper eqs. (velcon) and (con).
    TwoStage(TwoStageLaw),
    /// Velocity-input law u = −v̄ ⊙ Ψ(ε_x), rotated into the body frame where needed.
    SingleStage(SingleStageLaw),
}

impl Law {
    /// One control step; see [`TwoStageLaw::step`] and [`SingleStageLaw::step`].
    pub fn step(&mut self, t: f64, m: &Measurement<'_>, x_ref: &[f64]) -> &LawOutput {
        match self {
            Law::TwoStage(l) => l.step(t, m, x_ref),
            Law::SingleStage(l) => l.step(t, m, x_ref),
        }
    }

    /// Configuration dimension n.
    pub fn dim(&self) -> usize {
        match self {
            Law::TwoStage(l) => l.dim(),
            Law::SingleStage(l) => l.dim(),
        }
    }

    /// The bound ū of the sent command: τ̄ (two-stage) or v̄ (single-stage) per axis, or
    /// ‖(·_x, ·_y)‖ on the linear axes of a body-frame robot.
    pub fn u_bar(&self) -> &[f64] {
        match self {
            Law::TwoStage(l) => l.body_bound().as_slice(),
            Law::SingleStage(l) => l.body_bound().as_slice(),
        }
    }
}
