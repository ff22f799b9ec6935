//! The fleet manifest (TOML): run settings, named shared references, robots.
//!
//! * [`types`]: what a manifest file holds, as written ([`RobotDef`]: a law name beside
//!   optional parameter tables, per-axis values as one number or one per axis).
//! * [`resolve`]: the one pass from a parsed manifest to the fleet — [`resolve::fleet`]
//!   returns every robot's typed [`RobotConfig`], or every problem by field path.
//! * [`validate`]: the issue types and the fleet-level checks (`[run]`, `[references]`,
//!   `[deploy]`, ids); [`validate::validate`] is [`resolve::fleet`]'s issues.
//! * [`config`]: the resolved per-robot configuration served on `ppc/<fleet>/config/<id>`;
//!   its wire shape (`ppc.RobotConfig/v1`) is a private flat struct it converts through.
//! * [`law`]: the typed law — [`LawSpec`], one variant per law carrying its parameters
//!   resolved per axis (`TwoStage { funnel_v }`, `SingleStage`, `Classic`, `Pid`, `Mpc`), and
//!   [`TransformSpec`], the parsed transform name.
//! * [`deploy`]: `[deploy]`, the hosts of a multi-host run's nodes.
//!
//! What the typed config guarantees (checked while resolving): the law fits the robot's
//! input and has its table, every per-axis value has the robot's number of axes, a
//! two-stage form has ρ_v, a torque robot has τ̄, references are the path types
//! ([`crate::TaskPath`], [`crate::JointSinusoid`]) with the robot's offset and phase applied.
//! Numeric rules of the law and plant parameters (0 < q < p, positive limits, …) are
//! checked where they are defined, by building the law and plant; the coordinator runs those
//! builders during validation and prefixes their errors with the robot's path.

pub mod config;
pub mod deploy;
pub mod law;
pub mod resolve;
pub mod types;
pub mod validate;

pub use config::{FunnelParams, ResolvedBounds, ResolvedReference, RobotConfig};
pub use deploy::{DeploySettings, Topology};
pub use law::{
    ClassicSpec, ClassicVelocityStage, LawSpec, MpcSpec, PidSpec, TransformSpec, UnknownTransform,
};
pub use types::{
    BoundsDef, ControllerPlacement, FunnelDef, LawKind, Manifest, PerAxis, ReferenceDef, RobotDef,
    RobotKind, RunSettings,
};
pub use validate::{ManifestError, ManifestIssue};
