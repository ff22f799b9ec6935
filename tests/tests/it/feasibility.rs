//! Issue 18: `coordinator check` (the real binary) bounds each robot's scripted disturbance
//! against its declared d̄ (Assumption 2) and calls the shipped scenarios that script more
//! than d̄ infeasible, naming the term, the axis and when it starts.

use std::path::PathBuf;
use std::process::Command;

use crate::harness::bin;

fn fleet(name: &str) -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/fleets")
        .join(name)
}

/// `coordinator check [MANIFEST] --json`: its exit code and report.
fn check_json(manifest: Option<&str>) -> (Option<i32>, serde_json::Value) {
    let mut c = Command::new(bin("coordinator"));
    c.arg("check").arg("--json");
    if let Some(m) = manifest {
        c.arg(fleet(m));
    }
    let out = c.output().expect("coordinator check runs");
    let j = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{manifest:?}: not JSON ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.code(), j)
}

/// The axes of `robot` whose scripted disturbance exceeds d̄: (axis, t, bound, terms).
fn exceeding(j: &serde_json::Value, robot: &str) -> Vec<(u64, f64, f64, Vec<String>)> {
    let r = j["robots"]
        .as_array()
        .expect("robots")
        .iter()
        .find(|r| r["robot"] == robot)
        .unwrap_or_else(|| panic!("{robot} in the report"));
    r["report"]["axes"]
        .as_array()
        .expect("axes")
        .iter()
        .filter(|a| a["scripted_disturbance"]["within"] == false)
        .map(|a| {
            let e = &a["scripted_disturbance"]["excess"];
            let terms = e["terms"].as_array().expect("terms");
            (
                a["axis"].as_u64().expect("axis"),
                e["t"].as_f64().expect("t"),
                e["bound"].as_f64().expect("bound"),
                terms
                    .iter()
                    .map(|t| t.as_str().unwrap().to_string())
                    .collect(),
            )
        })
        .collect()
}

/// A manifest whose scripted disturbance `check` must find above d̄: (file, robots, their
/// exceeding axes, the time, the bound).
type Expected = (
    &'static str,
    &'static [&'static str],
    &'static [u64],
    f64,
    f64,
);

/// The feasibility conditions of the arms and the omni robots hold (feas1, feas2 pass on
/// every axis); only their scripted jerk or push is beyond d̄ — and `check` says so.
#[test]
fn check_calls_the_shipped_jerk_and_push_scenarios_infeasible_for_their_disturbance() {
    // (manifest, robots, exceeding axes, when the jerk or push starts, the bound from then:
    // the sinusoid's plus the pulse's magnitude, 2 + 15 N·m and 0.005 + 0.12 m/s)
    let cases: [Expected; 3] = [
        (
            "paper-jerk.toml",
            &["saturation", "zeroing"],
            &[0, 1],
            5.0,
            17.0,
        ),
        ("omni-saturation.toml", &["omni"], &[0, 1], 30.0, 0.125),
        ("omni-zeroing.toml", &["omni"], &[0, 1], 30.0, 0.125),
    ];
    for (manifest, robots, axes, t, bound) in cases {
        let (code, j) = check_json(Some(manifest));
        assert_eq!(code, Some(3), "{manifest}: exit 3 (infeasible): {j}");
        assert_eq!(j["feasible"], false, "{manifest}");
        for robot in robots {
            let r = j["robots"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["robot"] == *robot)
                .unwrap();
            for a in r["report"]["axes"].as_array().unwrap() {
                assert_eq!(a["stage1"]["pass"], true, "{manifest} {robot}: {a}");
                assert_ne!(a["stage2"]["pass"], false, "{manifest} {robot}: {a}");
            }
            let ex = exceeding(&j, robot);
            let got: Vec<u64> = ex.iter().map(|e| e.0).collect();
            assert_eq!(got, axes, "{manifest} {robot}: exceeding axes");
            for (axis, t_ex, b, terms) in ex {
                assert_eq!(t_ex, t, "{manifest} {robot} axis {axis}: starts at");
                assert!((b - bound).abs() < 1e-12, "{manifest} {robot}: bound {b}");
                assert_eq!(terms, ["disturbance.terms[1] (impulse)"], "{manifest}");
            }
        }
    }
    // the table names the term, the axis and the time too
    let out = Command::new(bin("coordinator"))
        .arg("check")
        .arg(fleet("paper-jerk.toml"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(
            "axis 1: above d_bar from t = 5.000 s, when disturbance.terms[1] (impulse) starts"
        ),
        "{text}"
    );
    assert!(
        text.contains("!!! INFEASIBLE: saturation, zeroing"),
        "{text}"
    );
}

/// A bound equal to d̄ is within it: the embedded demo (2 sin t and 2 cos t against d̄ = 2,
/// noise bounded by 1 against d̄ = 1, 5 mm/s against 5 mm/s), its file, and scara-nominal.
#[test]
fn check_keeps_the_demo_and_scara_nominal_feasible_with_bounds_equal_to_d_bar() {
    for manifest in [None, Some("demo.toml"), Some("scara-nominal.toml")] {
        let (code, j) = check_json(manifest);
        assert_eq!(code, Some(0), "{manifest:?}: {j}");
        assert_eq!(j["feasible"], true, "{manifest:?}");
        for r in j["robots"].as_array().unwrap() {
            for a in r["report"]["axes"].as_array().unwrap() {
                let d = &a["scripted_disturbance"];
                assert_eq!(d["within"], true, "{manifest:?}: {a}");
                assert!(d["bound"].as_f64().unwrap() <= d["d_bar"].as_f64().unwrap());
            }
        }
    }
    let (_, j) = check_json(None);
    let noise = j["robots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["robot"] == "scara-3")
        .unwrap();
    let d = &noise["report"]["axes"][0]["scripted_disturbance"];
    assert_eq!(
        (d["bound"].as_f64(), d["d_bar"].as_f64()),
        (Some(1.0), Some(1.0))
    );
    assert_eq!(d["enters"], "generalized-force");
    let omni = &j["robots"][3]["report"]["axes"][0]["scripted_disturbance"];
    assert_eq!(omni["enters"], "world-velocity");
}
