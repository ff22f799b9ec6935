//! Serial chains from URDF ([`chain_from_urdf`]), parsed with `urdf-rs`.
//!
//! **Supported.** A kinematic tree whose movable joints form a single path from the root link:
//!
//! * `revolute` and `continuous` joints become [`JointKind::Revolute`], `prismatic` joints
//!   [`JointKind::Prismatic`], in the order met walking from the root;
//! * `fixed` joints are folded away: the fixed transform is accumulated into the origin of the
//!   next movable joint, and the child link's inertial is merged (full rigid body,
//!   parallel-axis theorem) into the body of the last movable joint. Subtrees made only of
//!   fixed joints (sensor frames, a rigid hand, `tool0`) may hang off any link and are merged
//!   into that link's body the same way;
//! * any joint axis: the chain's joint frame is the URDF joint frame rotated by `R_align`
//!   (which maps e_z onto the normalised axis), so [`Link::rot`] = R_rpy(origin) · R_align and
//!   the child's `<inertial>` is re-expressed in that frame (com = R_alignᵀ xyz, inertia
//!   R_alignᵀ R_rpy I R_rpyᵀ R_align). URDF's default axis (1, 0, 0) applies when `<axis>` is
//!   omitted. URDF rpy is R = Rz(yaw) Ry(pitch) Rx(roll) = nalgebra's
//!   `Rotation3::from_euler_angles(roll, pitch, yaw)`;
//! * limits: `tau_max` = `<limit effort>` (must be finite and > 0 for every movable joint —
//!   URDF's default is 0, so a missing effort is an error naming the joint), the position
//!   range = `<limit lower upper>` for revolute and prismatic joints and (−∞, +∞) for
//!   continuous ones; `<limit velocity>` becomes the chain's velocity limit (reported by
//!   `coordinator check`, never enforced; 0 or missing = none, ∞);
//! * motor inertia is not part of URDF: the manifest's `urdf.armature` sets it
//!   ([`SerialChain::set_armature`]);
//! * friction: `<dynamics damping>` becomes the viscous coefficient [`Friction::viscous`].
//!
//! **Not supported / ignored.**
//!
//! * `floating`, `planar` and `spherical` joints, and `<mimic>` joints (a coupled joint is not
//!   an independent degree of freedom): [`UrdfError::Unsupported`];
//! * trees with more than one movable branch ([`UrdfError::Branch`]) and closed loops
//!   ([`UrdfError::ClosedLoop`]);
//! * `<dynamics friction>` (Coulomb friction) is **ignored**: the chain's friction model is a
//!   smooth sigmoid whose steepness URDF does not give, and a steep sign-like term stiffens the
//!   fixed-step integration, so we do not invent one. Set [`Link::friction`] by hand if needed;
//! * the root link's inertial and everything rigidly fixed to it (it does not move), visuals,
//!   collisions, materials, transmissions, Gazebo tags, safety controllers, calibration.
//!
//! Gravity is given in the root link's frame.

use std::collections::{HashMap, HashSet};

use nalgebra::{Matrix3, Rotation3, Vector3};
use urdf_rs::JointType;

use super::{ChainError, Friction, Inertial, JointKind, Link, SerialChain};

/// Why a URDF cannot be loaded as a serial chain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// Not well-formed XML, not a URDF document, or duplicate link/joint names.
    #[error("URDF does not parse: {0}")]
    Parse(String),
    /// No link is free of a parent joint (or there are no links).
    #[error("URDF has no root link (every link is the child of a joint, or there are no links)")]
    NoRoot,
    /// More than one link is not the child of any joint.
    #[error("URDF has several root links: {roots:?}")]
    SeveralRoots {
        /// Links that are not the child of any joint.
        roots: Vec<String>,
    },
    /// A joint names a parent or child link that is not defined.
    #[error("joint {joint}: link {link} is not defined")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A link with more than one child subtree containing a movable joint.
    #[error("link {link} branches: the subtrees of {children:?} each contain a movable joint")]
    Branch {
        /// The branching link.
        link: String,
        /// The child links that start a movable subtree.
        children: Vec<String>,
    },
    /// A link that is the child of two joints, or lies on a cycle of joints.
    #[error("link {link} closes a kinematic loop")]
    ClosedLoop {
        /// The link.
        link: String,
    },
    /// A joint type (or feature) a serial chain cannot represent.
    #[error("joint {joint}: {kind} joints are not supported")]
    Unsupported {
        /// The joint.
        joint: String,
        /// Its type, e.g. `floating`.
        kind: String,
    },
    /// A joint with a non-finite origin, a zero or non-finite axis, or invalid damping.
    #[error("joint {joint}: {message}")]
    BadJoint {
        /// The joint.
        joint: String,
        /// Why.
        message: String,
    },
    /// A moving link with a negative or non-finite mass, a non-finite origin or an inertia
    /// tensor that is not positive semi-definite.
    #[error("link {link}: inertial: {message}")]
    BadInertial {
        /// The link.
        link: String,
        /// Why.
        message: String,
    },
    /// The chain's own checks (size, limits), or a limit read from a joint (the message names
    /// the joint).
    #[error(transparent)]
    Chain(#[from] ChainError),
    /// No revolute, continuous or prismatic joint on the path from the root.
    #[error("URDF has no movable joint")]
    NoJoints,
}

