use super::*;
use controller::{BoundedTransform, Funnel, TwoStageLaw};

/// The paper's SCARA law: ρ_x(0) = p_x = 0.2, ρ_v(0) = p_v = 2, v̄ = 6, τ̄ = 10, sat-cubic Ψ.
fn paper_scara() -> Law {
    Law::TwoStage(
        TwoStageLaw::new(
            Funnel::uniform("x", 2, 0.2, 0.02, 0.1).unwrap(),
            Funnel::uniform("v", 2, 2.0, 0.02, 0.1).unwrap(),
            &[6.0, 6.0],
            &[10.0, 10.0],
            BoundedTransform::SatCubic,
        )
        .unwrap(),
    )
}

/// Ψ(ε) = (3ε − ε³)/2 on |ε| < 1, written out here independently of the controller.
fn sat_cubic(e: f64) -> f64 {
    (3.0 * e - e.powi(3)) / 2.0
}

#[test]
fn at_rest_half_a_funnel_off_leaves_the_velocity_funnel() {
    // e_x(0) = (0.1, −0.04) = (0.5, −0.2) ρ_x(0), v(0) = 0:
    // v_r(0) = −6 Ψ(e_x/0.2), e_v(0) = 0 − v_r(0) = 6 Ψ(ε_x)
    let x_ref = [0.3, 0.4];
    let axes = initial_errors(&mut paper_scara(), &[0.4, 0.36], &[0.0, 0.0], &x_ref);
    assert_eq!(axes.len(), 4);
    let expect_ev = [6.0 * sat_cubic(0.5), 6.0 * sat_cubic(-0.2)];
    for (a, (e, s)) in axes.iter().zip([(0.1, Stage::X), (-0.04, Stage::X)]) {
        assert_eq!(a.stage, s);
        assert!((a.e0 - e).abs() < 1e-12, "{a:?}");
        assert_eq!(a.rho0, 0.2);
        assert!(a.inside(), "{a:?}");
    }
    let v = &axes[2..];
    assert!((v[0].e0 - expect_ev[0]).abs() < 1e-12, "{v:?}");
    assert!((v[1].e0 - expect_ev[1]).abs() < 1e-12, "{v:?}");
    assert_eq!((v[0].stage, v[0].rho0), (Stage::V, 2.0));
    // 6 Ψ(0.5) = 4.125 ≥ 2: outside; 6 Ψ(−0.2) = −1.776: inside
    assert!(!v[0].inside() && v[1].inside(), "{v:?}");
}

#[test]
fn a_start_moving_with_v_r_is_inside_both_funnels() {
    // the same e_x(0) with v(0) = v_r(0) + 0.5 ρ_v(0): e_v(0) = 1 on both axes
    let v_r = [-6.0 * sat_cubic(0.5), -6.0 * sat_cubic(-0.2)];
    let v0 = [v_r[0] + 1.0, v_r[1] + 1.0];
    let axes = initial_errors(&mut paper_scara(), &[0.4, 0.36], &v0, &[0.3, 0.4]);
    assert!(axes.iter().all(StartAxis::inside), "{axes:?}");
    for a in &axes[2..] {
        assert!((a.ratio() - 0.5).abs() < 1e-12, "{a:?}");
    }
}

#[test]
fn the_boundary_itself_is_outside_and_a_nan_is_outside() {
    let at = StartAxis {
        stage: Stage::X,
        axis: 0,
        e0: -0.2,
        rho0: 0.2,
    };
    assert!(!at.inside());
    let just = StartAxis { e0: 0.1999, ..at };
    assert!(just.inside());
    let nan = StartAxis { e0: f64::NAN, ..at };
    assert!(!nan.inside());
}

fn demo() -> Fleet {
    Fleet::default_fleet().expect("demo fleet")
}

