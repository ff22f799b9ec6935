//! The manifest as written by a user.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::messages::Mode;
use crate::{Disturbance, Elbow, JointSinusoid, OmniParams, Scara2Params, TaskPath};

/// A whole manifest file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Run settings.
    pub run: RunSettings,
    /// Named shared references.
    #[serde(default)]
    pub references: BTreeMap<String, ReferenceDef>,
    /// The robots.
    #[serde(default)]
    pub robots: Vec<RobotDef>,
    /// Where the nodes of a multi-host run go (`coordinator plan`); absent for one machine.
    #[serde(default)]
    pub deploy: Option<super::deploy::DeploySettings>,
}

fn default_substeps() -> usize {
    1
}
fn default_one() -> u64 {
    1
}
fn default_stale() -> u64 {
    50
}

/// `[run]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// Fleet name: the `<fleet>` chunk of every key expression.
    pub name: String,
    /// Run length (s).
    pub duration: f64,
    /// Control period (s).
    pub dt: f64,
    /// `lockstep` or `realtime`.
    #[serde(default)]
    pub mode: Mode,
    /// Seed for noise disturbances that do not set their own.
    #[serde(default)]
    pub seed: u64,
    /// RK4 substeps per control period.
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// Publish telemetry every N ticks (1 = full rate).
    #[serde(default = "default_one")]
    pub telemetry_every: u64,
    /// A robot is stale after this many periods without a state.
    #[serde(default = "default_stale")]
    pub stale_periods: u64,
    /// Batch the robot traffic: each plant-sim publishes one state message per tick for all
    /// the robots it hosts (`ppc/<fleet>/batch/<node>/state`) and each controller answers
    /// with one command message per state batch; the recorder splits them back into the
    /// per-robot channels. Off by default (one message per robot and tick).
    #[serde(default)]
    pub batch: bool,
    /// A plant-sim puts a robot into its safe stop (zero torque plus a damping brake, or
    /// zero velocity) after this many ticks in a row without a valid command (libfranka
    /// stops after 20), and leaves it when a newer command arrives.
    #[serde(default = "default_watchdog_ticks")]
    pub watchdog_ticks: u64,
    /// Lockstep: how long (wall s) a plant waits for a robot's command before counting the
    /// tick as missed (the watchdog's count); while a robot stays silent each further tick
    /// waits one 50 ms re-send only, so simulated time goes on without its controller.
    #[serde(default = "default_lockstep_timeout")]
    pub lockstep_timeout: f64,
    /// Where each robot's law runs by default: in its own `controller` process
    /// (`separate`) or inside the plant-sim process that hosts its plant (`in-plant`), as
    /// ros2_control's controller manager runs controllers beside the hardware interface.
    /// Either way state, command and telemetry go out on the same keys.
    #[serde(default)]
    pub controller: ControllerPlacement,
    /// The share of ticks a robot may miss its deadline (realtime) before `coordinator run`
    /// calls its guarantee broken (exit status 5); default 0.01.
    #[serde(default = "default_miss_budget")]
    pub miss_budget: f64,
}

fn default_miss_budget() -> f64 {
    0.01
}

/// Where a robot's law runs (`[run] controller`, overridable per robot).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerPlacement {
    /// In a `controller` process: the loop crosses Zenoh twice per tick (state out,
    /// command back), so its deadline is bounded by the inter-process round trip.
    #[default]
    Separate,
    /// In the plant-sim process, on its tick thread: state k, law, command k with no
    /// transport in between; state, command and telemetry are still published for the
    /// coordinator and outside clients, off the loop, on a reliable path.
    InPlant,
}

fn default_watchdog_ticks() -> u64 {
    20
}

fn default_lockstep_timeout() -> f64 {
    5.0
}

impl RunSettings {
    /// Number of control periods in the run, round(duration/dt).
    pub fn ticks(&self) -> u64 {
        (self.duration / self.dt).round().max(0.0) as u64
    }
}