/// Loads the serial chain described by the URDF document `xml` under `gravity` (m/s², root
/// link frame). See the module documentation for what is supported.
pub fn chain_from_urdf(xml: &str, gravity: Vector3<f64>) -> Result<SerialChain, UrdfError> {
    let robot = urdf_rs::read_from_string(xml).map_err(|e| UrdfError::Parse(e.to_string()))?;
    chain_from_robot(&robot, gravity)
}

/// A rigid transform: rotation and translation (the pose of a frame in another).
#[derive(Debug, Clone, Copy)]
struct Frame {
    r: Rotation3<f64>,
    p: Vector3<f64>,
}

impl Frame {
    fn identity() -> Self {
        Self {
            r: Rotation3::identity(),
            p: Vector3::zeros(),
        }
    }

    /// `self` then `other` (other expressed in self).
    fn then(&self, other: &Frame) -> Frame {
        Frame {
            r: self.r * other.r,
            p: self.p + self.r * other.p,
        }
    }

    /// A URDF `<origin>`, or `None` if a component is not finite.
    fn from_pose(pose: &urdf_rs::Pose) -> Option<Frame> {
        let (xyz, rpy) = (pose.xyz.0, pose.rpy.0);
        if !xyz.iter().chain(rpy.iter()).all(|x| x.is_finite()) {
            return None;
        }
        Some(Frame {
            r: Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            p: Vector3::from(xyz),
        })
    }
}

/// Two rigid bodies (same frame) as one: total mass, combined centre of mass and inertia about
/// it (parallel-axis theorem on both bodies). Two massless bodies add their inertias.
fn merge(a: &Inertial, b: &Inertial) -> Inertial {
    let total = a.mass + b.mass;
    if total <= 0.0 {
        return Inertial {
            mass: 0.0,
            com: a.com,
            inertia: a.inertia + b.inertia,
        };
    }
    let com = (a.com * a.mass + b.com * b.mass) / total;
    let shift =
        |mass: f64, r: Vector3<f64>| mass * (Matrix3::identity() * r.dot(&r) - r * r.transpose());
    Inertial {
        mass: total,
        com,
        inertia: a.inertia + shift(a.mass, a.com - com) + b.inertia + shift(b.mass, b.com - com),
    }
}

/// The rotation mapping e_z onto the unit vector `a`, without trigonometry (so that an axis
/// of ±z gives exactly the identity or Rx(π)): Rodrigues' formula
/// R = I + [v]× + [v]×² / (1 + c), v = e_z × b, c = b_z, on b with b_z ≥ 0; for a_z < 0 it
/// works on b = Rx(π)ᵀ a and returns Rx(π) · R_b.
fn align_z_to(a: &Vector3<f64>) -> Rotation3<f64> {
    let flip = a.z < 0.0;
    let b = if flip {
        Vector3::new(a.x, -a.y, -a.z)
    } else {
        *a
    };
    let v = Vector3::new(-b.y, b.x, 0.0);
    let vx = v.cross_matrix();
    let r = Matrix3::identity() + vx + vx * vx / (1.0 + b.z);
    let r = Rotation3::from_matrix_unchecked(r);
    if flip {
        Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI) * r
    } else {
        r
    }
}

