//! Issue 5: arms from URDF, the dynamic omnidirectional robot, and the plant's joint-range
//! events through real processes and a real recording.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use coordinator::fleet::Fleet;
use coordinator::sim::simulate_config;

use crate::harness::*;

fn deploy(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy")
        .join(rel)
}

/// The URDF two-link arm under the paper's law follows exactly the trajectory of the
/// closed-form SCARA (`kind = "scara2"`) on the same manifest, and stays in its funnels.
#[test]
fn urdf_arm_tracks_exactly_like_the_scara_closed_form() {
    let path = deploy("fleets/urdf-two-link.toml");
    let urdf = Fleet::load_file(&path).expect("the URDF fleet loads");
    let text = std::fs::read_to_string(&path).unwrap();
    let closed_form = text
        .replace("kind = \"urdf\"", "kind = \"scara2\"")
        .lines()
        .filter(|l| !l.starts_with("urdf = "))
        .collect::<Vec<_>>()
        .join("\n");
    let scara = Fleet::load_str("scara.toml", &closed_form).expect("the scara variant loads");
    assert_eq!(urdf.robots[0].dof(), 2);
    assert!(
        !matches!(urdf.robots[0].plant, protocol::PlantParams::Scara2(_)),
        "the URDF fleet really simulates the URDF chain"
    );
    let a = simulate_config(&urdf.robots[0]).unwrap();
    let b = simulate_config(&scara.robots[0]).unwrap();
    assert_eq!(a.rows.len(), b.rows.len());
    let mut worst = 0.0f64;
    for (ra, rb) in a.rows.iter().zip(&b.rows) {
        for i in 0..2 {
            worst = worst
                .max((ra.x[i] - rb.x[i]).abs())
                .max((ra.u[i] - rb.u[i]).abs());
        }
    }
    assert!(worst < 1e-9, "URDF vs closed form differ by {worst}");
    assert!(a.worst_ex_ratio() < 1.0 && a.worst_ev_ratio() < 1.0);
    assert!(a.worst_u_ratio() <= 1.0);
}

/// The paper's two-stage law on the dynamic omni robot (force/torque input in the body
/// frame): inside both funnels, and the rotated body command never needs the actuator clamp.
#[test]
fn dynamic_omni_two_stage_keeps_funnels_and_body_limits() {
    let fleet = Fleet::load_file(&deploy("fleets/omni-dynamic-nominal.toml")).unwrap();
    let cfg = &fleet.robots[0];
    let protocol::PlantParams::OmniDynamic(p) = &cfg.plant else {
        panic!("omni-dynamic plant")
    };
    let tr = simulate_config(cfg).unwrap();
    assert!(tr.worst_ex_ratio() < 1.0, "e_x: {}", tr.worst_ex_ratio());
    assert!(tr.worst_ev_ratio() < 1.0, "e_v: {}", tr.worst_ev_ratio());
    let mut rotated = false;
    for r in &tr.rows {
        for i in 0..3 {
            assert!(
                r.u[i].abs() <= p.u_max[i],
                "body command {:?} at t = {}",
                r.u,
                r.t
            );
            assert_eq!(r.u[i], r.u_applied[i], "no clamp at t = {}", r.t);
        }
        // the command is in the body frame: it differs from the world-axis τ once θ ≠ 0
        rotated |= r.x[2].abs() > 0.5;
    }
    assert!(
        rotated,
        "the run turns the robot, so the rotation is exercised"
    );
}

