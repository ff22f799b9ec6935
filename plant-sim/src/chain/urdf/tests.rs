//! Tests of URDF loading: a two-link file against the SCARA closed form, rotated frames and
//! axes, fixed joints merged into their links, limits, continuous and prismatic joints, and
//! the files refused (branching trees, floating joints).

use nalgebra::DMatrix;
use proptest::prelude::*;

use super::*;
use crate::{ElModel, Scara2, Scara2Params};

const TWO_LINK: &str = include_str!("../../../../deploy/robots/two-link.urdf");
const G: f64 = 9.81;

fn scara(g: f64) -> Scara2 {
    Scara2::new(Scara2Params {
        m: 1.0,
        l: 1.0,
        g,
        tau_max: [15.0, 15.0],
    })
    .unwrap()
}

fn mass(m: &dyn ElModel, q: &[f64]) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(2, 2);
    m.mass_matrix(q, &mut out);
    out
}

fn bias(m: &dyn ElModel, q: &[f64], qd: &[f64]) -> [f64; 2] {
    let mut h = [0.0; 2];
    m.bias(q, qd, &mut h);
    h
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
}

fn assert_same_dynamics(a: &dyn ElModel, b: &dyn ElModel, q: &[f64], qd: &[f64], rel: f64) {
    let (ma, mb) = (mass(a, q), mass(b, q));
    for (x, y) in ma.iter().zip(mb.iter()) {
        assert!(close(*x, *y, rel), "q {q:?}: M\n{ma}\nvs\n{mb}");
    }
    let (ha, hb) = (bias(a, q, qd), bias(b, q, qd));
    for i in 0..2 {
        assert!(
            close(ha[i], hb[i], rel),
            "q {q:?} qd {qd:?}: bias {ha:?} vs {hb:?}"
        );
    }
}

// --- URDF text builders for the tests --------------------------------------------------

fn v3(v: Vector3<f64>) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

fn rpy(r: &Rotation3<f64>) -> String {
    let (a, b, c) = r.euler_angles();
    format!("{a} {b} {c}")
}

/// A link with an inertial: mass, origin (xyz, rpy) and the full tensor.
fn link(name: &str, m: f64, xyz: Vector3<f64>, rpy: &str, t: Matrix3<f64>) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="{}" rpy="{rpy}"/><mass value="{m}"/>
           <inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/></inertial></link>"#,
        v3(xyz),
        t[(0, 0)],
        t[(0, 1)],
        t[(0, 2)],
        t[(1, 1)],
        t[(1, 2)],
        t[(2, 2)]
    )
}

fn bare_link(name: &str) -> String {
    format!(r#"<link name="{name}"/>"#)
}

/// A joint; `axis` is ignored for fixed joints.
#[allow(clippy::too_many_arguments)]
fn joint(
    name: &str,
    kind: &str,
    parent: &str,
    child: &str,
    xyz: Vector3<f64>,
    rpy: &str,
    axis: Vector3<f64>,
    effort: f64,
) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
           <origin xyz="{}" rpy="{rpy}"/><axis xyz="{}"/>
           <limit lower="-3" upper="3" effort="{effort}" velocity="1"/></joint>"#,
        v3(xyz),
        v3(axis)
    )
}

fn robot(parts: &[String]) -> String {
    format!(r#"<robot name="t">{}</robot>"#, parts.concat())
}

/// A uniform thin rod of mass m, length l along x, about its centre.
fn rod(m: f64, l: f64) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1e-4 * m, m * l * l / 12.0, m * l * l / 12.0))
}

fn rev(name: &str, parent: &str, child: &str, xyz: Vector3<f64>) -> String {
    joint(
        name,
        "revolute",
        parent,
        child,
        xyz,
        "0 0 0",
        Vector3::z(),
        15.0,
    )
}

fn fixed(name: &str, parent: &str, child: &str, xyz: Vector3<f64>, rpy: &str) -> String {
    joint(name, "fixed", parent, child, xyz, rpy, Vector3::z(), 0.0)
}