/// The inertial of URDF link `link` expressed in a frame in which the link frame has pose `f`.
fn inertial_in(link: &urdf_rs::Link, f: &Frame) -> Result<Inertial, UrdfError> {
    let bad = |message: String| UrdfError::BadInertial {
        link: link.name.clone(),
        message,
    };
    let u = &link.inertial;
    let mass = u.mass.value;
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(bad(format!("mass {mass} must be finite and >= 0")));
    }
    let i = &u.inertia;
    #[rustfmt::skip]
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz,
        i.ixy, i.iyy, i.iyz,
        i.ixz, i.iyz, i.izz,
    );
    if !tensor.iter().all(|x| x.is_finite()) {
        return Err(bad("inertia tensor must be finite".into()));
    }
    let eig = tensor.symmetric_eigen().eigenvalues;
    if eig.min() < -1e-9 * eig.amax() {
        return Err(bad(format!(
            "inertia tensor is not positive semi-definite (eigenvalues {:?})",
            eig.as_slice()
        )));
    }
    let origin =
        Frame::from_pose(&u.origin).ok_or_else(|| bad("origin xyz/rpy must be finite".into()))?;
    let r = f.r * origin.r;
    Ok(Inertial {
        mass,
        com: f.p + f.r * origin.p,
        inertia: r.matrix() * tensor * r.matrix().transpose(),
    })
}

/// The chain joint kind of a URDF joint, `None` for a fixed joint.
fn joint_kind(j: &urdf_rs::Joint) -> Result<Option<JointKind>, UrdfError> {
    let unsupported = |kind: &str| UrdfError::Unsupported {
        joint: j.name.clone(),
        kind: kind.into(),
    };
    let kind = match j.joint_type {
        JointType::Fixed => return Ok(None),
        JointType::Revolute | JointType::Continuous => JointKind::Revolute,
        JointType::Prismatic => JointKind::Prismatic,
        JointType::Floating => return Err(unsupported("floating")),
        JointType::Planar => return Err(unsupported("planar")),
        JointType::Spherical => return Err(unsupported("spherical")),
    };
    if j.mimic.is_some() {
        return Err(unsupported("mimic"));
    }
    Ok(Some(kind))
}

/// The joint tree of a URDF robot, indexed: per joint (parent link, child link, kind), per
/// link its parent joint and its child joints.
struct Tree<'a> {
    links: &'a [urdf_rs::Link],
    joints: &'a [urdf_rs::Joint],
    edges: Vec<(usize, usize, Option<JointKind>)>,
    parent_joint: Vec<Option<usize>>,
    child_joints: Vec<Vec<usize>>,
}