/// A URDF arm with a narrow range on joint 0, driven through it: the plant publishes a
/// joint-range event each time the joint leaves (and comes back), the recording holds them
/// and the summary counts them; the joint is not clipped.
#[test]
fn plant_reports_joint_range_exits_as_events() {
    let dir = TempDir::new("range");
    let urdf = std::fs::read_to_string(deploy("robots/two-link.urdf"))
        .unwrap()
        .replacen(
            "lower=\"-3.141592653589793\" upper=\"3.141592653589793\"",
            "lower=\"-0.3\" upper=\"0.3\"",
            1,
        );
    dir.write("arm.urdf", &urdf);
    let manifest = "[run]\nname = \"range1\"\nduration = 2.0\ndt = 0.001\nmode = \"lockstep\"\n\n\
        [references.joints]\ntype = \"joint-sinusoid\"\noffset = [0.0, 1.2]\namplitude = [0.6, 0.4]\nomega = [2.0, 0.7]\n\n\
        [[robots]]\nid = \"arm\"\nkind = \"urdf\"\nurdf = { path = \"arm.urdf\" }\nreference = \"joints\"\n\
        funnel_x = { p = 0.2, q = 0.02, mu = 0.1 }\nfunnel_v = { p = 2.0, q = 0.02, mu = 0.1 }\n\
        v_bar = 6.0\ntau_bar = 10.0\nbounds = { m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }\n";
    let (mut coord, out) = run_spawning(&dir, manifest, &[]);
    assert!(coord.wait_ok(START_TIMEOUT).success(), "{}", coord.stderr());
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut range_events = Vec::new();
    let mut q0: BTreeMap<u64, (f64, f64)> = BTreeMap::new(); // seq → (t, q0)
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.message_encoding != "json" {
            continue; // the 3D view's protobuf channels
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        if m.channel.topic == "ppc/range1/events" && v["kind"] == "joint-range" {
            range_events.push(v);
        } else if m.channel.topic == "ppc/range1/robot/arm/state" {
            let (t, q) = (v["t"].as_f64().unwrap(), v["x"][0].as_f64().unwrap());
            q0.insert(v["seq"].as_u64().unwrap(), (t, q));
        }
    }
    let max_q0 = q0.values().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    assert!(max_q0 > 0.5, "not clipped: joint 0 reached {max_q0}");
    // the edges of |q0| > 0.3 in the recorded states (0.6 sin 2t: out ≈ 0.3 s, back ≈ 1.3 s,
    // out below ≈ 1.9 s)
    let mut edges = Vec::new();
    let mut outside = false;
    for (t, q) in q0.values() {
        if (q.abs() > 0.3) != outside {
            outside = !outside;
            edges.push(*t);
        }
    }
    assert_eq!(edges.len(), 3, "edges {edges:?}");
    let opened: Vec<_> = range_events
        .iter()
        .filter(|e| e["t_end"].is_null())
        .collect();
    let closed: Vec<_> = range_events
        .iter()
        .filter(|e| !e["t_end"].is_null())
        .collect();
    assert_eq!(opened.len(), 2, "{range_events:#?}");
    assert_eq!(closed.len(), 1, "{range_events:#?}");
    for e in &range_events {
        assert_eq!(e["robot"], "arm");
        assert_eq!(e["axis"], 0);
    }
    let t = |e: &serde_json::Value, k: &str| e[k].as_f64().unwrap();
    assert!(
        (t(opened[0], "t_start") - edges[0]).abs() < 1e-9,
        "{:?} vs {edges:?}",
        opened[0]
    );
    assert!(t(opened[0], "value") > 0.3);
    assert!((t(closed[0], "t_start") - edges[0]).abs() < 1e-9);
    assert!(
        (t(closed[0], "t_end") - edges[1]).abs() < 1e-9,
        "{:?}",
        closed[0]
    );
    assert!(
        (t(opened[1], "t_start") - edges[2]).abs() < 1e-9,
        "{:?}",
        opened[1]
    );
    assert!(t(opened[1], "value") < -0.3);
    let counts: BTreeMap<String, u64> = run_summary(&out).robots[0].events.clone();
    assert_eq!(counts.get("joint-range"), Some(&2), "{counts:?}");
}