/// The two-link arm built by the helpers, plus `extra` parts.
fn two_link_with(extra: &[String]) -> String {
    let half = Vector3::new(0.5, 0.0, 0.0);
    let mut parts = vec![
        bare_link("base"),
        rev("j1", "base", "l1", Vector3::zeros()),
        link("l1", 1.0, half, "0 0 0", rod(1.0, 1.0)),
        rev("j2", "l1", "l2", Vector3::x()),
        link("l2", 1.0, half, "0 0 0", rod(1.0, 1.0)),
    ];
    parts.extend_from_slice(extra);
    robot(&parts)
}

fn two_link(g: Vector3<f64>) -> SerialChain {
    chain_from_urdf(TWO_LINK, g).unwrap()
}

fn state() -> impl Strategy<Value = ([f64; 2], [f64; 2])> {
    (
        proptest::array::uniform2(-std::f64::consts::PI..std::f64::consts::PI),
        proptest::array::uniform2(-5.0f64..5.0),
    )
}

fn euler() -> impl Strategy<Value = Rotation3<f64>> {
    proptest::array::uniform3(-3.0f64..3.0)
        .prop_map(|a| Rotation3::from_euler_angles(a[0], a[1], a[2]))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// deploy/robots/two-link.urdf is the paper's SCARA, M and V exactly, and G with
    /// gravity along −y of the base frame.
    #[test]
    fn two_link_file_is_the_scara_closed_form((q, qd) in state()) {
        assert_same_dynamics(&two_link(Vector3::zeros()), &scara(0.0), &q, &qd, 1e-12);
        assert_same_dynamics(&two_link(Vector3::new(0.0, -G, 0.0)), &scara(G), &q, &qd, 1e-12);
    }

    /// The same physical arm written with arbitrarily rotated link frames (random rpy on
    /// every joint origin and inertial, the axes given in the rotated frames, with random
    /// sign), an extra fixed frame with a random pose between link 1 and joint 2, and the
    /// link-2 inertia as a full tensor: M and V + G are the SCARA's up to the joint signs
    /// S = diag(s1, s2), M(q) = S M_scara(S q) S, h(q, q̇) = S h_scara(S q, S q̇).
    #[test]
    fn rotated_frames_and_axes_give_the_same_arm(
        (q, qd) in state(),
        r1 in euler(),
        r2 in euler(),
        rm in euler(),
        pm in proptest::array::uniform3(-1.0f64..1.0),
        s in proptest::array::uniform2(proptest::bool::ANY),
    ) {
        let s = s.map(|b| if b { -1.0 } else { 1.0 });
        let (half, d2) = (Vector3::new(0.5, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0));
        let pm = Vector3::from(pm);
        let xml = robot(&[
            bare_link("base"),
            joint("j1", "revolute", "base", "l1", Vector3::zeros(), &rpy(&r1),
                  s[0] * (r1.inverse() * Vector3::z()), 15.0),
            // link 1's inertia rotated by the inertial origin's rpy
            link("l1", 1.0, r1.inverse() * half, &rpy(&r1.inverse()), rod(1.0, 1.0)),
            fixed("jm", "l1", "mid", pm, &rpy(&rm)),
            bare_link("mid"),
            joint("j2", "revolute", "mid", "l2", rm.inverse() * (r1.inverse() * d2 - pm),
                  &rpy(&(rm.inverse() * r1.inverse() * r2)), s[1] * (r2.inverse() * Vector3::z()), 15.0),
            // link 2's inertia as a full tensor in its rotated frame
            link("l2", 1.0, r2.inverse() * half, "0 0 0",
                 r2.matrix().transpose() * rod(1.0, 1.0) * r2.matrix()),
        ]);
        let g = Vector3::new(0.0, -G, 0.0);
        let chain = chain_from_urdf(&xml, g).unwrap();
        let sq = [s[0] * q[0], s[1] * q[1]];
        let sqd = [s[0] * qd[0], s[1] * qd[1]];
        let (m, ms) = (mass(&chain, &q), mass(&scara(G), &sq));
        for i in 0..2 { for j in 0..2 {
            prop_assert!(close(m[(i, j)], s[i] * s[j] * ms[(i, j)], 1e-9), "M\n{m}\nvs\n{ms}");
        }}
        let (h, hs) = (bias(&chain, &q, &qd), bias(&scara(G), &sq, &sqd));
        for i in 0..2 {
            prop_assert!(close(h[i], s[i] * hs[i], 1e-9), "h {h:?} vs S hs {hs:?}");
        }
    }

    /// A 0.5 kg point mass in a fixed child link at the tip of link 2 (reached through a
    /// fixed joint at the middle of link 2 turned by 90° about z) is the two-link chain with
    /// that payload attached by `set_payload`.
    #[test]
    fn fixed_tip_mass_equals_payload((q, qd) in state()) {
        let xml = two_link_with(&[
            fixed("jt", "l2", "tip", Vector3::new(0.5, 0.0, 0.0), "0 0 1.5707963267948966"),
            link("tip", 0.5, Vector3::new(0.0, -0.5, 0.0), "0 0 0", Matrix3::zeros()),
        ]);
        let g = Vector3::new(0.0, -G, 0.0);
        let with_tip = chain_from_urdf(&xml, g).unwrap();
        let mut payload = two_link(g);
        payload.set_payload(Some((1, 0.5, Vector3::new(1.0, 0.0, 0.0))));
        assert_same_dynamics(&with_tip, &payload, &q, &qd, 1e-12);
        // and the payload really matters
        let plain = two_link(g);
        prop_assert!((mass(&with_tip, &q) - mass(&plain, &q)).abs().max() > 0.1);
    }
}

