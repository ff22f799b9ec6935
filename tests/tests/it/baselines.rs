//! Issue 6: the baselines (classic PPC, PID, MPC) against the bounded law on identical
//! plants, references and disturbances — asserted from the comparison's numbers.

use coordinator::compare::{compare_fleet, CompareRow};
use coordinator::fleet::Fleet;

fn rows(manifest: &str) -> Vec<CompareRow> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/fleets")
        .join(manifest);
    let fleet = Fleet::load_file(&path).expect("comparison manifest loads");
    compare_fleet(&fleet)
        .expect("every law simulates")
        .into_iter()
        .map(|(row, tr)| {
            for r in &tr.rows {
                assert!(
                    r.u.iter().chain(&r.u_demand).all(|u| u.is_finite()),
                    "{}: non-finite command at t = {}",
                    row.robot,
                    r.t
                );
            }
            row
        })
        .collect()
}

fn get<'a>(rows: &'a [CompareRow], law: &str) -> &'a CompareRow {
    rows.iter().find(|r| r.robot == law).unwrap()
}

/// Nominal: every law tracks (inside ρ_x the whole run, small RMS error). Disturbed: the
/// bounded law never asks for more than ū, classic PPC and PID demand more (as in the paper).
#[test]
fn omni_baselines_track_nominal_and_only_the_bounded_laws_respect_the_bound_when_disturbed() {
    let nominal = rows("compare-omni-nominal.toml");
    assert_eq!(nominal.len(), 4);
    for r in &nominal {
        assert!(
            r.worst_ex_ratio < 1.0,
            "{} leaves its funnel: {r:?}",
            r.robot
        );
        assert!(r.rms_error < 0.02, "{} RMS {}", r.robot, r.rms_error);
        assert_eq!(r.ticks_over_bound, 0, "{r:?}");
    }
    let disturbed = rows("compare-omni-disturbed.toml");
    for law in ["ppc-bounded", "mpc"] {
        let r = get(&disturbed, law);
        assert!(r.worst_u_ratio <= 1.0 + 1e-12, "{r:?}");
        assert_eq!(r.ticks_over_bound, 0);
    }
    for law in ["ppc-classic", "pid"] {
        let r = get(&disturbed, law);
        assert!(r.worst_u_ratio > 1.5, "{law} demand stays within ū: {r:?}");
        assert!(r.max_u_demand > get(&disturbed, "ppc-bounded").max_u_demand);
    }
}

/// The disturbed case within the feasible range: `check` calls the bounded law feasible for
/// it (its scripted disturbance within d̄, d̄ within d̄_max), and the bounded law keeps what
/// the report promises: inside ρ_x the whole run, never demanding more than ū. The push
/// beyond v̄ is reported infeasible for the same law.
#[test]
fn omni_bounded_law_keeps_its_funnel_under_the_feasible_push() {
    let load = |m: &str| {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../deploy/fleets")
            .join(m);
        Fleet::load_file(&path).expect("comparison manifest loads")
    };
    let report = |m: &str| {
        let fleet = load(m);
        let cfg = fleet.robots.iter().find(|r| r.id == "ppc-bounded").unwrap();
        coordinator::feasibility::robot_feasibility(cfg).expect("a report")
    };
    let feasible = report("compare-omni-disturbed-feasible.toml");
    assert!(feasible.report.feasible, "{feasible:?}");
    for a in &feasible.report.axes {
        let d = a.scripted_disturbance.as_ref().unwrap();
        assert!(d.within, "{a:?}");
        if a.axis < 2 {
            assert!(d.bound > 0.005, "the push adds to the drift on x, y: {a:?}");
        }
        assert!(d.d_bar <= a.d_bar_max, "{a:?}");
    }
    assert!(!report("compare-omni-disturbed.toml").report.feasible);
    let rows = rows("compare-omni-disturbed-feasible.toml");
    let bounded = get(&rows, "ppc-bounded");
    assert!(bounded.worst_ex_ratio < 1.0, "{bounded:?}");
    assert!(bounded.worst_u_ratio <= 1.0 + 1e-12, "{bounded:?}");
    assert_eq!(bounded.ticks_over_bound, 0);
}

#[test]
fn scara_baselines_track_nominal_and_exceed_the_bound_under_the_jerk() {
    let nominal = rows("compare-scara-nominal.toml");
    for r in &nominal {
        assert!(
            r.worst_ex_ratio < 1.0,
            "{} leaves its funnel: {r:?}",
            r.robot
        );
        assert_eq!(r.ticks_over_bound, 0, "{r:?}");
    }
    let disturbed = rows("compare-scara-disturbed.toml");
    let bounded = get(&disturbed, "ppc-bounded");
    assert!(bounded.worst_u_ratio <= 1.0 + 1e-12, "{bounded:?}");
    for law in ["ppc-classic", "pid"] {
        let r = get(&disturbed, law);
        assert!(r.worst_u_ratio > 1.5, "{r:?}");
        assert!(r.ticks_over_bound > 0);
    }
}
