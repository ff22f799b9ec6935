//! Issue 16, item 5: the spawned nodes' output in `OUT/logs/<node>.log`, or on the
//! coordinator's stderr prefixed with the node's name, and a crashed node's log named.

use crate::harness::*;

/// With `--out`, each spawned node's output is in `OUT/logs/<node>.log`, not in the
/// coordinator's; without, its lines reach the coordinator's stderr prefixed `[<node>] `.
#[test]
fn spawned_nodes_log_to_their_own_files_or_with_their_name() {
    let dir = TempDir::new("node-logs");
    let m = mixed_manifest("nlog", 1, 0, 0.2, "lockstep");
    let (mut run, out) = run_spawning(&dir, &m, &["--no-plots"]);
    assert!(run.wait_ok(START_TIMEOUT).success(), "{}", run.stderr());
    let log = |node: &str| {
        let p = out.join("logs").join(format!("{node}.log"));
        std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    let (plant, ctl) = (log("plant-sim"), log("controller"));
    assert!(
        plant.contains("plant_sim::node") && !plant.contains("controller::node"),
        "{plant}"
    );
    assert!(
        ctl.contains("controller::node") && !ctl.contains("plant_sim::node"),
        "{ctl}"
    );
    assert!(!plant.contains('\x1b'), "no colour codes in a log file");
    let names: Vec<String> = std::fs::read_dir(out.join("logs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(names.len(), 2, "one log per node: {names:?}");
    let err = run.stderr();
    assert!(
        !err.contains("plant_sim::") && !err.contains("controller::node"),
        "{err}"
    );

    let path = dir.write(
        "nlog2.toml",
        &mixed_manifest("nlog2", 1, 0, 0.2, "lockstep"),
    );
    let bin_dir = bin("plant-sim").parent().unwrap().display().to_string();
    let args = vec![
        "run".into(),
        path.display().to_string(),
        "--no-plots".into(),
        "--bin-dir".into(),
        bin_dir,
    ];
    let mut run = Proc::start(dir.path(), "no-out", "coordinator", &args);
    assert!(run.wait_ok(START_TIMEOUT).success(), "{}", run.stderr());
    let err = run.stderr();
    for (node, target) in [
        ("plant-sim", "plant_sim::node"),
        ("controller", "controller::node"),
    ] {
        let prefix = format!("[{node}] ");
        let lines: Vec<&str> = err.lines().filter(|l| l.contains(target)).collect();
        assert!(
            !lines.is_empty(),
            "{node}'s lines reach the coordinator: {err}"
        );
        assert!(
            lines.iter().all(|l| l.starts_with(&prefix)),
            "{node}: {lines:?}"
        );
    }
}

/// A spawned node that dies: the run fails, and its stderr names the node's exit status,
/// its log file and the log's last lines.
#[test]
fn a_crashed_nodes_log_is_named_when_the_run_fails() {
    use std::os::unix::fs::PermissionsExt;
    let dir = TempDir::new("node-crash");
    let fake = dir.path().join("bin");
    std::fs::create_dir_all(&fake).unwrap();
    let script = fake.join("plant-sim");
    std::fs::write(
        &script,
        "#!/bin/sh\necho \"plant-sim: cannot start: boom\" >&2\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let m = mixed_manifest("ncrash", 1, 0, 0.2, "lockstep").replacen(
        "mode = \"lockstep\"\n",
        "mode = \"lockstep\"\ncontroller = \"in-plant\"\n",
        1,
    );
    let path = dir.write("fleet.toml", &m);
    let out = dir.path().join("out");
    let args: Vec<String> = [
        "run",
        &path.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--bin-dir",
        &fake.display().to_string(),
        "--alive-timeout",
        "3",
        "--no-plots",
    ]
    .map(str::to_string)
    .to_vec();
    let mut run = Proc::start(dir.path(), "coordinator", "coordinator", &args);
    let status = run.wait_ok(START_TIMEOUT);
    let err = run.stderr();
    assert!(!status.success(), "{err}");
    let log = out.join("logs").join("plant-sim.log");
    let want = format!(
        "node plant-sim exited with exit status: 3; its log: {}",
        log.display()
    );
    assert!(err.contains(&want), "{err}");
    assert!(
        err.contains("  plant-sim: cannot start: boom"),
        "the log's last lines: {err}"
    );
    let text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(text, "plant-sim: cannot start: boom\n");
}
