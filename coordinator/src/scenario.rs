//! The paper's experiments as ready-made configurations (law, plant, reference).
//!
//! The SCARA run uses the paper's law parameters (v̄ = 6 rad/s, τ̄ = 10 N·m,
//! p_x = 0.2, q_x = 0.02, μ_x = 0.1, p_v = 2, q_v = 0.02, μ_v = 0.1) on the default
//! horizontal SCARA (m = 1 kg, l = 1 m, g = 0), tracking a circle in task space.

use controller::reference::{Elbow, PlanarPose, ScaraIk, TaskPath, Trajectory};
use controller::{BoundedTransform, Frame, Funnel, Law, SingleStageLaw, TwoStageLaw};
use plant_sim::{Disturbance, OmniKinematic, OmniParams, Plant, PlantModel, Scara2, Scara2Params};

/// A closed-loop setup ready for [`crate::sim::simulate`].
#[derive(Debug)]
pub struct Setup {
    /// The law.
    pub law: Law,
    /// The plant, at the reference's initial point.
    pub plant: Plant,
    /// The reference.
    pub reference: Box<dyn TrajectoryDebug>,
    /// Control period.
    pub dt: f64,
}

/// A [`Trajectory`] that is also `Debug`.
pub trait TrajectoryDebug: Trajectory + std::fmt::Debug + Send + Sync {}
impl<T: Trajectory + std::fmt::Debug + Send + Sync> TrajectoryDebug for T {}

/// The SCARA's circle: centre (1.2, 0) m, radius 0.3 m, ω = 0.5 rad/s, elbow up — this
/// project's choice (the paper says "circular trajectory" and gives no centre, radius or speed).
pub fn scara_circle() -> TaskPath {
    TaskPath::Circle {
        center: [1.2, 0.0],
        radius: 0.3,
        omega: 0.5,
        phase: 0.0,
    }
}

/// The SCARA with the paper's limits and funnels on [`scara_circle`], transform `psi` and
/// disturbance `d`, at period `dt`.
pub fn paper_scara(psi: BoundedTransform, d: Disturbance, dt: f64) -> Setup {
    let params = Scara2Params::default();
    let reference = ScaraIk::new(scara_circle(), params.l, params.l, Elbow::Up)
        .expect("circle inside workspace");
    let law = TwoStageLaw::new(
        Funnel::uniform("x", 2, 0.2, 0.02, 0.1).expect("paper funnel"),
        Funnel::uniform("v", 2, 2.0, 0.02, 0.1).expect("paper funnel"),
        &[6.0, 6.0],
        &[10.0, 10.0],
        psi,
    )
    .expect("paper limits");
    let mut x0 = [0.0; 2];
    let mut v0 = [0.0; 2];
    reference.eval(0.0, &mut x0, &mut v0);
    let model = PlantModel::El(Box::new(Scara2::new(params).expect("default params")));
    let plant = Plant::new(model, &x0, &[0.0, 0.0], dt, 1, d).expect("valid plant");
    Setup {
        law: Law::TwoStage(law),
        plant,
        reference: Box::new(reference),
        dt,
    }
}

/// The SCARA's sinusoidal disturbance d = (2 sin t, 2 cos t) N·m: amplitude at the paper's
/// d̄ = 2 N·m; the paper shows a sinusoid but gives no amplitude or frequency (ours).
pub fn paper_scara_disturbance() -> Disturbance {
    Disturbance::Sinusoid {
        amplitude: vec![2.0],
        omega: vec![1.0],
        phase: vec![0.0, std::f64::consts::FRAC_PI_2],
    }
}

/// The omni robot on a circle of radius 0.5 m at 0.05 m/s (ω = 0.1 rad/s), heading held at 0.
///
/// World-frame bounds v̄ = (0.07, 0.07, 0.1): the body-frame command then never exceeds
/// ‖(0.07, 0.07)‖ = 0.099 m/s on a linear axis, inside the hardware's 0.1 m/s.
pub fn omni_circle(psi: BoundedTransform, d: Disturbance, dt: f64) -> Setup {
    let reference = PlanarPose {
        path: TaskPath::Circle {
            center: [0.0, 0.0],
            radius: 0.5,
            omega: 0.1,
            phase: 0.0,
        },
        heading: 0.0,
        heading_rate: 0.0,
    };
    let law = SingleStageLaw::new(
        Funnel::new("x", &[0.1, 0.1, 0.1], &[0.01, 0.01, 0.01], &[0.1, 0.1, 0.1]).expect("funnel"),
        &[0.07, 0.07, 0.1],
        psi,
        Frame::PlanarBody { heading: 2 },
    )
    .expect("limits");
    let mut x0 = [0.0; 3];
    let mut v0 = [0.0; 3];
    reference.eval(0.0, &mut x0, &mut v0);
    let model = PlantModel::Velocity(Box::new(
        OmniKinematic::new(OmniParams::default()).expect("params"),
    ));
    let plant = Plant::new(model, &x0, &[0.0; 3], dt, 1, d).expect("valid plant");
    Setup {
        law: Law::SingleStage(law),
        plant,
        reference: Box::new(reference),
        dt,
    }
}
