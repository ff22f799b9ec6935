//! The paper's premise |e(0)| < ρ(0) at the start of a run: the real `coordinator check` and
//! `coordinator run` binaries refuse a start outside its funnel (exit 3, naming robot, axis,
//! stage, e(0) and ρ(0)) and, with `--allow-outside-funnel`, warn and go on.

use std::time::Duration;

use crate::harness::{read_summary, run_spawning, Proc, TempDir};

/// `deploy/fleets/scara-transient.toml` for `duration` s.
fn transient(duration: f64) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/fleets/scara-transient.toml");
    let text = std::fs::read_to_string(&path).expect("scara-transient.toml");
    text.replace("duration = 30.0", &format!("duration = {duration}"))
}

/// The same with the `moving` arm at rest (its v0 removed): e_x(0) = (0.6, −0.7) ρ_x(0) is
/// inside, e_v(0) = −v_r(0) = v̄ Ψ(ε_x(0)) = (4.752, −5.271) is outside ρ_v(0) = 2.
fn at_rest(duration: f64) -> String {
    let text = transient(duration);
    assert!(text.contains("v0 = [-3.752, 4.271]\n"));
    text.replace("v0 = [-3.752, 4.271]\n", "")
}

/// The same with every robot on its reference (no x0, no v0).
fn on_reference(duration: f64) -> String {
    transient(duration)
        .lines()
        .filter(|l| !l.starts_with("x0 =") && !l.starts_with("v0 ="))
        .collect::<Vec<_>>()
        .join("\n")
}

const OUTSIDE: [&str; 2] = [
    "robot moving axis 0: |e_v(0)| = 4.7520 ≥ ρ_v(0) = 2.0000",
    "robot moving axis 1: |e_v(0)| = 5.2710 ≥ ρ_v(0) = 2.0000",
];

fn check(dir: &TempDir, name: &str, manifest: &str, extra: &[&str]) -> (Option<i32>, String) {
    let path = dir.write(&format!("{name}.toml"), manifest);
    let mut args = vec!["check".to_string(), path.display().to_string()];
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut p = Proc::start(dir.path(), name, "coordinator", &args);
    let code = p.wait_ok(Duration::from_secs(60)).code();
    (code, p.stdout())
}

#[test]
fn check_refuses_a_start_outside_the_velocity_funnel_and_the_flag_lets_it_through() {
    let dir = TempDir::new("start-check");
    // the shipped transient starts inside both funnels: its exit is the fleet's own
    let (on_ref, _) = check(&dir, "on-ref", &on_reference(30.0), &[]);
    let (shipped, out) = check(&dir, "shipped", &transient(30.0), &[]);
    assert_eq!(shipped, on_ref, "{out}");
    assert!(
        out.contains("every initial error inside its funnel"),
        "{out}"
    );

    let (code, out) = check(&dir, "at-rest", &at_rest(30.0), &[]);
    assert_eq!(code, Some(3), "{out}");
    for l in OUTSIDE {
        assert!(out.contains(l), "{l:?} missing:\n{out}");
    }
    assert!(out.contains("OUTSIDE"), "{out}");

    let (code, out) = check(&dir, "allowed", &at_rest(30.0), &["--allow-outside-funnel"]);
    assert_eq!(code, on_ref, "{out}");
    assert!(
        out.contains("--allow-outside-funnel: only a warning"),
        "{out}"
    );

    let (code, out) = check(&dir, "json", &at_rest(30.0), &["--json"]);
    assert_eq!(code, Some(3), "{out}");
    let j: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(j["start"]["inside"], false);
    assert_eq!(j["start"]["outside"], serde_json::json!(OUTSIDE));
    let moving = &j["start"]["robots"][0];
    assert_eq!(moving["robot"], "moving");
    let ex0 = moving["axes"][0]["e0"].as_f64().expect("e0");
    assert!((ex0 - 0.12).abs() < 1e-6, "{moving}");
    assert_eq!(moving["axes"][2]["stage"], "v");
}

#[test]
fn run_refuses_a_start_outside_its_funnel_before_anything_starts() {
    let dir = TempDir::new("start-run");
    let (mut p, out) = run_spawning(
        &dir,
        &at_rest(0.2),
        &["--time-mode", "lockstep", "--no-preflight"],
    );
    let status = p.wait_ok(Duration::from_secs(120));
    let err = p.stderr();
    assert_eq!(status.code(), Some(3), "{err}");
    for l in OUTSIDE {
        assert!(err.contains(l), "{l:?} missing:\n{err}");
    }
    assert!(err.contains("refused: a start outside its funnel"), "{err}");
    assert!(!out.join("run.mcap").exists(), "nothing recorded: {err}");
    assert!(!err.contains("spawned"), "nothing started: {err}");
}

#[test]
fn run_with_the_flag_starts_outside_and_the_summary_sees_it() {
    let dir = TempDir::new("start-run-allowed");
    let (mut p, out) = run_spawning(
        &dir,
        &at_rest(0.3),
        &[
            "--time-mode",
            "lockstep",
            "--no-preflight",
            "--allow-outside-funnel",
            "--verdict",
            "report",
        ],
    );
    let status = p.wait_ok(Duration::from_secs(180));
    let err = p.stderr();
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(
        err.contains("--allow-outside-funnel: only a warning"),
        "{err}"
    );
    let s = read_summary(&out);
    let robots = s["robots"].as_array().expect("robots");
    let moving = robots
        .iter()
        .find(|r| r["robot"] == "moving")
        .expect("moving");
    // the first tick's |e_v|/ρ_v is 5.271 / 2 on axis 1
    let worst = moving["worst_ev_ratio"].as_f64().expect("ratio");
    assert!(worst >= 2.5, "{moving}");
    let rest = robots
        .iter()
        .find(|r| r["robot"] == "at-rest")
        .expect("at-rest");
    assert!(
        rest["worst_ev_ratio"].as_f64().expect("ratio") < 1.0,
        "{rest}"
    );
    // both arms have the scripted 2 N·m sinusoid: their plots draw it against d̄
    let svg = std::fs::read_to_string(out.join("plots/moving.svg")).expect("plot");
    assert!(
        svg.contains("axis 1: disturbance d against ±d̄"),
        "no disturbance panel"
    );
    // and the time to the q-level is in the summary
    assert!(moving["q_level_x"].is_object(), "{moving}");
}