fn default_timeout() -> f64 {
    0.5
}

/// `[references.<name>]`: a parametric trajectory every controller evaluates locally, or a
/// streamed one whose samples arrive on `ppc/<fleet>/ref/<name>`. The parametric ones are
/// the path types themselves ([`TaskPath`], [`JointSinusoid`]), written with their `type`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum ReferenceDef {
    /// Joint-space sinusoids x_i = c_i + A_i sin(ω_i t + φ_i).
    JointSinusoid(JointSinusoid),
    /// Samples (x, ẋ) published by any Zenoh client; held when silent for `timeout` s.
    Streamed {
        /// Dimension of each sample.
        dim: usize,
        /// Silence after which the controller reports the reference stale (s).
        #[serde(default = "default_timeout")]
        timeout: f64,
    },
    /// A task-space path (`circle`, `figure-eight`, `sinusoid`).
    #[serde(untagged)]
    Task(TaskPath),
}

/// The references that are not a [`TaskPath`], as written (their `type` beside their fields).
#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
enum OtherReference {
    JointSinusoid(JointSinusoid),
    Streamed {
        dim: usize,
        #[serde(default = "default_timeout")]
        timeout: f64,
    },
}

impl<'de> Deserialize<'de> for ReferenceDef {
    /// By its `type`: `joint-sinusoid` and `streamed` here, the rest a [`TaskPath`]; errors
    /// name the unknown type or field as a tagged enum's do.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = toml::Value::deserialize(d)?;
        let r = match v.get("type").map(|t| t.as_str()) {
            None => return Err(D::Error::missing_field("type")),
            Some(Some("joint-sinusoid" | "streamed")) => {
                v.try_into::<OtherReference>().map(|o| match o {
                    OtherReference::JointSinusoid(j) => ReferenceDef::JointSinusoid(j),
                    OtherReference::Streamed { dim, timeout } => {
                        ReferenceDef::Streamed { dim, timeout }
                    }
                })
            }
            Some(Some("circle" | "figure-eight" | "sinusoid")) => {
                v.try_into::<TaskPath>().map(ReferenceDef::Task)
            }
            Some(Some(other)) => {
                return Err(D::Error::unknown_variant(
                    other,
                    &[
                        "circle",
                        "figure-eight",
                        "sinusoid",
                        "joint-sinusoid",
                        "streamed",
                    ],
                ))
            }
            Some(None) => return Err(D::Error::custom("`type` must be a string")),
        };
        r.map_err(|e| D::Error::custom(e.message()))
    }
}

impl ReferenceDef {
    /// The task-space path, for the task-space variants.
    pub fn task_path(&self) -> Option<&TaskPath> {
        match self {
            ReferenceDef::Task(p) => Some(p),
            _ => None,
        }
    }
}

/// A robot kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobotKind {
    /// The paper's two-link SCARA arm (n = 2, torque input).
    Scara2,
    /// The kinematic omnidirectional robot (n = 3, body-velocity input).
    Omni,
    /// The Franka Emika Panda (n = 7, torque input on top of gravity compensation).
    Panda,
    /// The dynamic omnidirectional robot (n = 3, body-frame force/torque input).
    OmniDynamic,
    /// A serial-chain arm loaded from URDF (n = its movable joints, torque input).
    Urdf,
}

impl RobotKind {
    /// Configuration dimension, when the kind fixes it (`None` for URDF arms: the file does).
    pub fn fixed_dof(&self) -> Option<usize> {
        match self {
            RobotKind::Scara2 => Some(2),
            RobotKind::Omni | RobotKind::OmniDynamic => Some(3),
            RobotKind::Panda => Some(7),
            RobotKind::Urdf => None,
        }
    }

    /// The law that fits the kind's input.
    pub fn default_law(&self) -> LawKind {
        match self {
            RobotKind::Omni => LawKind::SingleStage,
            _ => LawKind::TwoStage,
        }
    }

