//! The `plant-sim` binary's command line (building this test also builds the binary for the
//! workspace's cross-process tests).

use std::process::Command;

fn plant_sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_plant-sim"))
}

#[test]
fn help_lists_the_zenoh_common_flags() {
    let out = plant_sim().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--config",
        "--mode",
        "--connect",
        "--listen",
        "--no-multicast-scouting",
        "--cfg",
        "--fleet",
        "--robots",
    ] {
        assert!(text.contains(flag), "missing {flag} in:\n{text}");
    }
}

#[test]
fn bad_fleet_name_is_refused_by_name() {
    let out = plant_sim()
        .args(["--fleet", "a/b", "--no-multicast-scouting"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--fleet") && err.contains("a/b"), "{err}");
}

#[test]
fn without_a_coordinator_it_gives_up_naming_the_fleet() {
    let port = node_runtime::ports::free_local_port().unwrap();
    let out = plant_sim()
        .args([
            "--fleet",
            "nobody-here",
            "--config-timeout",
            "1",
            "--no-multicast-scouting",
            "-l",
            &format!("tcp/127.0.0.1:{port}"),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no config from the coordinator") && err.contains("nobody-here"),
        "{err}"
    );
}
