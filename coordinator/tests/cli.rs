//! The `coordinator` binary's command line (building this test also builds the binaries for
//! the workspace's cross-process tests).

use std::process::Command;

fn coordinator() -> Command {
    Command::new(env!("CARGO_BIN_EXE_coordinator"))
}

#[test]
fn check_of_the_embedded_demo_is_feasible_and_json_is_complete() {
    let out = coordinator().args(["check", "--json"]).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["valid"], true);
    assert_eq!(j["feasible"], true);
    let robots = j["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 5);
    let axis = &robots[0]["report"]["axes"][0];
    for field in [
        "stage1",
        "stage2",
        "d_bar_max",
        "tau_bar_min",
        "v_bar_min",
        "v_r_max",
        "a_r",
        "a_r_rigorous",
    ] {
        assert!(!axis[field].is_null(), "{field} missing in {axis}");
    }
}

#[test]
fn check_exits_3_on_an_infeasible_manifest() {
    let dir = std::env::temp_dir().join(format!("ppc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // v̄ = 2.5 < μ_x(p_x − q_x) + v̄_r + p_v = 0.018 + 0.19 + 2 on the first robot
    let text =
        include_str!("../../deploy/fleets/demo.toml").replacen("v_bar = 6.0", "v_bar = 2.1", 1);
    let path = dir.join("infeasible.toml");
    std::fs::write(&path, text).unwrap();
    let out = coordinator().arg("check").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(3));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("INFEASIBLE") && text.contains("scara-1"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn deploy(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/fleets")
        .join(rel)
}

/// The paper's declared SCARA bounds (m̲ = 1.5, m̲_i = 1.6, V_M = 5) are more optimistic
/// than the paper's own model allows: flagged, exit 4, and the model's m̲ ≤ 0 on axis 0 is
/// named. The dynamic omni robot's declared bounds are its model's: exit 0.
#[test]
fn estimate_bounds_flags_optimistic_declarations() {
    let out = coordinator()
        .args(["check", "--estimate-bounds", "--samples", "2000", "--json"])
        .arg(deploy("scara-nominal.toml"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let est = &j["estimated_bounds"];
    assert_eq!(est["optimistic"], true);
    let r = &est["robots"][0];
    let flags: Vec<&str> = r["optimistic"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in ["m_lower[0]", "m_i[0]", "m_i[1]", "v_m[0]", "v_m[1]"] {
        assert!(flags.contains(&f), "{f} not flagged: {flags:?}");
    }
    assert!(
        !flags.contains(&"m_lower[1]"),
        "axis 1's m̲ = 1.5 holds: {flags:?}"
    );
    assert!(r["estimated"]["m_lower"][0].as_f64().unwrap() < 0.0);
    assert!(r["no_report"].as_str().unwrap().contains("Assumption 3"));

    let out = coordinator()
        .args(["check", "--estimate-bounds", "--samples", "2000"])
        .arg(deploy("omni-dynamic-nominal.toml"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("feasible under the estimated bounds"),
        "{text}"
    );
    assert!(text.contains("declared bounds are consistent"), "{text}");
}

fn multihost() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/fleets/multihost.toml")
}

/// `coordinator plan deploy/fleets/multihost.toml ARGS`, which must succeed: its stdout.
fn plan_multihost<S: AsRef<std::ffi::OsStr>>(args: impl IntoIterator<Item = S>) -> String {
    let out = coordinator()
        .arg("plan")
        .arg(multihost())
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn plan_prints_each_hosts_router_nodes_and_coordinator() {
    let text = plan_multihost(["--host", "mobile", "--one-shot"]);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "router and plant-sim: {text}");
    assert!(lines[0].starts_with("zenoh-router ") && lines[0].contains("-e tcp/10.77.0.1:7447"));
    assert!(
        lines[1].starts_with("plant-sim --fleet multihost --robots omni-1,omni-2 --exit-on-stop"),
        "{}",
        lines[1]
    );
    // the control host runs the omni robots' controller and the coordinator, no plant
    let text = plan_multihost(["--host", "control", "--tls-dir", "/etc/ppc/security"]);
    assert!(text.contains("controller --fleet multihost --robots omni-1,omni-2 -c /etc/ppc/security/controller.json5 -e quic/localhost:7447"), "{text}");
    assert!(text.contains("coordinator run"), "{text}");
    assert!(!text.contains("plant-sim"), "{text}");
    assert!(
        text.contains("zenoh-router -c /etc/ppc/security/router.json5 -l quic/0.0.0.0:7447\n"),
        "{text}"
    );
}

/// `--acl-out`: the generated router config and one client config per node, the plan's
/// nodes on their own configs and node ids, and the make-certs.sh command.
#[test]
fn plan_acl_out_writes_per_node_configs_and_names_their_certificates() {
    let dir = std::env::temp_dir().join(format!("ppc-plan-acl-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = coordinator()
        .arg("plan")
        .arg(multihost())
        .args([
            "--host",
            "control",
            "--tls-dir",
            "/etc/ppc/security",
            "--acl-out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let (text, err) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{err}");
    assert!(text.contains("controller --fleet multihost --robots omni-1,omni-2 --node-id controller-control -c /etc/ppc/security/controller.control.multihost.json5"), "{text}");
    assert!(
        text.contains("-c /etc/ppc/security/coordinator.multihost.json5"),
        "{text}"
    );
    assert!(err.contains("make-certs.sh /etc/ppc/certs coordinator.multihost plant.arms.multihost controller.arms.multihost controller.control.multihost plant.mobile.multihost"), "{err}");
    let router = std::fs::read_to_string(dir.join("router.json5")).unwrap();
    assert!(
        router.contains("\"ppc/multihost/robot/omni-1/cmd\""),
        "{router}"
    );
    let client = std::fs::read_to_string(dir.join("plant.mobile.multihost.json5")).unwrap();
    assert!(
        client.contains("/etc/ppc/certs/plant.mobile.multihost.pem"),
        "{client}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    // without --tls-dir the nodes would not use them: refused
    let out = coordinator()
        .arg("plan")
        .arg(multihost())
        .arg("--acl-out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn plan_writes_systemd_instances_and_names_a_missing_host() {
    let dir = std::env::temp_dir().join(format!("ppc-plan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    plan_multihost(["--systemd".as_ref(), dir.as_os_str()]);
    let env = std::fs::read_to_string(dir.join("arms/ppc-plant-sim-multihost-arms.env")).unwrap();
    assert!(
        env.contains("PPC_ARGS=\"--fleet multihost --robots scara-1,scara-2,scara-3"),
        "{env}"
    );
    let enable = std::fs::read_to_string(dir.join("arms/enable.sh")).unwrap();
    assert!(enable.contains("systemctl enable --now ppc-controller@multihost-arms.service"));
    assert!(enable.contains("ppc-zenoh-router@multihost-arms.service"));
    let _ = std::fs::remove_dir_all(&dir);

    let out = coordinator()
        .arg("plan")
        .arg(multihost())
        .args(["--host", "nowhere"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nowhere") && err.contains("arms, control, mobile"),
        "{err}"
    );
}

#[test]
fn a_robot_on_an_unknown_host_is_an_invalid_manifest_naming_it() {
    let text = std::fs::read_to_string(multihost()).unwrap().replacen(
        "plant_host = \"mobile\"",
        "plant_host = \"moble\"",
        1,
    );
    let p = std::env::temp_dir().join(format!("ppc-plan-bad-{}.toml", std::process::id()));
    std::fs::write(&p, text).unwrap();
    let out = coordinator().arg("check").arg(&p).output().unwrap();
    let _ = std::fs::remove_file(&p);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("plant_host") && err.contains("moble"), "{err}");
}