    /// Whether the input is a torque (EL plant).
    pub fn torque_input(&self) -> bool {
        !matches!(self, RobotKind::Omni)
    }
}

/// Which law a robot runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// The paper's two-stage law (torque-input robots).
    TwoStage,
    /// The single-stage law (velocity-input robots).
    SingleStage,
    /// The paper's bounded law in the form that fits the robot's input (two-stage for
    /// torque, single-stage for velocity); resolved to one of those two.
    PpcBounded,
    /// Classic PPC (Bechlioulis–Rovithakis), table `classic`.
    PpcClassic,
    /// PID with output limits and anti-windup, table `pid`.
    Pid,
    /// Linear MPC (velocity-input robots), table `mpc`.
    Mpc,
}

impl LawKind {
    /// Whether this is one of the paper's bounded laws (with feasibility conditions).
    pub fn is_paper_law(&self) -> bool {
        matches!(
            self,
            LawKind::TwoStage | LawKind::SingleStage | LawKind::PpcBounded
        )
    }
}

/// A per-axis value: one number for every axis, or one per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerAxis {
    /// The same value on every axis.
    Scalar(f64),
    /// One value per axis.
    Vector(Vec<f64>),
}

impl PerAxis {
    /// The values for `n` axes, or `None` when a vector has another length.
    pub fn resolve(&self, n: usize) -> Option<Vec<f64>> {
        match self {
            PerAxis::Scalar(v) => Some(vec![*v; n]),
            PerAxis::Vector(v) if v.len() == n => Some(v.clone()),
            PerAxis::Vector(v) if v.len() == 1 => Some(vec![v[0]; n]),
            PerAxis::Vector(_) => None,
        }
    }

    /// The number of values given.
    pub fn len(&self) -> usize {
        match self {
            PerAxis::Scalar(_) => 1,
            PerAxis::Vector(v) => v.len(),
        }
    }

    /// True for an empty vector.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl From<f64> for PerAxis {
    fn from(v: f64) -> Self {
        PerAxis::Scalar(v)
    }
}

/// `funnel_x = { p, q, mu }`: ρ(t) = e^{−μt}(p − q) + q.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FunnelDef {
    /// Initial width p.
    pub p: PerAxis,
    /// Steady-state width q.
    pub q: PerAxis,
    /// Decay rate μ.
    pub mu: PerAxis,
}

/// `bounds = { … }`: the bounds of Assumptions 2–5 that the feasibility report uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundsDef {
    /// m̲ (two-stage only).
    #[serde(default)]
    pub m_lower: Option<PerAxis>,
    /// m̲_i (two-stage only).
    #[serde(default)]
    pub m_i: Option<PerAxis>,
    /// max(−V̲_M, V̄_M) (two-stage only).
    #[serde(default)]
    pub v_m: Option<PerAxis>,
    /// d̄: the disturbance bound (N·m for torque robots, m/s or rad/s for velocity robots).
    pub d_bar: PerAxis,
    /// ā_r, the bound on |v̇_r|; default sup|Ψ'|·v̄.
    #[serde(default)]
    pub a_r: Option<PerAxis>,
    /// v̄_r, the bound on |ẋ_ref|; default: measured from the parametric reference
    /// (required in effect for streamed references, else taken as 0).
    #[serde(default)]
    pub v_r_bar: Option<PerAxis>,
}

