//! Physical parameters of the simulated plants, as written in the manifest.

use serde::{Deserialize, Serialize};

use crate::manifest::PerAxis;

/// Parameters of the two-link SCARA arm (two uniform rods of mass m and length l).
///
/// The default is a true SCARA: g = 0, because the arm moves in the horizontal plane and
/// gravity loads no joint. (With g = 9.81 in the arm's plane, m = l = 1, holding the arm
/// still needs up to 2 m g l ≈ 19.6 N·m, twice the paper's τ̄ = 10 N·m: no law could track.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scara2Params {
    /// Mass of each link (kg).
    pub m: f64,
    /// Length of each link (m).
    pub l: f64,
    /// Gravity acting in the arm's plane (m/s²); 0 for a horizontal SCARA.
    pub g: f64,
    /// Actuator torque limit per joint (N·m).
    pub tau_max: [f64; 2],
}

impl Default for Scara2Params {
    fn default() -> Self {
        Self {
            m: 1.0,
            l: 1.0,
            g: 0.0,
            tau_max: [10.0, 10.0],
        }
    }
}

/// Parameters of the kinematic omni robot: body-frame input limits (v_x, v_y in m/s, ω in
/// rad/s). The paper: 0.1, 0.1, 0.1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OmniParams {
    /// |u_i| ≤ u_max\[i\] in the body frame.
    pub u_max: [f64; 3],
}

impl Default for OmniParams {
    fn default() -> Self {
        Self {
            u_max: [0.1, 0.1, 0.1],
        }
    }
}

/// Parameters of the dynamic omnidirectional robot: a rigid planar body of mass m and yaw
/// inertia I_z driven by body-frame force and torque (u_x, u_y in N, u_θ in N·m):
///
/// M q̈ + D q̇ = R(θ) u + d,  q = (x, y, θ),  M = diag(m, m, I_z),  D = diag(b, b, b_θ).
///
/// The defaults are a 20 kg service-robot base (a 0.6 m disc: I_z ≈ ½ m r² = 0.9) with
/// 30 N per body axis and 5 N·m in yaw, light rolling damping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OmniDynamicParams {
    /// m (kg).
    pub mass: f64,
    /// I_z (kg·m²).
    pub inertia_z: f64,
    /// b, isotropic linear damping (N·s/m), so D is the same in the body and world frames.
    pub damping: f64,
    /// b_θ, yaw damping (N·m·s/rad).
    pub damping_theta: f64,
    /// |u_i| ≤ u_max\[i\] in the body frame (N, N, N·m).
    pub u_max: [f64; 3],
}

impl Default for OmniDynamicParams {
    fn default() -> Self {
        Self {
            mass: 20.0,
            inertia_z: 0.9,
            damping: 2.0,
            damping_theta: 0.2,
            u_max: [30.0, 30.0, 5.0],
        }
    }
}

/// No motor inertia: link inertias only (the default, so existing results are unchanged).
fn no_armature() -> PerAxis {
    PerAxis::Scalar(0.0)
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// A serial-chain arm loaded from a URDF file (`kind = "urdf"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrdfParams {
    /// The URDF file, relative to the manifest's directory.
    pub path: String,
    /// Gravity in the base frame (m/s²).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// The actuators add G(q) to the command (as a gravity-compensating torque interface).
    #[serde(default)]
    pub gravity_compensated: bool,
    /// Reflected motor inertia per movable joint, I_a (kg·m²; kg on a prismatic joint),
    /// added to M(q)'s diagonal: one value for every joint or one per joint, ≥ 0; default 0.
    #[serde(default = "no_armature")]
    pub armature: PerAxis,
    /// Movable joints: filled in by the coordinator when it reads the file.
    #[serde(default)]
    pub dof: usize,
    /// The file's text: filled in by the coordinator, so nodes on other machines need no
    /// copy of the file.
    #[serde(default)]
    pub xml: String,
}

/// A payload attached to a link during the run (a point mass in that link's frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadChange {
    /// Link index, 0-based (6 = the Panda's link 7).
    pub link: usize,
    /// Mass (kg).
    pub mass: f64,
    /// Position in the link frame (m).
    #[serde(default)]
    pub com: [f64; 3],
    /// Run time at which it is attached (s).
    pub at: f64,
}

/// Which Franka arm's limits a `panda` robot has. Both use the FER's dynamics (Gaz et al.
/// 2019, identified on an FER); no identified FR3 dynamics are published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PandaArm {
    /// Franka Emika Robot (Panda): franka_ros `joint_limits.yaml`.
    #[default]
    Fer,
    /// Franka Research 3 joint position, velocity and torque limits (Franka's published
    /// "limits for Franka Research 3") on the FER's dynamics: `fr3-limits-on-fer-dynamics`.
    #[serde(rename = "fr3-limits-on-fer-dynamics")]
    Fr3LimitsOnFerDynamics,
}

/// Parameters of the simulated Franka Emika Panda.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PandaParams {
    /// Whose joint limits: `fer` (default) or `fr3-limits-on-fer-dynamics`.
    pub arm: PandaArm,
    /// Reflected motor inertia per joint, I_a (kg·m²), added to M(q)'s diagonal: one value
    /// for all 7 joints or one per joint, ≥ 0. Default 0 (link inertias only). Franka
    /// publishes no per-joint value; MuJoCo Menagerie's Panda sets 0.1 on every joint, a
    /// modelling choice of that model (docs/models.md).
    pub armature: PerAxis,
    /// Gaz et al. sigmoid joint friction on.
    pub friction: bool,
    /// Extra viscous friction on every joint (N·m·s/rad).
    pub viscous: f64,
    /// The actuators add G(q) to the command, as libfranka's torque interface does.
    pub gravity_compensated: bool,
    /// A payload attached mid-run.
    pub payload: Option<PayloadChange>,
}

impl Default for PandaParams {
    fn default() -> Self {
        Self {
            friction: true,
            viscous: 0.0,
            gravity_compensated: true,
            payload: None,
            arm: PandaArm::Fer,
            armature: no_armature(),
        }
    }
}

/// The plant of one robot, by kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PlantParams {
    /// Two-link SCARA arm.
    Scara2(Scara2Params),
    /// Kinematic omnidirectional robot.
    Omni(OmniParams),
    /// Franka Emika Panda (7 joints).
    Panda(PandaParams),
    /// Dynamic omnidirectional robot (force/torque input).
    OmniDynamic(OmniDynamicParams),
    /// A serial-chain arm from URDF.
    Urdf(UrdfParams),
}