impl<'a> Tree<'a> {
    /// Indexes `robot`, refusing duplicate names, unknown links and a link with two parents.
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, UrdfError> {
        let (links, joints) = (&robot.links[..], &robot.joints[..]);
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for (i, l) in links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return Err(UrdfError::Parse(format!(
                    "link {} is defined twice",
                    l.name
                )));
            }
        }
        let mut tree = Tree {
            links,
            joints,
            edges: Vec::with_capacity(joints.len()),
            parent_joint: vec![None; links.len()],
            child_joints: vec![Vec::new(); links.len()],
        };
        let mut joint_names = HashSet::new();
        for (ji, j) in joints.iter().enumerate() {
            if !joint_names.insert(j.name.as_str()) {
                return Err(UrdfError::Parse(format!(
                    "joint {} is defined twice",
                    j.name
                )));
            }
            let kind = joint_kind(j)?;
            let find = |name: &str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| UrdfError::UnknownLink {
                        joint: j.name.clone(),
                        link: name.into(),
                    })
            };
            let (p, c) = (find(&j.parent.link)?, find(&j.child.link)?);
            if tree.parent_joint[c].is_some() || p == c {
                return Err(UrdfError::ClosedLoop {
                    link: links[c].name.clone(),
                });
            }
            tree.parent_joint[c] = Some(ji);
            tree.child_joints[p].push(ji);
            tree.edges.push((p, c, kind));
        }
        Ok(tree)
    }

    /// The one link without a parent joint.
    fn root(&self) -> Result<usize, UrdfError> {
        let roots: Vec<usize> = (0..self.links.len())
            .filter(|&i| self.parent_joint[i].is_none())
            .collect();
        match roots.as_slice() {
            [] => Err(UrdfError::NoRoot),
            [r] => Ok(*r),
            _ => Err(UrdfError::SeveralRoots {
                roots: roots.iter().map(|&i| self.links[i].name.clone()).collect(),
            }),
        }
    }

    /// Breadth-first order from the root; links it misses hang off a cycle of joints.
    fn order_from(&self, root: usize) -> Result<Vec<usize>, UrdfError> {
        let mut order = vec![root];
        let mut k = 0;
        while k < order.len() {
            let l = order[k];
            order.extend(self.child_joints[l].iter().map(|&ji| self.edges[ji].1));
            k += 1;
        }
        if order.len() == self.links.len() {
            return Ok(order);
        }
        let mut seen = vec![false; self.links.len()];
        for &l in &order {
            seen[l] = true;
        }
        // Every unreached link has a parent; following parents must end on a cycle.
        let mut l = (0..self.links.len()).find(|&i| !seen[i]).unwrap_or(root);
        let mut on_path = HashSet::new();
        while on_path.insert(l) {
            match self.parent_joint[l] {
                Some(ji) => l = self.edges[ji].0,
                None => break,
            }
        }
        Err(UrdfError::ClosedLoop {
            link: self.links[l].name.clone(),
        })
    }

    /// Whether the subtree below each link contains a movable joint.
    fn movable_below(&self, order: &[usize]) -> Vec<bool> {
        let mut movable_below = vec![false; self.links.len()];
        for &l in order.iter().rev() {
            movable_below[l] = self.child_joints[l].iter().any(|&ji| {
                let (_, c, kind) = self.edges[ji];
                kind.is_some() || movable_below[c]
            });
        }
        movable_below
    }

    fn joint_origin(&self, ji: usize) -> Result<Frame, UrdfError> {
        Frame::from_pose(&self.joints[ji].origin).ok_or_else(|| UrdfError::BadJoint {
            joint: self.joints[ji].name.clone(),
            message: "origin xyz/rpy must be finite".into(),
        })
    }
}

/// A movable joint's axis alignment, limits and damping, checked.
struct JointLimits {
    align: Rotation3<f64>,
    effort: f64,
    velocity: f64,
    lo: f64,
    hi: f64,
    damping: f64,
}

fn joint_limits(j: &urdf_rs::Joint) -> Result<JointLimits, UrdfError> {
    let bad = |message: String| UrdfError::BadJoint {
        joint: j.name.clone(),
        message,
    };
    let axis = Vector3::from(j.axis.xyz.0);
    let norm = axis.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(bad(format!("axis {:?} must be finite and non-zero", axis)));
    }
    let effort = j.limit.effort;
    if !(effort.is_finite() && effort > 0.0) {
        return Err(ChainError::Limits {
            field: "tau_max",
            message: format!(
                "joint {}: <limit effort> is {effort}, must be finite and > 0 \
                 (URDF's default is 0)",
                j.name
            ),
        }
        .into());
    }
    let (lo, hi) = match j.joint_type {
        JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ => (j.limit.lower, j.limit.upper),
    };
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return Err(ChainError::Limits {
            field: "q_min",
            message: format!("joint {}: lower limit {lo} > upper limit {hi}", j.name),
        }
        .into());
    }
    let damping = j.dynamics.as_ref().map_or(0.0, |d| d.damping);
    if !(damping.is_finite() && damping >= 0.0) {
        return Err(bad(format!("damping {damping} must be finite and >= 0")));
    }
    let v = j.limit.velocity;
    Ok(JointLimits {
        align: align_z_to(&(axis / norm)),
        effort,
        velocity: if v.is_finite() && v > 0.0 {
            v
        } else {
            f64::INFINITY
        },
        lo,
        hi,
        damping,
    })
}

/// The chain's bodies as the walk down the tree produces them.
#[derive(Default)]
struct Bodies {
    out: Vec<Link>,
    tau_max: Vec<f64>,
    qd_max: Vec<f64>,
    q_min: Vec<f64>,
    q_max: Vec<f64>,
}

