//! Parameters of the baseline laws the paper compares against (manifest tables `classic`,
//! `pid`, `mpc`), one value for every axis or one per axis.

use serde::{Deserialize, Serialize};

use crate::manifest::PerAxis;

/// Classic PPC (Bechlioulis–Rovithakis): u = −k ⊙ T(ε), T(ε) = ln((1 + ε)/(1 − ε)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassicParams {
    /// k_x: gain of the position stage (the only stage for a velocity-input robot).
    pub k_x: PerAxis,
    /// k_v: gain of the velocity stage (torque-input robots).
    #[serde(default)]
    pub k_v: Option<PerAxis>,
}

/// PID with output limits and anti-windup by conditional integration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidParams {
    /// Proportional gain.
    pub kp: PerAxis,
    /// Integral gain.
    #[serde(default = "zero")]
    pub ki: PerAxis,
    /// Derivative gain (on the measured error rate v − ẋ_ref).
    #[serde(default = "zero")]
    pub kd: PerAxis,
    /// Output limit per axis; default the robot's command bound (τ̄, or v̄).
    #[serde(default)]
    pub u_limit: Option<PerAxis>,
}

fn zero() -> PerAxis {
    PerAxis::Scalar(0.0)
}

/// Linear MPC on the kinematic (integrator) model x_{k+1} = x_k + dt u_k in world axes,
/// with |u| ⪯ v̄, solved every step as a QP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcParams {
    /// Prediction horizon N (steps).
    pub horizon: usize,
    /// State weight Q (diagonal).
    pub q: PerAxis,
    /// Input weight R (diagonal).
    pub r: PerAxis,
    /// Prediction step (s); default the control period.
    #[serde(default)]
    pub dt: Option<f64>,
}
