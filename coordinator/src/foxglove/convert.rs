//! The scene as Foxglove's standard messages: each robot's frames as `foxglove.FrameTransforms`,
//! the arms' segments, the mobile robots' chassis and the reference paths as one
//! `foxglove.SceneUpdate`, the run's events as `foxglove.Log`. Pure: no I/O.

use ::foxglove::messages::{
    line_primitive, log, Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms,
    LinePrimitive, Log, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3,
};
use nalgebra::{Isometry3, UnitQuaternion};
use protocol::{EventMsg, Severity};

use crate::scene::{Body, RobotScene, WORLD};

/// Run time `t` (s) as a Foxglove timestamp (negative or non-finite: 0).
pub fn timestamp(t: f64) -> Timestamp {
    let ns = run_ns(t);
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// Run time `t` (s) in ns (negative or non-finite: 0), the log time of every message.
pub fn run_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

fn v3(v: &nalgebra::Vector3<f64>) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn quat(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn pose(p: &Isometry3<f64>) -> Pose {
    Pose {
        position: Some(v3(&p.translation.vector)),
        orientation: Some(quat(&p.rotation)),
    }
}

fn transform(t: f64, parent: &str, child: &str, p: &Isometry3<f64>) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(v3(&p.translation.vector)),
        rotation: Some(quat(&p.rotation)),
    }
}

/// Robot `r`'s frames at run time `t` and state `x`: the world → base transform, then one
/// per link (parent → child).
pub fn frame_transforms(r: &RobotScene, t: f64, x: &[f64]) -> FrameTransforms {
    let mut transforms = vec![transform(t, WORLD, &r.id, &r.base_transform())];
    for (parent, child, p) in r.transforms(x) {
        transforms.push(transform(t, &parent, &child, &p));
    }
    FrameTransforms { transforms }
}

/// A colour per robot, by its place in the fleet.
pub fn color(i: usize) -> Color {
    const PALETTE: [(f64, f64, f64); 6] = [
        (0.12, 0.47, 0.71),
        (1.0, 0.5, 0.05),
        (0.17, 0.63, 0.17),
        (0.84, 0.15, 0.16),
        (0.58, 0.4, 0.74),
        (0.55, 0.34, 0.29),
    ];
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    Color { r, g, b, a: 1.0 }
}

/// Thickness of the drawn links (m).
const LINK_D: f64 = 0.05;

/// One entity per moving frame (frame-locked, so it moves with the transforms): a cylinder
/// along each segment and a sphere at each joint; a box and a heading arrow for a chassis.
fn body_entities(r: &RobotScene, c: &Color, t: f64) -> Vec<SceneEntity> {
    let names = r.body.frames();
    names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let frame = r.frame(name);
            let mut e = entity(t, &frame, &frame);
            if matches!(r.body, Body::Mobile) {
                e.cubes.push(CubePrimitive {
                    pose: Some(pose(&Isometry3::identity())),
                    size: Some(Vector3 {
                        x: 0.3,
                        y: 0.2,
                        z: 0.1,
                    }),
                    color: Some(*c),
                });
                return e;
            }
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(&Isometry3::identity())),
                size: Some(Vector3 {
                    x: 1.6 * LINK_D,
                    y: 1.6 * LINK_D,
                    z: 1.6 * LINK_D,
                }),
                color: Some(*c),
            });
            if let Some(end) = r.body.segment_end(i).filter(|v| v.norm() > 1e-6) {
                e.cylinders.push(segment(&end, c));
            }
            e
        })
        .collect()
}