impl Bodies {
    /// Merges `link`'s inertial (in the current joint frame `f`) into the last movable
    /// body; the root's body (before any movable joint) does not move and is dropped.
    fn absorb(&mut self, link: &urdf_rs::Link, f: &Frame) -> Result<(), UrdfError> {
        if let Some(body) = self.out.last_mut() {
            body.inertial = merge(&body.inertial, &inertial_in(link, f)?);
        }
        Ok(())
    }

    /// Merges every link of the fixed subtrees below joints `fixed` into the current body.
    fn absorb_fixed(&mut self, tree: &Tree, fixed: &[usize], pose: Frame) -> Result<(), UrdfError> {
        if self.out.is_empty() {
            return Ok(());
        }
        let mut stack: Vec<(usize, Frame)> = fixed.iter().map(|&ji| (ji, pose)).collect();
        while let Some((ji, parent_pose)) = stack.pop() {
            let f = parent_pose.then(&tree.joint_origin(ji)?);
            let c = tree.edges[ji].1;
            self.absorb(&tree.links[c], &f)?;
            stack.extend(tree.child_joints[c].iter().map(|&cj| (cj, f)));
        }
        Ok(())
    }

    /// Adds the body behind movable joint `j` (child link `child`, joint frame `origin`);
    /// returns the child link's pose in the new joint frame.
    fn push_movable(
        &mut self,
        j: &urdf_rs::Joint,
        child: &urdf_rs::Link,
        kind: JointKind,
        origin: Frame,
    ) -> Result<Frame, UrdfError> {
        let lim = joint_limits(j)?;
        let frame = origin.then(&Frame {
            r: lim.align,
            p: Vector3::zeros(),
        });
        // The URDF child frame is the chain joint frame rotated by R_alignᵀ.
        let pose = Frame {
            r: lim.align.inverse(),
            p: Vector3::zeros(),
        };
        self.out.push(Link {
            name: child.name.clone(),
            kind,
            rot: frame.r,
            trans: frame.p,
            inertial: inertial_in(child, &pose)?,
            friction: Friction {
                viscous: lim.damping,
                ..Friction::default()
            },
        });
        self.tau_max.push(lim.effort);
        self.qd_max.push(lim.velocity);
        self.q_min.push(lim.lo);
        self.q_max.push(lim.hi);
        Ok(pose)
    }
}

/// The serial chain of `robot`: index its tree, find the root, check it is a tree, then walk
/// down the one branch with movable joints, merging fixed links into the body above them.
fn chain_from_robot(
    robot: &urdf_rs::Robot,
    gravity: Vector3<f64>,
) -> Result<SerialChain, UrdfError> {
    let tree = Tree::new(robot)?;
    let root = tree.root()?;
    let order = tree.order_from(root)?;
    let movable_below = tree.movable_below(&order);
    let mut bodies = Bodies::default();
    // Current URDF link, and its frame's pose in the current chain joint frame.
    let (mut cur, mut pose) = (root, Frame::identity());
    loop {
        let (moving, fixed): (Vec<usize>, Vec<usize>) =
            tree.child_joints[cur].iter().partition(|&&ji| {
                let (_, c, kind) = tree.edges[ji];
                kind.is_some() || movable_below[c]
            });
        if moving.len() > 1 {
            return Err(UrdfError::Branch {
                link: tree.links[cur].name.clone(),
                children: moving
                    .iter()
                    .map(|&ji| tree.links[tree.edges[ji].1].name.clone())
                    .collect(),
            });
        }
        bodies.absorb_fixed(&tree, &fixed, pose)?;
        let Some(&ji) = moving.first() else { break };
        let c = tree.edges[ji].1;
        let origin = pose.then(&tree.joint_origin(ji)?);
        pose = match tree.edges[ji].2 {
            None => {
                bodies.absorb(&tree.links[c], &origin)?;
                origin
            }
            Some(kind) => bodies.push_movable(&tree.joints[ji], &tree.links[c], kind, origin)?,
        };
        cur = c;
    }
    if bodies.out.is_empty() {
        return Err(UrdfError::NoJoints);
    }
    let Bodies {
        out,
        tau_max,
        qd_max,
        q_min,
        q_max,
    } = bodies;
    let mut chain = SerialChain::new(out, gravity, tau_max, q_min, q_max)?;
    chain.set_velocity_limit(Some(qd_max))?;
    Ok(chain)
}

#[cfg(test)]
mod tests;
