//! # ppc-plant-sim: simulated robots for the PPC fleet
//!
//! Plain Rust, no I/O. Models are Drake-style: they declare their dimension and limits and
//! compute derivatives; the state lives in [`Plant`], the integrator is separate.
//!
//! ## Layout
//!
//! * [`model`]: the [`ElModel`] (M, V + G → acceleration) and [`VelocityModel`] traits.
//! * [`chain`]: rigid-body dynamics of serial chains (Newton–Euler), and the Panda model.
//! * [`scara`]: the paper's two-link SCARA arm.
//! * [`omni`]: the kinematic omnidirectional robot.
//! * [`omni_dynamic`]: the omnidirectional robot in Euler–Lagrange form (force/torque input).
//! * [`bounds`]: the model bounds of the feasibility conditions (m̲, m̲_i, V_M), estimated
//!   from a model over its operating region.
//! * [`input_gain`]: the velocity stage's input gain λ_max(T^{1/2} M⁻¹ T^{1/2}) for the
//!   sampled-data condition.
//! * [`cholesky`]: allocation-free Cholesky solve for forward dynamics.
//! * [`integrator`]: fixed-step RK4 with zero-order hold on the input.
//! * [`disturbance`]: evaluating the disturbance scenarios a manifest declares (sinusoid, step,
//!   impulse, noise, sums; the `Disturbance` type is `protocol`'s).
//! * [`build`]: the plant of a robot's resolved manifest config.
//! * [`actuator`]: the hardware input clamp with counters.
//! * [`plant`]: [`Plant`], one simulated robot stepped one control period at a time.
//! * [`watchdog`]: the command watchdog and the safe stop it enters (brake / zero velocity).

pub mod actuator;
pub mod bounds;
pub mod build;
pub mod chain;
pub mod cholesky;
pub mod disturbance;
pub mod input_gain;
pub mod integrator;
pub mod model;
pub mod omni;
pub mod omni_dynamic;
pub mod plant;
pub mod scara;
pub mod watchdog;

pub use disturbance::DisturbanceEval;
pub use model::{ElModel, PlantModel, VelocityModel};
pub use omni::{OmniKinematic, OmniParams};
pub use omni_dynamic::{OmniDynamic, OmniDynamicParams};
pub use plant::Plant;
pub use protocol::Disturbance;
pub use scara::{Scara2, Scara2Params};

/// An invalid model or plant parameter, naming the field.
pub use protocol::FieldError as ModelError;

/// A failure while stepping a plant.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// The inertia matrix lost positive definiteness.
    #[error(transparent)]
    Singular(#[from] cholesky::NotPositiveDefinite),
    /// The state became NaN or infinite.
    #[error("state component {index} became non-finite at t = {t}")]
    NonFiniteState {
        /// Index into the state vector.
        index: usize,
        /// Run time.
        t: f64,
    },
}