#[test]
fn the_shipped_demo_starts_on_its_references() {
    let starts = fleet_start(&demo());
    assert_eq!(starts.len(), 5);
    for s in &starts {
        assert!(s.skipped.is_none(), "{s:?}");
        assert_eq!(s.worst(), 0.0, "{s:?}");
    }
    assert!(all_inside(&starts));
    assert!(table(&starts).contains("every robot on its reference"));
    assert_eq!(verdict_line(&starts, false), None);
}

#[test]
fn an_x0_off_the_reference_is_its_initial_error_per_axis() {
    let fleet = demo();
    // x0 was filled with x_ref(0); move the first omni robot off it
    let mut cfg = fleet.robot("omni-1").expect("omni-1").clone();
    let x_ref0 = cfg.x0.clone().expect("x0 filled");
    let off = [0.06, -0.07, 0.05];
    cfg.x0 = Some(x_ref0.iter().zip(off).map(|(x, d)| x + d).collect());
    let s = robot_start(&cfg);
    assert_eq!(s.axes.len(), 3, "single-stage: x only {s:?}");
    for (a, d) in s.axes.iter().zip(off) {
        assert!((a.e0 - d).abs() < 1e-12, "{a:?}");
        assert_eq!(a.rho0, cfg.funnel_x.p[a.axis]);
    }
    assert!(all_inside(std::slice::from_ref(&s)));
    // beyond p_x = 0.1 on axis 1
    cfg.x0 = Some(
        x_ref0
            .iter()
            .zip([0.0, 0.1, 0.0])
            .map(|(x, d)| x + d)
            .collect(),
    );
    let s = robot_start(&cfg);
    let lines = outside_lines(std::slice::from_ref(&s));
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].starts_with("robot omni-1 axis 1: |e_x(0)| = 0.1000 ≥ ρ_x(0) = 0.1000"),
        "{}",
        lines[0]
    );
}

#[test]
fn a_scara_at_rest_off_its_reference_is_refused_naming_robot_axis_and_stage() {
    let fleet = demo();
    let mut cfg = fleet.robot("scara-1").expect("scara-1").clone();
    let x_ref0 = cfg.x0.clone().expect("x0 filled");
    cfg.x0 = Some(vec![x_ref0[0] + 0.12, x_ref0[1]]);
    let starts = vec![robot_start(&cfg)];
    let text = table(&starts);
    assert!(text.contains("OUTSIDE"), "{text}");
    let lines = outside_lines(&starts);
    // e_x(0) = 0.6 ρ_x(0) inside; e_v(0) = 6 Ψ(0.6) = 4.752 ≥ 2
    assert_eq!(
        lines,
        vec![format!(
            "robot scara-1 axis 0: |e_v(0)| = {:.4} ≥ ρ_v(0) = 2.0000",
            6.0 * sat_cubic(0.6)
        )]
    );
    assert!(verdict_line(&starts, false).is_some_and(|l| l.starts_with("refused")));
    assert!(verdict_line(&starts, true).is_some_and(|l| l.contains("only a warning")));
}

#[test]
fn a_streamed_reference_is_skipped_with_the_reason() {
    let text = "[run]\nname = \"s\"\nduration = 1.0\ndt = 0.01\n\n\
        [references.teleop]\ntype = \"streamed\"\ndim = 3\ntimeout = 0.3\n\n\
        [[robots]]\nid = \"omni-0\"\nkind = \"omni\"\nreference = \"teleop\"\nx0 = [0.5, 0.0, 0.0]\n\
        funnel_x = { p = 0.2, q = 0.05, mu = 0.1 }\nv_bar = [0.07, 0.07, 0.1]\n\
        bounds = { d_bar = 0.0, v_r_bar = [0.02, 0.02, 0.0] }\n";
    let fleet = Fleet::load_str("s.toml", text).expect("valid");
    let starts = fleet_start(&fleet);
    assert!(starts[0].axes.is_empty());
    assert!(starts[0]
        .skipped
        .as_deref()
        .is_some_and(|w| w.contains("streamed reference \"teleop\"")));
    assert!(all_inside(&starts));
    assert!(table(&starts).contains("omni-0 not checked"));
}
