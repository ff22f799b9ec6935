//! The resolved configuration of one robot: everything a controller or plant-sim needs,
//! served as JSON on `ppc/<fleet>/config/<id>` so a node needs only the fleet name.

use serde::{Deserialize, Serialize};

use super::types::{LawKind, Manifest, PerAxis, ReferenceDef, RobotDef, RobotKind, RunSettings};
use crate::codec::{Format, WireMessage};
use crate::{Disturbance, Elbow, JointSinusoid, PlantParams, TaskPath};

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

/// Everything one robot's nodes need.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotConfig {
    /// Robot id.
    pub id: String,
    /// Kind.
    pub kind: RobotKind,
    /// The run settings of the fleet (name = fleet).
    pub run: RunSettings,
    /// Law.
    pub law: LawKind,
    /// Transform name.
    pub transform: String,
    /// Reference.
    pub reference: ResolvedReference,
    /// ρ_x.
    pub funnel_x: FunnelParams,
    /// ρ_v (two-stage).
    pub funnel_v: Option<FunnelParams>,
    /// v̄.
    pub v_bar: Vec<f64>,
    /// τ̄ (two-stage).
    pub tau_bar: Option<Vec<f64>>,
    /// Feasibility bounds.
    pub bounds: ResolvedBounds,
    /// Disturbance scenario.
    pub disturbance: Disturbance,
    /// Plant parameters.
    pub plant: PlantParams,
    /// Classic PPC gains (law = ppc-classic).
    #[serde(default)]
    pub classic: Option<crate::ClassicParams>,
    /// PID gains (law = pid).
    #[serde(default)]
    pub pid: Option<crate::PidParams>,
    /// MPC settings (law = mpc).
    #[serde(default)]
    pub mpc: Option<crate::MpcParams>,
    /// Initial configuration (`None`: x_ref(0), filled in by the coordinator).
    pub x0: Option<Vec<f64>>,
    /// Initial velocity (`None`: 0).
    pub v0: Option<Vec<f64>>,
    /// Safe-stop brake gains (`None`: τ_max / v̄ per axis).
    #[serde(default)]
    pub brake: Option<Vec<f64>>,
    /// Where the law runs: the robot's own setting, else `run.controller`.
    #[serde(default)]
    pub controller: super::types::ControllerPlacement,
}

impl WireMessage for RobotConfig {
    const TYPE: &'static str = "RobotConfig";
    const VERSION: u32 = 1;
    const FORMAT: Format = Format::Json;
}

fn axes(v: &PerAxis, n: usize) -> Vec<f64> {
    v.resolve(n).unwrap_or_else(|| vec![f64::NAN; n])
}

fn funnel(f: &super::types::FunnelDef, n: usize) -> FunnelParams {
    FunnelParams {
        p: axes(&f.p, n),
        q: axes(&f.q, n),
        mu: axes(&f.mu, n),
    }
}

impl RobotConfig {
    /// Resolves robot `r` of manifest `m`. Call after [`super::validate::validate`] found no
    /// structural issue; a dimension mismatch left here shows up as NaN and is refused by
    /// the law and plant builders.
    pub fn resolve(m: &Manifest, r: &RobotDef) -> Option<RobotConfig> {
        let n = r.dof();
        let def = m.references.get(&r.reference)?;
        let plant = match r.kind {
            RobotKind::Scara2 => PlantParams::Scara2(r.scara.clone().unwrap_or_default()),
            RobotKind::Omni => PlantParams::Omni(r.omni.clone().unwrap_or_default()),
            RobotKind::Panda => PlantParams::Panda(r.panda.clone().unwrap_or_default()),
            RobotKind::OmniDynamic => {
                PlantParams::OmniDynamic(r.omni_dynamic.clone().unwrap_or_default())
            }
            RobotKind::Urdf => PlantParams::Urdf(r.urdf.clone()?),
        };
        let reference = match def {
            ReferenceDef::Streamed { dim, timeout } => ResolvedReference::Streamed {
                name: r.reference.clone(),
                dim: *dim,
                timeout: *timeout,
            },
            ReferenceDef::JointSinusoid {
                offset,
                amplitude,
                omega,
                phase,
            } => {
                let mut js = JointSinusoid {
                    offset: offset.clone(),
                    amplitude: amplitude.clone(),
                    omega: omega.clone(),
                    phase: if phase.is_empty() {
                        vec![0.0; offset.len()]
                    } else {
                        phase.clone()
                    },
                };
                for (i, o) in js.offset.iter_mut().enumerate() {
                    *o += r
                        .offset
                        .as_ref()
                        .and_then(|v| v.get(i))
                        .copied()
                        .unwrap_or(0.0);
                }
                for p in js.phase.iter_mut() {
                    *p += r.phase;
                }
                ResolvedReference::Joint(js)
            }
            task => {
                let off = r
                    .offset
                    .as_ref()
                    .map(|o| {
                        [
                            o.first().copied().unwrap_or(0.0),
                            o.get(1).copied().unwrap_or(0.0),
                        ]
                    })
                    .unwrap_or([0.0; 2]);
                let path = task.task_path()?.shifted(off, r.phase);
                match &plant {
                    PlantParams::Scara2(p) => ResolvedReference::ScaraIk {
                        path,
                        l1: p.l,
                        l2: p.l,
                        elbow: r.elbow,
                    },
                    PlantParams::Omni(_) | PlantParams::OmniDynamic(_) => {
                        ResolvedReference::PlanarPose {
                            path,
                            heading: r.heading,
                            heading_rate: r.heading_rate,
                        }
                    }
                    // refused by validation: chains track joint-space references
                    PlantParams::Panda(_) | PlantParams::Urdf(_) => return None,
                }
            }
        };
        let b = &r.bounds;
        Some(RobotConfig {
            id: r.id.clone(),
            kind: r.kind,
            run: m.run.clone(),
            law: r.resolved_law(),
            transform: r.transform.clone(),
            reference,
            funnel_x: funnel(&r.funnel_x, n),
            funnel_v: r.funnel_v.as_ref().map(|f| funnel(f, n)),
            v_bar: axes(&r.v_bar, n),
            tau_bar: r.tau_bar.as_ref().map(|t| axes(t, n)),
            bounds: ResolvedBounds {
                m_lower: b.m_lower.as_ref().map(|v| axes(v, n)),
                m_i: b.m_i.as_ref().map(|v| axes(v, n)),
                v_m: b.v_m.as_ref().map(|v| axes(v, n)),
                d_bar: axes(&b.d_bar, n),
                a_r: b.a_r.as_ref().map(|v| axes(v, n)),
                v_r_bar: b.v_r_bar.as_ref().map(|v| axes(v, n)),
            },
            disturbance: r.disturbance.clone(),
            plant,
            classic: r.classic.clone(),
            pid: r.pid.clone(),
            mpc: r.mpc.clone(),
            x0: r.x0.clone(),
            v0: r.v0.clone(),
            brake: r.brake.clone(),
            controller: r.controller.unwrap_or(m.run.controller),
        })
    }

    /// Whether the law runs inside the plant-sim process.
    pub fn in_plant(&self) -> bool {
        self.controller == super::types::ControllerPlacement::InPlant
    }

    /// The fleet name.
    pub fn fleet(&self) -> &str {
        &self.run.name
    }

    /// Configuration dimension.
    pub fn dof(&self) -> usize {
        match &self.plant {
            PlantParams::Urdf(u) => u.dof,
            _ => self.kind.fixed_dof().unwrap_or(0),
        }
    }
}
