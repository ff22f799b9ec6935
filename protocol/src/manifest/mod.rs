//! The fleet manifest (TOML): run settings, named shared references, robots.
//!
//! * [`types`]: what a manifest file holds.
//! * [`validate`]: structural validation that reports every problem at once, by field path.
//! * [`config`]: the resolved per-robot configuration served on `ppc/<fleet>/config/<id>`.
//! * [`deploy`]: `[deploy]`, the hosts of a multi-host run's nodes.
//!
//! Numeric rules of the law and plant parameters (0 < q < p, positive limits, …) are
//! checked where they are defined, by building the law and plant; the coordinator runs those
//! builders during validation and prefixes their errors with the robot's path.

pub mod config;
pub mod deploy;
pub mod types;
pub mod validate;

pub use config::{FunnelParams, ResolvedBounds, ResolvedReference, RobotConfig};
pub use deploy::{DeploySettings, Topology};
pub use types::{
    BoundsDef, ControllerPlacement, FunnelDef, LawKind, Manifest, PerAxis, ReferenceDef, RobotDef,
    RobotKind, RunSettings,
};
pub use validate::{ManifestError, ManifestIssue};
