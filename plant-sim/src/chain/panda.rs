//! The Franka Emika Panda (FER) arm: modified DH kinematics (franka_ros, Cognetti's
//! FrankaEmikaPandaDynModel), the dynamic parameters identified by Gaz et al. 2019 (RA-L,
//! supplementary Tables VIII–IX), their sigmoid friction model, and the joint limits of
//! franka_ros `joint_limits.yaml` — as listed in `shared/reference/robot-models.md`.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, Vector3};

use super::{ChainError, Friction, Inertial, Link, SerialChain};

/// Joint position lower limits (rad).
pub const PANDA_Q_MIN: [f64; 7] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Joint position upper limits (rad).
pub const PANDA_Q_MAX: [f64; 7] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Joint velocity limits (rad/s).
pub const PANDA_QD_MAX: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
/// Joint torque limits (N·m).
pub const PANDA_TAU_MAX: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// Franka Research 3 joint position lower limits (rad): Franka's published "limits for
/// Franka Research 3" (FCI documentation, control parameters), as listed in
/// `shared/reference/robot-models.md`.
pub const FR3_Q_MIN: [f64; 7] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
/// FR3 joint position upper limits (rad), same source.
pub const FR3_Q_MAX: [f64; 7] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];
/// FR3 joint velocity limits (rad/s), same source. (The FR3's q̇ limits also shrink near the
/// position limits — libfranka's `computeUpperLimitsJointVelocity`; these are the maxima.)
pub const FR3_QD_MAX: [f64; 7] = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26];
/// FR3 joint torque limits (N·m), same source (equal to the FER's).
pub const FR3_TAU_MAX: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// One arm's joint limits: positions, velocities, torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmLimits {
    /// q min (rad).
    pub q_min: [f64; 7],
    /// q max (rad).
    pub q_max: [f64; 7],
    /// q̇ max (rad/s).
    pub qd_max: [f64; 7],
    /// τ max (N·m).
    pub tau_max: [f64; 7],
}

/// The FER's limits (franka_ros `joint_limits.yaml`).
pub const FER_LIMITS: ArmLimits = ArmLimits {
    q_min: PANDA_Q_MIN,
    q_max: PANDA_Q_MAX,
    qd_max: PANDA_QD_MAX,
    tau_max: PANDA_TAU_MAX,
};

/// The FR3's published limits.
pub const FR3_LIMITS: ArmLimits = ArmLimits {
    q_min: FR3_Q_MIN,
    q_max: FR3_Q_MAX,
    qd_max: FR3_QD_MAX,
    tau_max: FR3_TAU_MAX,
};

/// (a, d, α) per joint, modified DH; θ offsets are 0.
pub(crate) const MDH: [(f64, f64, f64); 7] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -FRAC_PI_2),
    (0.0, 0.316, FRAC_PI_2),
    (0.0825, 0.0, FRAC_PI_2),
    (-0.0825, 0.384, -FRAC_PI_2),
    (0.0, 0.0, FRAC_PI_2),
    (0.088, 0.0, FRAC_PI_2),
];

/// m, c (x, y, z), I (xx, xy, xz, yy, yz, zz) per link, Gaz et al. 2019.
const DYN: [(f64, [f64; 3], [f64; 6]); 7] = [
    (
        4.970684,
        [3.875e-03, 2.081e-03, -4.762e-02],
        [
            7.0337e-01,
            -1.3900e-04,
            6.7720e-03,
            7.0661e-01,
            1.9169e-02,
            9.1170e-03,
        ],
    ),
    (
        0.646926,
        [-3.141e-03, -2.872e-02, 3.495e-03],
        [
            7.9620e-03,
            -3.9250e-03,
            1.0254e-02,
            2.8110e-02,
            7.0400e-04,
            2.5995e-02,
        ],
    ),
    (
        3.228604,
        [2.7518e-02, 3.9252e-02, -6.6502e-02],
        [
            3.7242e-02,
            -4.7610e-03,
            -1.1396e-02,
            3.6155e-02,
            -1.2805e-02,
            1.0830e-02,
        ],
    ),
    (
        3.587895,
        [-5.317e-02, 1.04419e-01, 2.7454e-02],
        [
            2.5853e-02,
            7.7960e-03,
            -1.3320e-03,
            1.9552e-02,
            8.6410e-03,
            2.8323e-02,
        ],
    ),
    (
        1.225946,
        [-1.1953e-02, 4.1065e-02, -3.8437e-02],
        [
            3.5549e-02,
            -2.1170e-03,
            -4.0370e-03,
            2.9474e-02,
            2.2900e-04,
            8.6270e-03,
        ],
    ),
    (
        1.666555,
        [6.0149e-02, -1.4117e-02, -1.0517e-02],
        [
            1.9640e-03,
            1.0900e-04,
            -1.1580e-03,
            4.3540e-03,
            3.4100e-04,
            5.4330e-03,
        ],
    ),
    (
        0.735522,
        [1.0517e-02, -4.252e-03, 6.1597e-02],
        [
            1.2516e-02,
            -4.2800e-04,
            -1.1960e-03,
            1.0027e-02,
            -7.4100e-04,
            4.8150e-03,
        ],
    ),
];

/// (φ1, φ2, φ3) per joint, Gaz et al. 2019.
const FRICTION: [(f64, f64, f64); 7] = [
    (0.54615, 5.1181, 0.039533),
    (0.87224, 9.0657, 0.025882),
    (0.64068, 10.136, -0.04607),
    (1.2794, 5.5903, 0.036194),
    (0.83904, 8.3469, 0.026226),
    (0.30301, 17.133, -0.021047),
    (0.56489, 10.336, 0.0035526),
];

/// The Panda (FER) under gravity g = (0, 0, −9.81) m/s², with friction when `friction` is
/// set (plus `viscous` N·m·s/rad on every joint) and the FER's limits; no armature.
pub fn panda(friction: bool, viscous: f64) -> Result<SerialChain, ChainError> {
    panda_with_limits(friction, viscous, &FER_LIMITS)
}

/// The FER's dynamics (kinematics, Gaz et al. inertials and friction) with `limits`: the
/// FER's own ([`FER_LIMITS`]) or the FR3's ([`FR3_LIMITS`], "FR3 limits on FER dynamics":
/// no identified FR3 dynamics are published).
pub fn panda_with_limits(
    friction: bool,
    viscous: f64,
    limits: &ArmLimits,
) -> Result<SerialChain, ChainError> {
    let links = (0..7)
        .map(|i| {
            let (a, d, alpha) = MDH[i];
            let (m, c, ii) = DYN[i];
            let inertia = Matrix3::new(
                ii[0], ii[1], ii[2], ii[1], ii[3], ii[4], ii[2], ii[4], ii[5],
            );
            let mut l = Link::mdh(
                &format!("panda_link{}", i + 1),
                a,
                d,
                alpha,
                Inertial {
                    mass: m,
                    com: Vector3::from(c),
                    inertia,
                },
            );
            if friction {
                let (p1, p2, p3) = FRICTION[i];
                l.friction = Friction {
                    phi1: p1,
                    phi2: p2,
                    phi3: p3,
                    viscous,
                };
            }
            l
        })
        .collect();
    let mut arm = SerialChain::new(
        links,
        Vector3::new(0.0, 0.0, -9.81),
        limits.tau_max.to_vec(),
        limits.q_min.to_vec(),
        limits.q_max.to_vec(),
    )?;
    arm.set_velocity_limit(Some(limits.qd_max.to_vec()))?;
    Ok(arm)
}