/// `[[robots]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDef {
    /// Unique id (a key-expression chunk).
    pub id: String,
    /// Kind.
    pub kind: RobotKind,
    /// Law; default by kind.
    #[serde(default)]
    pub law: Option<LawKind>,
    /// Transform name (`sat-cubic`, `sat-sine`, `tanh`, `tanh:K`, `zero-gauss`, `zero-rational`).
    #[serde(default = "default_transform")]
    pub transform: String,
    /// Name of the shared reference it tracks.
    pub reference: String,
    /// Task-space offset added to the reference's centre (m), or a joint-space offset.
    #[serde(default)]
    pub offset: Option<Vec<f64>>,
    /// Phase added to the reference (rad), so robots on one reference are spread along it.
    #[serde(default)]
    pub phase: f64,
    /// Heading reference θ0 for mobile robots on a task-space reference (rad).
    #[serde(default)]
    pub heading: f64,
    /// Heading rate for mobile robots on a task-space reference (rad/s).
    #[serde(default)]
    pub heading_rate: f64,
    /// IK branch for arms on a task-space reference.
    #[serde(default)]
    pub elbow: Elbow,
    /// Position funnel.
    pub funnel_x: FunnelDef,
    /// Velocity funnel (two-stage only).
    #[serde(default)]
    pub funnel_v: Option<FunnelDef>,
    /// v̄ (rad/s or m/s).
    pub v_bar: PerAxis,
    /// τ̄ (two-stage only).
    #[serde(default)]
    pub tau_bar: Option<PerAxis>,
    /// Feasibility bounds.
    pub bounds: BoundsDef,
    /// Disturbance scenario applied by the plant.
    #[serde(default)]
    pub disturbance: Disturbance,
    /// SCARA parameters (kind = "scara2").
    #[serde(default)]
    pub scara: Option<Scara2Params>,
    /// Omni parameters (kind = "omni").
    #[serde(default)]
    pub omni: Option<OmniParams>,
    /// Panda parameters (kind = "panda").
    #[serde(default)]
    pub panda: Option<crate::PandaParams>,
    /// Dynamic omni parameters (kind = "omni-dynamic").
    #[serde(default)]
    pub omni_dynamic: Option<crate::OmniDynamicParams>,
    /// The URDF arm (kind = "urdf").
    #[serde(default)]
    pub urdf: Option<crate::UrdfParams>,
    /// Classic PPC gains (law = "ppc-classic").
    #[serde(default)]
    pub classic: Option<crate::ClassicParams>,
    /// PID gains (law = "pid").
    #[serde(default)]
    pub pid: Option<crate::PidParams>,
    /// MPC settings (law = "mpc").
    #[serde(default)]
    pub mpc: Option<crate::MpcParams>,
    /// Initial configuration; default x_ref(0).
    #[serde(default)]
    pub x0: Option<Vec<f64>>,
    /// Initial velocity; default 0.
    #[serde(default)]
    pub v0: Option<Vec<f64>>,
    /// The safe stop's damping brake gains K_b per axis (τ = −K_b v); default τ_max / v̄
    /// per axis. Ignored for velocity-driven robots, which stop by commanding zero velocity.
    #[serde(default)]
    pub brake: Option<Vec<f64>>,
    /// The `[deploy]` host of this robot's plant-sim (default `deploy.default_host`).
    #[serde(default)]
    pub plant_host: Option<String>,
    /// The `[deploy]` host of this robot's controller (default `deploy.default_host`).
    #[serde(default)]
    pub controller_host: Option<String>,
    /// Where this robot's law runs (default `run.controller`).
    #[serde(default)]
    pub controller: Option<ControllerPlacement>,
}

fn default_transform() -> String {
    "sat-cubic".to_string()
}

impl RobotDef {
    /// The law after resolving `ppc-bounded` (and no law) to the kind's bounded law.
    pub fn resolved_law(&self) -> LawKind {
        match self.law {
            None | Some(LawKind::PpcBounded) => self.kind.default_law(),
            Some(k) => k,
        }
    }

    /// Configuration dimension: the kind's, or a URDF arm's movable joints (0 until the
    /// coordinator has read the file).
    pub fn dof(&self) -> usize {
        self.kind
            .fixed_dof()
            .unwrap_or_else(|| self.urdf.as_ref().map(|u| u.dof).unwrap_or(0))
    }
}

impl Manifest {
    /// Parses TOML, without validation.
    pub fn from_toml(s: &str) -> Result<Manifest, String> {
        toml::from_str(s).map_err(|e| e.to_string())
    }
}
