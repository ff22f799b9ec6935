//! The resolved configuration of one robot: everything a controller or plant-sim needs,
//! served as JSON on `ppc/<fleet>/config/<id>` so a node needs only the fleet name.
//! [`RobotConfig`] is typed (its law a [`LawSpec`], its transform a [`TransformSpec`]);
//! `raw` holds its flat wire shape, `ppc.RobotConfig/v1`, which it converts through.

use serde::{Deserialize, Serialize};

use super::law::{LawSpec, TransformSpec};
use super::types::{ControllerPlacement, Manifest, RobotDef, RobotKind, RunSettings};
use super::validate::{robot_path, Issues, ManifestIssue};
use crate::codec::{Format, WireMessage};
use crate::{Disturbance, Elbow, JointSinusoid, PlantParams, TaskPath};

mod raw;

/// A funnel with one value per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FunnelParams {
    /// p.
    pub p: Vec<f64>,
    /// q.
    pub q: Vec<f64>,
    /// μ.
    pub mu: Vec<f64>,
}

/// Feasibility bounds with one value per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedBounds {
    /// m̲ (two-stage).
    pub m_lower: Option<Vec<f64>>,
    /// m̲_i (two-stage).
    pub m_i: Option<Vec<f64>>,
    /// max(−V̲_M, V̄_M) (two-stage).
    pub v_m: Option<Vec<f64>>,
    /// d̄.
    pub d_bar: Vec<f64>,
    /// ā_r, if declared.
    pub a_r: Option<Vec<f64>>,
    /// v̄_r, if declared.
    pub v_r_bar: Option<Vec<f64>>,
}

/// The robot's own reference, with its offset and phase applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum ResolvedReference {
    /// A task-space path mapped to the joints of a two-link arm by IK.
    ScaraIk {
        /// The (shifted) path.
        path: TaskPath,
        /// Link 1 length.
        l1: f64,
        /// Link 2 length.
        l2: f64,
        /// IK branch.
        elbow: Elbow,
    },
    /// A task-space path plus a heading, for a planar mobile robot.
    PlanarPose {
        /// The (shifted) path.
        path: TaskPath,
        /// θ0.
        heading: f64,
        /// θ̇.
        heading_rate: f64,
    },
    /// Joint-space sinusoids.
    Joint(JointSinusoid),
    /// Samples streamed on `ppc/<fleet>/ref/<name>`.
    Streamed {
        /// The shared reference's name.
        name: String,
        /// Dimension.
        dim: usize,
        /// Silence before it is reported stale (s).
        timeout: f64,
    },
}

/// Everything one robot's nodes need, typed: the law carries its own parameters and the
/// transform is parsed. On the wire (`ppc.RobotConfig/v1`) it keeps the flat shape of
/// a private raw struct (`law` beside optional `classic`/`pid`/`mpc` tables and a
/// `funnel_v`, `transform` as a name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "raw::RawRobotConfig", into = "raw::RawRobotConfig")]
pub struct RobotConfig {
    /// Robot id.
    pub id: String,
    /// Kind.
    pub kind: RobotKind,
    /// The run settings of the fleet (name = fleet).
    pub run: RunSettings,
    /// The law, with its parameters.
    pub law: LawSpec,
    /// The bounded transformation Ψ.
    pub transform: TransformSpec,
    /// Reference.
    pub reference: ResolvedReference,
    /// ρ_x.
    pub funnel_x: FunnelParams,
    /// v̄.
    pub v_bar: Vec<f64>,
    /// τ̄ (torque-input robots).
    pub tau_bar: Option<Vec<f64>>,
    /// Feasibility bounds.
    pub bounds: ResolvedBounds,
    /// Disturbance scenario.
    pub disturbance: Disturbance,
    /// Plant parameters.
    pub plant: PlantParams,
    /// Initial configuration (`None`: x_ref(0), filled in by the coordinator).
    pub x0: Option<Vec<f64>>,
    /// Initial velocity (`None`: 0).
    pub v0: Option<Vec<f64>>,
    /// Safe-stop brake gains (`None`: τ_max / v̄ per axis).
    pub brake: Option<Vec<f64>>,
    /// Where the law runs: the robot's own setting, else `run.controller`.
    pub controller: ControllerPlacement,
}

impl WireMessage for RobotConfig {
    const TYPE: &'static str = "RobotConfig";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Json;
}

impl RobotConfig {
    /// Resolves robot `r` of manifest `m` (see [`super::resolve`]): every problem of the
    /// robot, by field path, or its config.
    pub fn resolve(m: &Manifest, r: &RobotDef) -> Result<RobotConfig, Vec<ManifestIssue>> {
        let i = m
            .robots
            .iter()
            .position(|x| std::ptr::eq(x, r))
            .unwrap_or_default();
        let mut is = Issues::default();
        match super::resolve::robot(&mut is, m, &robot_path(i, r), r) {
            Some(cfg) if is.0.is_empty() => Ok(cfg),
            _ => Err(is.0),
        }
    }

    /// Whether the law runs inside the plant-sim process.
    pub fn in_plant(&self) -> bool {
        self.controller == ControllerPlacement::InPlant
    }

    /// The fleet name.
    pub fn fleet(&self) -> &str {
        &self.run.name
    }

    /// Configuration dimension.
    pub fn dof(&self) -> usize {
        dof_of(self.kind, &self.plant)
    }
}

/// Configuration dimension of a plant.
pub(crate) fn dof_of(kind: RobotKind, plant: &PlantParams) -> usize {
    match plant {
        PlantParams::Urdf(u) => u.dof,
        _ => kind.fixed_dof().unwrap_or(0),
    }
}
