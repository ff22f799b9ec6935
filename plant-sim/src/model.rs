//! Drake-style plant models: a model declares its dimension and limits and computes
//! derivatives; the state lives outside the model and the integrator is separate.

use nalgebra::DMatrix;

/// An Euler–Lagrange system M(x) ẍ + V(x, ẋ) + G(x) = τ + d (paper eq. sysdyn).
pub trait ElModel: Send + Sync + std::fmt::Debug {
    /// Degrees of freedom n.
    fn dof(&self) -> usize;
    /// Writes the inertia matrix M(x) (n × n, symmetric positive definite) into `m`.
    fn mass_matrix(&self, x: &[f64], m: &mut DMatrix<f64>);
    /// Writes V(x, v) + G(x) (Coriolis/centrifugal plus gravity) into `h`.
    fn bias(&self, x: &[f64], v: &[f64], h: &mut [f64]);
    /// The actuators' torque limit per joint (the hardware clamps to it).
    fn tau_limit(&self) -> &[f64];
    /// Joint friction torque opposing motion, added to the bias; zero by default.
    fn friction(&self, _v: &[f64], _f: &mut [f64]) {}
    /// The generalized force B(x) u that the actuator command u produces; u itself by
    /// default. (The dynamic omni robot takes body-frame forces: B = R(θ).)
    fn generalized_input(&self, _x: &[f64], u: &[f64], tau: &mut [f64]) {
        tau.copy_from_slice(u);
    }
    /// The inverse map: the actuator command u with B(x) u = τ (the watchdog's brake is a
    /// generalized force); τ itself by default.
    fn actuator_input(&self, _x: &[f64], tau: &[f64], u: &mut [f64]) {
        u.copy_from_slice(tau);
    }
    /// Joint position range (min, max), when the model has one; reported, never enforced.
    fn q_range(&self) -> Option<(&[f64], &[f64])> {
        None
    }
    /// Joint velocity limits, when the model has them (the hardware's, e.g. Franka's
    /// published q̇ max); reported by `coordinator check`, never enforced.
    fn qd_limit(&self) -> Option<&[f64]> {
        None
    }
    /// Attaches a point-mass payload (link, mass, position in the link frame); `false` when
    /// the model has no links to attach it to.
    fn set_payload(&mut self, _payload: Option<(usize, f64, [f64; 3])>) -> bool {
        false
    }
}

/// A velocity-input (kinematic) system ẋ = f(x, u) + d.
pub trait VelocityModel: Send + Sync + std::fmt::Debug {
    /// Configuration dimension n (= input dimension).
    fn dof(&self) -> usize;
    /// Writes f(x, u) (without the disturbance) into `xdot`.
    fn velocity(&self, x: &[f64], u: &[f64], xdot: &mut [f64]);
    /// The actuators' velocity limit per input axis.
    fn u_limit(&self) -> &[f64];
}

/// Either kind of model.
#[derive(Debug)]
pub enum PlantModel {
    /// Torque input, state (x, v).
    El(Box<dyn ElModel>),
    /// Velocity input, state x (v is the resulting ẋ).
    Velocity(Box<dyn VelocityModel>),
}

impl PlantModel {
    /// Configuration dimension n.
    pub fn dof(&self) -> usize {
        match self {
            PlantModel::El(m) => m.dof(),
            PlantModel::Velocity(m) => m.dof(),
        }
    }

    /// The hardware input limit ū per axis.
    pub fn input_limit(&self) -> &[f64] {
        match self {
            PlantModel::El(m) => m.tau_limit(),
            PlantModel::Velocity(m) => m.u_limit(),
        }
    }
}