/// `coordinator check` flags a v̄ above a joint's velocity limit and a τ̄ above its torque
/// limit, per robot and axis, naming the joint and the limit: the shipped Panda manifest's
/// v̄ = 6 rad/s (the paper's) is above every FER joint velocity limit; a τ̄ above joint 7's
/// 12 N·m makes the robot infeasible (exit 3); with the FR3's limits joint 5 allows 5.26 rad/s.
#[test]
fn check_flags_v_bar_and_tau_bar_above_the_joint_limits() {
    let dir = TempDir::new("joint-limits");
    let run_check = |name: &str, path: &std::path::Path| {
        let mut c = Proc::start(
            dir.path(),
            name,
            "coordinator",
            &["check".into(), path.display().to_string()],
        );
        let code = c.wait_ok(Duration::from_secs(60)).code();
        (code, c.stdout())
    };
    let shipped = deploy("fleets/panda-nominal.toml");
    let (_, out) = run_check("check-shipped", &shipped);
    for (axis, limit) in [(0, "2.175"), (3, "2.175"), (4, "2.61"), (6, "2.61")] {
        let line = format!(
            "panda-1 axis {axis} (joint {}): v_bar = 6 rad/s is above its velocity limit {limit} rad/s",
            axis + 1
        );
        assert!(out.contains(&line), "{line:?} missing in:\n{out}");
    }
    let text = std::fs::read_to_string(&shipped).unwrap();
    let over = text.replace(
        "tau_bar = 8.0",
        "tau_bar = [8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 12.5]",
    );
    assert_ne!(over, text);
    let (code, out) = run_check("check-tau", &dir.write("tau.toml", &over));
    assert_eq!(code, Some(3), "{out}");
    assert!(
        out.contains(
            "panda-1 axis 6 (joint 7): tau_bar = 12.5 N·m is above its torque limit 12 N·m"
        ),
        "{out}"
    );
    assert!(text.contains("panda = { armature = 0.1 }"));
    let fr3 = text
        .replace("v_bar = 6.0", "v_bar = [2.0, 2.0, 2.0, 2.0, 5.0, 4.0, 5.0]")
        .replace(
            "panda = { armature = 0.1 }",
            "panda = { armature = 0.1, arm = \"fr3-limits-on-fer-dynamics\" }",
        );
    let (_, out) = run_check("check-fr3", &dir.write("fr3.toml", &fr3));
    assert!(
        !out.contains("JOINT LIMIT"),
        "within the FR3's limits:\n{out}"
    );
    let (_, out) = run_check(
        "check-fer",
        &dir.write(
            "fer.toml",
            &fr3.replace("fr3-limits-on-fer-dynamics", "fer"),
        ),
    );
    assert!(
        out.contains(
            "panda-1 axis 4 (joint 5): v_bar = 5 rad/s is above its velocity limit 2.61 rad/s"
        ),
        "{out}"
    );
}

/// `panda.armature` (and `urdf.armature`) is checked while the manifest is validated: a
/// wrong length or a negative value is refused, naming the robot and the field.
#[test]
fn armature_is_validated_naming_the_robot_and_field() {
    let shipped = std::fs::read_to_string(deploy("fleets/panda-nominal.toml")).unwrap();
    // the shipped robot's own `panda = { … }` line, taken out so each case sets its own
    let text: String = shipped
        .lines()
        .filter(|l| !l.starts_with("panda = "))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(
        text.len() < shipped.len(),
        "the shipped manifest has a panda line"
    );
    let with = |armature: &str| format!("{text}panda = {{ armature = {armature} }}\n");
    let ok = Fleet::load_str("a.toml", &with("0.1")).expect("a scalar armature loads");
    assert!(
        matches!(&ok.robots[0].plant, protocol::PlantParams::Panda(p) if p.armature == protocol::manifest::PerAxis::Scalar(0.1))
    );
    Fleet::load_str("a.toml", &with("[0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]"))
        .expect("one value per joint loads");
    let e = Fleet::load_str("a.toml", &with("[0.1, 0.1, 0.1]")).unwrap_err();
    assert_eq!(
        e.issues[0].path, "robots[0] (panda-1).panda.armature",
        "{e}"
    );
    assert!(e.to_string().contains("the Panda has 7 joints"), "{e}");
    let e = Fleet::load_str("a.toml", &with("[0.1, 0.1, -0.1, 0.1, 0.1, 0.1, 0.1]")).unwrap_err();
    assert_eq!(
        e.issues[0].path, "robots[0] (panda-1).panda.armature[2]",
        "{e}"
    );
    let urdf = std::fs::read_to_string(deploy("fleets/urdf-two-link.toml"))
        .unwrap()
        .replace("urdf = { ", "urdf = { armature = [0.1, 0.1, 0.1], ");
    let base = deploy("fleets");
    let e = Fleet::load_str_in("u.toml", &urdf, Some(&base)).unwrap_err();
    assert_eq!(
        e.issues[0].path, "robots[0] (two-link).urdf.armature",
        "{e}"
    );
}