#[test]
fn two_link_file_limits_and_names() {
    let c = two_link(Vector3::zeros());
    assert_eq!(c.tau_limit(), &[15.0, 15.0]);
    let pi = std::f64::consts::PI;
    assert_eq!(c.q_limits(), (&[-pi, -pi][..], &[pi, pi][..]));
    let names: Vec<&str> = c.links().iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["link1", "link2"]);
    assert!(c.links().iter().all(|l| l.friction == Friction::default()));
    // the massless tool0 changes nothing; base_link's inertial is not a moving body
    assert_eq!(c.links()[1].inertial.mass, 1.0);
    assert_eq!(c.links()[1].inertial.com, Vector3::new(0.5, 0.0, 0.0));
}

#[test]
fn continuous_joint_is_unlimited_and_damping_is_viscous() {
    let xml = TWO_LINK
        .replacen(
            r#"<joint name="joint2" type="revolute">"#,
            r#"<joint name="joint2" type="continuous"><dynamics damping="0.7" friction="0.3"/>"#,
            1,
        )
        .replacen("effort=\"15\"", "effort=\"12.5\"", 1);
    let c = chain_from_urdf(&xml, Vector3::zeros()).unwrap();
    assert_eq!(c.tau_limit(), &[12.5, 15.0]);
    let (lo, hi) = c.q_limits();
    assert_eq!((lo[1], hi[1]), (f64::NEG_INFINITY, f64::INFINITY));
    assert_eq!(lo[0], -std::f64::consts::PI);
    let f = c.links()[1].friction;
    assert_eq!(
        f,
        Friction {
            viscous: 0.7,
            ..Friction::default()
        }
    );
    let mut tf = [0.0; 2];
    c.friction(&[0.0, 2.0], &mut tf);
    assert_eq!(tf, [0.0, 1.4]);
}

/// Axis (0, 0, −1) on both joints (the exact −z special case of R_align): the joint angles
/// are the SCARA's negated, M(q) = M_scara(−q), h(q, q̇) = −h_scara(−q, −q̇).
#[test]
fn negative_z_axes_flip_the_joint_signs() {
    let xml = TWO_LINK.replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 -1"/>"#);
    assert_eq!(xml.matches("0 0 -1").count(), 2);
    let g = Vector3::new(0.0, -G, 0.0);
    let c = chain_from_urdf(&xml, g).unwrap();
    assert_eq!(
        c.links()[0].rot,
        Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    );
    let s = scara(G);
    for (q, qd) in [
        ([0.3, -1.2], [0.5, 2.0]),
        ([2.0, 0.7], [-1.0, 0.3]),
        ([0.0, 0.0], [0.0, 0.0]),
    ] {
        let (nq, nqd) = ([-q[0], -q[1]], [-qd[0], -qd[1]]);
        let (m, ms) = (mass(&c, &q), mass(&s, &nq));
        assert!((&m - &ms).abs().max() < 1e-12, "M\n{m}\nvs\n{ms}");
        let (h, hs) = (bias(&c, &q, &qd), bias(&s, &nq, &nqd));
        assert!(
            (h[0] + hs[0]).abs() < 1e-12 && (h[1] + hs[1]).abs() < 1e-12,
            "{h:?} vs {hs:?}"
        );
    }
}

