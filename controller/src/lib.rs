//! # ppc-controller: prescribed performance control under input constraints
//!
//! The control law of Das & Jagtap, "Prescribed Performance Control of Unknown
//! Euler–Lagrange Systems Under Input Constraints", as plain Rust with no I/O:
//! `step(t, measurement, reference) -> command`, the same code for tests, benchmarks, the
//! in-process simulator and the controller node.
//!
//! ## Layout
//!
//! * [`funnel`]: ρ(t) = e^{−μt}(p − q) + q (eqs. rhox, rhov) and its validation.
//! * [`transform`]: the bounded transformation functions Ψ, saturation and zeroing, with Ψ'.
//! * [`law`]: the two-stage law (eqs. velcon, con) and the single-stage law for
//!   velocity-input robots.
//! * [`feasibility`]: the conditions feas1 and feas2 as a per-axis report with margins and
//!   derived limits (largest d̄, smallest τ̄ and v̄, fastest reference).
//! * [`sampled`]: the sampled-data condition beside them (beyond the paper): when the
//!   loop at period dt stops contracting as ρ shrinks, the largest dt and smallest q that hold.
//! * [`reference`](mod@reference): reference trajectories (circle, figure-eight, sinusoids, SCARA IK).
//! * [`build`]: the law and feasibility report of a robot's resolved manifest config.
//! * [`error`]: parameter errors that name the field, and step faults.
//! * [`robot_loop`]: one robot's controller as a node runs it (state in, command and
//!   telemetry out), in the `controller` process or beside its plant.
//! * [`state_window`]: which states a separate controller answers: a window on the
//!   sequence number anchored on the run's clock (forged far-future states refused).

pub mod build;
pub mod error;
pub mod feasibility;
pub mod funnel;
pub mod law;
pub mod reference;
pub mod robot_loop;
pub mod sampled;
pub mod state_window;
pub mod transform;

pub use error::{ParamError, StepFault};
pub use feasibility::{FeasibilityReport, ModelBounds};
pub use funnel::Funnel;
pub use law::{
    classic_transform, ClassicPpcLaw, Frame, Law, LawOutput, Measurement, MpcLaw, PidLaw,
    SingleStageLaw, TwoStageLaw,
};
pub use transform::{BoundedTransform, TransformCategory};
