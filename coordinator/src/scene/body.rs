//! A robot's body for the 3D view: its moving frames (one per link, or one for a mobile
//! robot's chassis), each frame's pose relative to its parent at a state x, and the segments
//! drawn between joint frames. Pure: no I/O.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use plant_sim::chain::{chain_from_urdf, SerialChain};
use protocol::{PlantParams, RobotConfig};

/// How a robot's frames move with its state.
#[derive(Debug, Clone)]
pub enum Body {
    /// A planar two-link arm (SCARA) with both links of length `l`: joint 1 at the base,
    /// joint 2 at the end of link 1, rotating about z.
    Planar2 {
        /// Link length (m).
        l: f64,
    },
    /// A serial chain (the Panda from its DH table, a URDF arm).
    Chain(Box<SerialChain>),
    /// A mobile robot whose state is its planar pose (x, y, θ).
    Mobile,
}

/// Why a robot has no body.
#[derive(Debug, thiserror::Error)]
#[error("robot {robot}: {message}")]
pub struct BodyError {
    /// The robot.
    pub robot: String,
    /// Why.
    pub message: String,
}

impl Body {
    /// The body of `cfg`'s plant.
    pub fn of(cfg: &RobotConfig) -> Result<Body, BodyError> {
        let err = |message: String| BodyError {
            robot: cfg.id.clone(),
            message,
        };
        Ok(match &cfg.plant {
            PlantParams::Scara2(p) => Body::Planar2 { l: p.l },
            PlantParams::Omni(_) | PlantParams::OmniDynamic(_) => Body::Mobile,
            PlantParams::Panda(_) => Body::Chain(Box::new(
                plant_sim::chain::panda(false, 0.0).map_err(|e| err(e.to_string()))?,
            )),
            PlantParams::Urdf(u) => Body::Chain(Box::new(
                chain_from_urdf(&u.xml, Vector3::from(u.gravity))
                    .map_err(|e| err(format!("{}: {e}", u.path)))?,
            )),
        })
    }

    /// The moving frames' names, relative to the robot's base frame: `link1`, `link2`, … for
    /// an arm, `body` for a mobile robot.
    pub fn frames(&self) -> Vec<String> {
        match self {
            Body::Mobile => vec!["body".into()],
            _ => (1..=self.links()).map(|i| format!("link{i}")).collect(),
        }
    }

    /// How many moving frames.
    pub fn links(&self) -> usize {
        match self {
            Body::Planar2 { .. } => 2,
            Body::Chain(c) => c.links().len(),
            Body::Mobile => 1,
        }
    }

    /// Each moving frame's pose in its parent's (the base's for the first) at state `x`.
    pub fn local_poses(&self, x: &[f64]) -> Vec<Isometry3<f64>> {
        let at = |i: usize| x.get(i).copied().unwrap_or(0.0);
        match self {
            Body::Planar2 { l } => vec![
                rot_z(Vector3::zeros(), at(0)),
                rot_z(Vector3::new(*l, 0.0, 0.0), at(1)),
            ],
            Body::Chain(c) => c.joint_poses(x),
            Body::Mobile => vec![rot_z(Vector3::new(at(0), at(1), 0.0), at(2))],
        }
    }

    /// Each moving frame's pose in the base frame at `x`.
    pub fn poses(&self, x: &[f64]) -> Vec<Isometry3<f64>> {
        let mut acc = Isometry3::identity();
        self.local_poses(x)
            .into_iter()
            .map(|t| {
                acc *= t;
                acc
            })
            .collect()
    }

    /// The tip (the end of the last segment, or the chassis' centre) in the base frame.
    pub fn tip(&self, x: &[f64]) -> Vector3<f64> {
        let poses = self.poses(x);
        let last = poses.last().copied().unwrap_or_else(Isometry3::identity);
        let end = self.segment_end(poses.len().saturating_sub(1));
        last.transform_point(&nalgebra::Point3::from(end.unwrap_or_else(Vector3::zeros)))
            .coords
    }

    /// The end of the segment drawn from frame `i`'s origin, in frame `i` (the next joint's
    /// fixed origin; the last link's own length for a SCARA; none for a chain's last link or a
    /// mobile robot).
    pub fn segment_end(&self, i: usize) -> Option<Vector3<f64>> {
        match self {
            Body::Planar2 { l } => Some(Vector3::new(*l, 0.0, 0.0)),
            Body::Chain(c) => c.links().get(i + 1).map(|next| next.trans),
            Body::Mobile => None,
        }
    }

    /// How far from the base any frame reaches (m): the sum of the segments' lengths.
    pub fn reach(&self) -> f64 {
        (0..self.links())
            .filter_map(|i| self.segment_end(i))
            .map(|v| v.norm())
            .sum::<f64>()
            + match self {
                Body::Chain(c) => c.links().first().map_or(0.0, |l| l.trans.norm()),
                _ => 0.0,
            }
    }
}

/// A pose translated by `p` and rotated by `theta` about z.
fn rot_z(p: Vector3<f64>, theta: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scara_tip_is_its_forward_kinematics() {
        let b = Body::Planar2 { l: 0.8 };
        let (q1, q2) = (0.4_f64, -1.1_f64);
        let tip = b.tip(&[q1, q2]);
        let want = Vector3::new(
            0.8 * q1.cos() + 0.8 * (q1 + q2).cos(),
            0.8 * q1.sin() + 0.8 * (q1 + q2).sin(),
            0.0,
        );
        assert!((tip - want).norm() < 1e-12, "{tip} vs {want}");
        let elbow = b.poses(&[q1, q2])[1].translation.vector;
        assert!((elbow - Vector3::new(0.8 * q1.cos(), 0.8 * q1.sin(), 0.0)).norm() < 1e-12);
        assert_eq!(b.frames(), ["link1", "link2"]);
        assert!((b.reach() - 1.6).abs() < 1e-12);
    }

    #[test]
    fn a_mobile_robot_is_one_frame_at_its_pose() {
        let b = Body::Mobile;
        let p = b.poses(&[1.0, -2.0, 0.5]);
        assert_eq!(p.len(), 1);
        assert!((p[0].translation.vector - Vector3::new(1.0, -2.0, 0.0)).norm() < 1e-12);
        assert!((p[0].rotation.angle() - 0.5).abs() < 1e-12);
        assert_eq!(b.frames(), ["body"]);
    }

    #[test]
    fn the_panda_body_has_seven_links_reaching_about_a_metre() {
        let b = Body::Chain(Box::new(plant_sim::chain::panda(false, 0.0).unwrap()));
        assert_eq!(b.links(), 7);
        let tip = b.tip(&[0.0; 7]);
        assert!(
            (tip - Vector3::new(0.088, 0.0, 1.033)).norm() < 1e-12,
            "{tip}"
        );
        assert!(b.reach() > 1.0 && b.reach() < 1.3, "{}", b.reach());
    }
}