/// Link 1 as two half rods, the outer one a fixed child whose frame sits at the middle of
/// link 1 turned by 90° about z: the merged rigid body (parallel-axis theorem on both
/// halves, tensor rotated back) is the whole rod, and joint 2's origin (given in the
/// turned frame, turned back by its rpy) has the fixed transform folded into it.
#[test]
fn fixed_child_rigid_body_is_merged_with_parallel_axis() {
    let quarter = Vector3::new(0.25, 0.0, 0.0);
    let yaw = std::f64::consts::FRAC_PI_2;
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
    // the outer half in its own (turned) frame: centre at (0, −0.25, 0), tensor rotated
    let outer = rz.matrix().transpose() * rod(0.5, 0.5) * rz.matrix();
    let xml = robot(&[
        bare_link("base"),
        rev("j1", "base", "l1", Vector3::zeros()),
        link("l1", 0.5, quarter, "0 0 0", rod(0.5, 0.5)),
        fixed(
            "jh",
            "l1",
            "outer",
            Vector3::new(0.5, 0.0, 0.0),
            &format!("0 0 {yaw}"),
        ),
        link("outer", 0.5, rz.inverse() * quarter, "0 0 0", outer),
        joint(
            "j2",
            "revolute",
            "outer",
            "l2",
            rz.inverse() * Vector3::new(0.5, 0.0, 0.0),
            &format!("0 0 {}", -yaw),
            Vector3::z(),
            15.0,
        ),
        link(
            "l2",
            1.0,
            Vector3::new(0.5, 0.0, 0.0),
            "0 0 0",
            rod(1.0, 1.0),
        ),
    ]);
    let c = chain_from_urdf(&xml, Vector3::new(0.0, -G, 0.0)).unwrap();
    let l2 = &c.links()[1];
    assert!(
        (l2.trans - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-15,
        "{}",
        l2.trans
    );
    assert!(
        (l2.rot.matrix() - Matrix3::identity()).norm() < 1e-15,
        "{}",
        l2.rot
    );
    let b = c.links()[0].inertial;
    assert!((b.mass - 1.0).abs() < 1e-15);
    assert!(
        (b.com - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-15,
        "{}",
        b.com
    );
    let want = rod(1.0, 1.0);
    assert!(
        (b.inertia - want).norm() < 1e-15,
        "{}\nvs\n{want}",
        b.inertia
    );
    let s = scara(G);
    for q in [[0.3, -1.2], [2.0, 0.7], [-2.9, 3.1]] {
        assert_same_dynamics(&c, &s, &q, &[0.4, -0.9], 1e-12);
    }
}

/// Fixed subtrees hanging off link 1 (a camera with a marker fixed to it) are merged into
/// link 1 and do not count as a branch.
#[test]
fn fixed_side_subtree_merges_into_its_link() {
    let xml = two_link_with(&[
        fixed(
            "jc",
            "l1",
            "camera",
            Vector3::new(0.2, 0.1, 0.0),
            "0.3 -0.2 0.9",
        ),
        link("camera", 0.3, Vector3::zeros(), "0 0 0", Matrix3::zeros()),
        fixed(
            "jk",
            "camera",
            "marker",
            Vector3::new(0.0, 0.0, 0.1),
            "0 0 0",
        ),
        link("marker", 0.2, Vector3::zeros(), "0 0 0", Matrix3::zeros()),
    ]);
    let c = chain_from_urdf(&xml, Vector3::new(0.0, -G, 0.0)).unwrap();
    assert_eq!(c.dof(), 2);
    let cam = Vector3::new(0.2, 0.1, 0.0);
    let marker = cam + Rotation3::from_euler_angles(0.3, -0.2, 0.9) * Vector3::new(0.0, 0.0, 0.1);
    let plain = two_link(Vector3::new(0.0, -G, 0.0));
    let mut links = plain.links().to_vec();
    links[0].inertial = links[0]
        .inertial
        .with_point_mass(0.3, cam)
        .with_point_mass(0.2, marker);
    let (lo, hi) = plain.q_limits();
    let expected = SerialChain::new(
        links,
        Vector3::new(0.0, -G, 0.0),
        vec![15.0; 2],
        lo.to_vec(),
        hi.to_vec(),
    )
    .unwrap();
    for q in [[0.3, -1.2], [2.0, 0.7], [-2.5, 3.0]] {
        assert_same_dynamics(&c, &expected, &q, &[0.4, -0.9], 1e-12);
    }
}

#[test]
fn prismatic_joint_along_x_axis() {
    // a slider along base x (axis x, so R_align turns e_z onto x) carrying a 2 kg block:
    // M = 2 and, with gravity along −x, the holding force is 2 g
    let xml = robot(&[
        bare_link("base"),
        joint(
            "slide",
            "prismatic",
            "base",
            "cart",
            Vector3::zeros(),
            "0 0 0",
            Vector3::x(),
            50.0,
        ),
        link(
            "cart",
            2.0,
            Vector3::new(0.1, 0.2, 0.0),
            "0 0 0",
            Matrix3::identity() * 0.01,
        ),
    ]);
    let c = chain_from_urdf(&xml, Vector3::new(-G, 0.0, 0.0)).unwrap();
    assert_eq!(c.links()[0].kind, JointKind::Prismatic);
    let mut m = DMatrix::zeros(1, 1);
    c.mass_matrix(&[0.3], &mut m);
    assert!((m[(0, 0)] - 2.0).abs() < 1e-12);
    let mut h = [0.0];
    c.bias(&[0.3], &[1.0], &mut h);
    assert!((h[0] - 2.0 * G).abs() < 1e-12, "{h:?}");
}

// --- errors ------------------------------------------------------------------------------

fn err(xml: &str) -> UrdfError {
    chain_from_urdf(xml, Vector3::zeros()).unwrap_err()
}

#[test]
fn branching_tree_is_rejected_naming_the_link() {
    let xml = two_link_with(&[
        rev("j3", "l1", "l3", Vector3::x()),
        link("l3", 1.0, Vector3::zeros(), "0 0 0", rod(1.0, 1.0)),
    ]);
    assert_eq!(
        err(&xml),
        UrdfError::Branch {
            link: "l1".into(),
            children: vec!["l2".into(), "l3".into()]
        }
    );
    // a branch whose movable joint sits below a fixed joint counts too
    let xml = two_link_with(&[
        fixed("jf", "l1", "f", Vector3::x(), "0 0 0"),
        bare_link("f"),
        rev("j3", "f", "l3", Vector3::x()),
        bare_link("l3"),
    ]);
    assert!(matches!(err(&xml), UrdfError::Branch { link, .. } if link == "l1"));
}

#[test]
fn floating_joint_is_unsupported_naming_the_joint() {
    let xml = robot(&[
        bare_link("world"),
        joint(
            "float",
            "floating",
            "world",
            "base",
            Vector3::zeros(),
            "0 0 0",
            Vector3::z(),
            1.0,
        ),
        bare_link("base"),
        rev("j1", "base", "l1", Vector3::zeros()),
        link("l1", 1.0, Vector3::zeros(), "0 0 0", rod(1.0, 1.0)),
    ]);
    assert_eq!(
        err(&xml),
        UrdfError::Unsupported {
            joint: "float".into(),
            kind: "floating".into()
        }
    );
    let planar = xml.replace("floating", "planar");
    assert!(
        matches!(err(&planar), UrdfError::Unsupported { joint, kind } if joint == "float" && kind == "planar")
    );
}

#[test]
fn link_with_two_parents_is_a_closed_loop() {
    let xml = two_link_with(&[rev("j3", "base", "l2", Vector3::x())]);
    assert_eq!(err(&xml), UrdfError::ClosedLoop { link: "l2".into() });
    // a cycle detached from the root is one too
    let xml = two_link_with(&[
        bare_link("a"),
        bare_link("b"),
        rev("ja", "a", "b", Vector3::x()),
        rev("jb", "b", "a", Vector3::x()),
    ]);
    assert!(matches!(err(&xml), UrdfError::ClosedLoop { link } if link == "a" || link == "b"));
}

#[test]
fn garbage_is_a_parse_error() {
    assert!(matches!(
        err("<robot name=\"x\"><link name="),
        UrdfError::Parse(_)
    ));
    assert!(matches!(err("not xml at all"), UrdfError::Parse(_)));
    assert!(matches!(err(""), UrdfError::Parse(_)));
}

#[test]
fn zero_effort_is_an_error_naming_the_joint() {
    let xml = TWO_LINK
        .replacen("effort=\"15\"", "effort=\"0\"", 2)
        .replacen("effort=\"0\"", "effort=\"15\"", 1);
    match err(&xml) {
        UrdfError::Chain(ChainError::Limits { field, message }) => {
            assert_eq!(field, "tau_max");
            assert!(message.contains("joint2"), "{message}");
            assert!(!message.contains("joint1"), "{message}");
        }
        e => panic!("{e:?}"),
    }
    // an omitted <limit> defaults to effort 0 too
    let xml = robot(&[
        bare_link("base"),
        r#"<joint name="spin" type="continuous"><parent link="base"/><child link="l1"/></joint>"#
            .into(),
        bare_link("l1"),
    ]);
    assert!(
        matches!(err(&xml), UrdfError::Chain(ChainError::Limits { message, .. }) if message.contains("spin"))
    );
}

#[test]
fn structural_errors_name_what_is_wrong() {
    assert_eq!(err(&robot(&[bare_link("only")])), UrdfError::NoJoints);
    let fixed_only = robot(&[
        bare_link("a"),
        fixed("f", "a", "b", Vector3::x(), "0 0 0"),
        bare_link("b"),
    ]);
    assert_eq!(err(&fixed_only), UrdfError::NoJoints);
    assert_eq!(err(&robot(&[])), UrdfError::NoRoot);
    assert_eq!(
        err(&two_link_with(&[bare_link("stray")])),
        UrdfError::SeveralRoots {
            roots: vec!["base".into(), "stray".into()]
        }
    );
    assert_eq!(
        err(&two_link_with(&[rev("j3", "l2", "ghost", Vector3::x())])),
        UrdfError::UnknownLink {
            joint: "j3".into(),
            link: "ghost".into()
        }
    );
    let zero_axis = TWO_LINK.replacen(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#, 1);
    assert!(matches!(err(&zero_axis), UrdfError::BadJoint { joint, .. } if joint == "joint1"));
    let neg_mass = TWO_LINK.replacen(r#"<mass value="1"/>"#, r#"<mass value="-1"/>"#, 1);
    assert!(matches!(err(&neg_mass), UrdfError::BadInertial { link, .. } if link == "link1"));
    let not_psd = TWO_LINK.replacen(r#"izz="0.08333333333333333""#, r#"izz="-0.5""#, 1);
    assert!(matches!(err(&not_psd), UrdfError::BadInertial { link, .. } if link == "link1"));
    let inverted = TWO_LINK.replacen(r#"lower="-3.141592653589793""#, r#"lower="4""#, 1);
    assert!(
        matches!(err(&inverted), UrdfError::Chain(ChainError::Limits { message, .. }) if message.contains("joint1"))
    );
    let nan = TWO_LINK.replacen(r#"upper="3.141592653589793""#, r#"upper="NaN""#, 1);
    assert!(
        matches!(err(&nan), UrdfError::Chain(ChainError::Limits { message, .. }) if message.contains("joint1"))
    );
}

#[test]
fn align_maps_z_onto_the_axis() {
    for a in [
        Vector3::z(),
        -Vector3::z(),
        Vector3::x(),
        -Vector3::y(),
        Vector3::new(1.0, -2.0, 3.0).normalize(),
        Vector3::new(1e-9, 0.0, -1.0).normalize(),
        Vector3::new(0.3, 0.4, -0.5).normalize(),
    ] {
        let r = align_z_to(&a);
        assert!((r * Vector3::z() - a).norm() < 1e-15, "{a}");
        assert!((r.matrix() * r.matrix().transpose() - Matrix3::identity()).norm() < 1e-15);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-15);
    }
    assert_eq!(align_z_to(&Vector3::z()), Rotation3::identity());
}