/// A cylinder from the frame's origin to `end` (its z along the segment).
fn segment(end: &nalgebra::Vector3<f64>, c: &Color) -> CylinderPrimitive {
    let len = end.norm();
    let rot = UnitQuaternion::rotation_between(&nalgebra::Vector3::z(), end).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), std::f64::consts::PI)
    });
    let at = Isometry3::from_parts((end / 2.0).into(), rot);
    CylinderPrimitive {
        pose: Some(pose(&at)),
        size: Some(Vector3 {
            x: LINK_D,
            y: LINK_D,
            z: len,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(*c),
    }
}

fn entity(t: f64, frame: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(t)),
        frame_id: frame.to_string(),
        id: id.to_string(),
        frame_locked: true,
        ..SceneEntity::default()
    }
}

/// Robot `r`'s reference path (a line in its base frame) and its name over the base.
fn path_entity(r: &RobotScene, c: &Color, t: f64) -> SceneEntity {
    let mut e = entity(t, &r.id, &format!("{}/path", r.id));
    if r.path.len() >= 2 {
        e.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(pose(&Isometry3::identity())),
            thickness: 0.01,
            scale_invariant: false,
            points: r
                .path
                .iter()
                .map(|p| Point3 {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                })
                .collect(),
            color: Some(Color { a: 0.6, ..*c }),
            ..LinePrimitive::default()
        });
    }
    e.texts.push(TextPrimitive {
        pose: Some(pose(&Isometry3::translation(0.0, 0.0, 0.25))),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(*c),
        text: r.id.clone(),
    });
    e
}

/// The whole fleet's drawing at run time `t`: every robot's links (or chassis) and path.
pub fn scene_update(robots: &[RobotScene], t: f64) -> SceneUpdate {
    let mut entities = Vec::new();
    for (i, r) in robots.iter().enumerate() {
        let c = color(i);
        entities.extend(body_entities(r, &c, t));
        entities.push(path_entity(r, &c, t));
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// An event as a log line: its robot as the name, its severity as the level.
pub fn event_log(e: &EventMsg) -> Log {
    let level = match e.severity {
        Severity::Info => log::Level::Info,
        Severity::Warning => log::Level::Warning,
        Severity::Error => log::Level::Error,
    };
    let axis = e.axis.map(|a| format!(" axis {a}")).unwrap_or_default();
    Log {
        timestamp: Some(timestamp(e.t_end.unwrap_or(e.t_start))),
        level: level as i32,
        message: format!("{}{axis}: {}", e.kind, e.message),
        name: e.robot.clone().unwrap_or_else(|| "fleet".into()),
        ..Log::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::Fleet;
    use crate::scene::fleet_scene;

    #[test]
    fn every_robot_gets_its_base_and_one_transform_per_link() {
        let fleet = Fleet::default_fleet().unwrap();
        let (scene, _) = fleet_scene(&fleet);
        for r in &scene {
            let n = r.body.links();
            let ft = frame_transforms(r, 1.25, &vec![0.1; n.max(3)]);
            assert_eq!(ft.transforms.len(), 1 + n, "{}", r.id);
            assert_eq!(ft.transforms[0].parent_frame_id, WORLD);
            assert_eq!(ft.transforms[0].child_frame_id, r.id);
            let ts = ft.transforms[0].timestamp.unwrap();
            assert_eq!(ts, Timestamp::new(1, 250_000_000));
        }
        let su = scene_update(&scene, 0.0);
        let paths = su
            .entities
            .iter()
            .filter(|e| e.id.ends_with("/path"))
            .count();
        assert_eq!(paths, scene.len());
    }

    #[test]
    fn a_segment_cylinder_spans_its_segment() {
        let end = nalgebra::Vector3::new(0.0, 0.3, 0.4);
        let c = segment(&end, &color(0));
        let size = c.size.unwrap();
        assert!((size.z - 0.5).abs() < 1e-12);
        let p = c.pose.unwrap();
        let o = p.orientation.unwrap();
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
        let tip = q * nalgebra::Vector3::new(0.0, 0.0, 0.25);
        let centre = p.position.unwrap();
        assert!((nalgebra::Vector3::new(centre.x, centre.y, centre.z) + tip - end).norm() < 1e-12);
    }
}
