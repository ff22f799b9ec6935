//! Issue 31, item 5: the control period as a design parameter. `check` prints each robot's
//! rate window (dt_max from the sampled loop; dt_min once `--preflight` has probed this
//! machine), `run` prints it at start and warns about a period outside it, and `run --strict`
//! refuses such a period before anything starts.

use std::time::Duration;

use crate::harness::{bin, mixed_manifest, run_spawning, Proc, TempDir};

const DURATION: f64 = 0.4;

/// `coordinator check MANIFEST --json EXTRA…`: exit code and document.
fn check_json(dir: &TempDir, manifest: &str, extra: &[&str]) -> (Option<i32>, serde_json::Value) {
    let path = dir.write("check.toml", manifest);
    let mut args = vec![
        "check".to_string(),
        path.display().to_string(),
        "--json".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut p = Proc::start(dir.path(), "check", "coordinator", &args);
    let code = p.wait_ok(Duration::from_secs(120)).code();
    let j = serde_json::from_str(&p.stdout())
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", p.stderr()));
    (code, j)
}

/// The smallest dt_max of the fleet (s), from `check`'s rate window, and the robot that has it.
fn tightest(j: &serde_json::Value) -> (String, f64) {
    j["rate_window"]["robots"]
        .as_array()
        .expect("rate_window.robots")
        .iter()
        .filter_map(|w| Some((w["robot"].as_str()?.to_string(), w["dt_max"].as_f64()?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("some robot has a dt_max")
}

#[test]
fn check_puts_each_robot_in_a_window_and_a_period_past_dt_max_outside_it() {
    let dir = TempDir::new("rate-check");
    let m = mixed_manifest("rate-check", 2, 1, DURATION, "lockstep");
    let (_, j) = check_json(&dir, &m, &[]);
    let w = &j["rate_window"];
    assert_eq!(w["robots"].as_array().map(Vec::len), Some(3), "{w}");
    assert!(
        w["fit"]
            .as_array()
            .expect("fit")
            .iter()
            .all(|f| f == "inside"),
        "the manifest's 1 ms is inside every window: {w}"
    );
    assert!(w["robots"][0]["dt_min"].is_null(), "not probed: {w}");
    // the sampled table's own figure: the window's dt_max is the smallest over stages and axes
    let (robot, dt_max) = tightest(&j);
    let axes = j["sampled"]["robots"]
        .as_array()
        .expect("sampled robots")
        .iter()
        .find(|r| r["robot"] == robot.as_str())
        .expect("robot in the sampled report")["report"]["axes"]
        .as_array()
        .expect("axes")
        .iter()
        .filter_map(|a| a["dt_max"].as_f64())
        .fold(f64::INFINITY, f64::min);
    assert_eq!(axes, dt_max, "{robot}");

    let long = format!("{}", dt_max * 1.5);
    let (_, j) = check_json(&dir, &m, &["--dt", &long]);
    let fits = j["rate_window"]["fit"].as_array().expect("fit").clone();
    let robots = j["rate_window"]["robots"]
        .as_array()
        .expect("robots")
        .clone();
    let i = robots.iter().position(|r| r["robot"] == robot.as_str());
    assert_eq!(fits[i.expect("robot")], "too-long", "{}", j["rate_window"]);
}

#[test]
fn check_preflight_probes_the_machine_and_bounds_the_window_from_below() {
    let dir = TempDir::new("rate-preflight");
    // arm-0's law in its plant, omni-0's in a controller process: one probe each
    let m = mixed_manifest("rate-preflight", 1, 1, DURATION, "realtime").replace(
        "id = \"arm-0\"\n",
        "id = \"arm-0\"\ncontroller = \"in-plant\"\n",
    );
    let bin_dir = bin("zenoh-pingpong")
        .parent()
        .unwrap()
        .display()
        .to_string();
    let (_, j) = check_json(&dir, &m, &["--preflight", "--bin-dir", &bin_dir]);
    let w = &j["rate_window"];
    let probes = w["preflight"].as_array().expect("preflight");
    assert!(
        probes[0]["p50_us"].as_f64().is_some_and(|v| v >= 0.0),
        "tick probe: {w}"
    );
    assert!(
        probes[1]["p50_us"].as_f64().is_some_and(|v| v > 0.0),
        "zenoh probe: {w}"
    );
    let robots = w["robots"].as_array().expect("robots");
    let place = |id: &str| robots.iter().find(|r| r["robot"] == id).expect(id).clone();
    let (arm, omni) = (place("arm-0"), place("omni-0"));
    assert_eq!(arm["place"], "in-plant", "{w}");
    assert_eq!(omni["place"], "controller-process", "{w}");
    // each robot's lower end is its own probe's period that holds
    assert_eq!(arm["dt_min"], probes[0]["period_that_holds_s"], "{w}");
    assert_eq!(omni["dt_min"], probes[1]["period_that_holds_s"], "{w}");
}

#[test]
fn run_warns_about_a_period_outside_a_window_and_strict_refuses_it() {
    let dir = TempDir::new("rate-run");
    let m = mixed_manifest("rate-run", 1, 1, DURATION, "lockstep");
    let (_, j) = check_json(&dir, &m, &[]);
    let (robot, dt_max) = tightest(&j);
    // a whole number of ticks in the run, past the tightest dt_max
    let ticks = (DURATION / (dt_max * 1.5)).floor().max(1.0);
    let long = format!("{}", DURATION / ticks);

    let (mut p, out) = run_spawning(&dir, &m, &["--dt", &long, "--strict"]);
    let status = p.wait_ok(Duration::from_secs(120));
    let err = p.stderr();
    assert_eq!(status.code(), Some(3), "{err}");
    assert!(err.contains("rate window per robot"), "{err}");
    assert!(
        err.contains("--strict: refusing to start") && err.contains(&robot),
        "{err}"
    );
    assert!(!out.join("run.mcap").exists(), "nothing recorded: {err}");
    assert!(!err.contains("spawned"), "nothing started: {err}");

    let (mut p, out) = run_spawning(&dir, &m, &["--dt", &long, "--verdict", "report"]);
    let status = p.wait_ok(Duration::from_secs(180));
    let err = p.stderr();
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(
        err.contains("is outside the rate window of") && err.contains(&robot),
        "{err}"
    );
    assert!(out.join("run.mcap").exists(), "the run went on: {err}");
}
