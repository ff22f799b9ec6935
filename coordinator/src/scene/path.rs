//! A robot's reference path as the 3D view draws it: the tip's positions (base frame) over
//! the run, sampled from its parametric reference. Pure.

use nalgebra::Vector3;
use protocol::RobotConfig;

use super::body::Body;

/// Points sampled along a path.
pub const PATH_SAMPLES: usize = 200;

/// The tip's path (base frame) along `cfg`'s reference over its run, or none for a streamed
/// reference (its samples come over Zenoh) or one that does not build.
pub fn reference_path(cfg: &RobotConfig, body: &Body) -> Vec<Vector3<f64>> {
    let Ok(Some(reference)) = controller::reference::reference_for(cfg) else {
        return Vec::new();
    };
    let n = reference.dim();
    let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
    let duration = cfg.run.duration.max(0.0);
    (0..=PATH_SAMPLES)
        .map(|k| {
            let t = duration * k as f64 / PATH_SAMPLES as f64;
            reference.eval(t, &mut x, &mut v);
            body.tip(&x)
        })
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .collect()
}
