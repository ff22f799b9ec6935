//! The fleet in 3D, as pure geometry (no I/O): what the Foxglove view
//! ([`crate::foxglove`]) and the recorder's 3D channels draw.
//!
//! * [`body`]: a robot's moving frames and their poses at a state (SCARA forward kinematics,
//!   the Panda's DH chain and URDF joints through `plant_sim::chain`, a mobile robot's pose).
//! * [`path`]: a reference path as the tip's positions over the run.
//! * [`layout`]: the per-robot base offsets in the world frame, from the fleet order.
//!
//! Frame names: `world` → `<robot>` (the base, at its offset) → `<robot>/link1` → … (each
//! link's frame relative to the previous), or `<robot>` → `<robot>/body` for a mobile robot.

pub mod body;
pub mod layout;
pub mod path;

use nalgebra::{Isometry3, Vector3};

use crate::fleet::Fleet;
pub use body::{Body, BodyError};

/// The world frame every robot's base hangs from.
pub const WORLD: &str = "world";

/// One robot in the scene.
#[derive(Debug, Clone)]
pub struct RobotScene {
    /// Its id (also its base frame's name).
    pub id: String,
    /// Its base's offset in the world frame.
    pub base: Vector3<f64>,
    /// How its frames move.
    pub body: Body,
    /// Its reference path's tip positions, base frame (empty: none drawn).
    pub path: Vec<Vector3<f64>>,
    /// The URDF text, for an arm loaded from one.
    pub urdf: Option<String>,
}

impl RobotScene {
    /// The frame name of moving frame `name` (`link1`, `body`).
    pub fn frame(&self, name: &str) -> String {
        format!("{}/{name}", self.id)
    }

    /// Every moving frame's (parent frame, child frame, pose in the parent) at state `x`; the
    /// base's own transform from the world is [`RobotScene::base_transform`].
    pub fn transforms(&self, x: &[f64]) -> Vec<(String, String, Isometry3<f64>)> {
        let names = self.body.frames();
        let mut parent = self.id.clone();
        let mut out = Vec::with_capacity(names.len());
        for (name, pose) in names.iter().zip(self.body.local_poses(x)) {
            let child = self.frame(name);
            out.push((parent, child.clone(), pose));
            parent = child;
        }
        out
    }

    /// The base's pose in the world frame.
    pub fn base_transform(&self) -> Isometry3<f64> {
        Isometry3::translation(self.base.x, self.base.y, self.base.z)
    }
}

/// The fleet laid out: one [`RobotScene`] per robot, in fleet order (robots whose plant has
/// no body are left out, with their error).
pub fn fleet_scene(fleet: &Fleet) -> (Vec<RobotScene>, Vec<BodyError>) {
    let mut errors = Vec::new();
    let mut robots = Vec::new();
    for cfg in &fleet.robots {
        match Body::of(cfg) {
            Ok(body) => {
                let path = path::reference_path(cfg, &body);
                let urdf = match &cfg.plant {
                    protocol::PlantParams::Urdf(u) => Some(u.xml.clone()),
                    _ => None,
                };
                robots.push((cfg.id.clone(), body, path, urdf));
            }
            Err(e) => errors.push(e),
        }
    }
    let radii: Vec<f64> = robots
        .iter()
        .map(|(_, b, p, _)| p.iter().map(|v| v.norm()).fold(b.reach(), f64::max))
        .collect();
    let bases = layout::grid(&radii);
    let scene = robots
        .into_iter()
        .zip(bases)
        .map(|((id, body, path, urdf), base)| RobotScene {
            id,
            base,
            body,
            path,
            urdf,
        })
        .collect();
    (scene, errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_demo_fleet_is_laid_out_with_a_frame_per_link() {
        let fleet = Fleet::default_fleet().expect("demo fleet");
        let (scene, errors) = fleet_scene(&fleet);
        assert!(errors.is_empty(), "{errors:?}");
        assert_eq!(scene.len(), fleet.robots.len());
        for (r, cfg) in scene.iter().zip(&fleet.robots) {
            assert_eq!(r.id, cfg.id);
            let t = r.transforms(&vec![0.0; cfg.dof()]);
            assert_eq!(t.len(), r.body.links(), "{}", r.id);
            assert_eq!(t[0].0, r.id, "the first link hangs from the base");
            for w in t.windows(2) {
                assert_eq!(w[1].0, w[0].1, "{}: a chain of frames", r.id);
            }
        }
        let mut bases: Vec<_> = scene.iter().map(|r| r.base).collect();
        bases.dedup();
        assert_eq!(bases.len(), scene.len(), "every robot stands apart");
    }
}
