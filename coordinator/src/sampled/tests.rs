//! The sampled-data condition against closed-loop simulations on both sides of its threshold.

use super::*;
use crate::fleet::Fleet;
use crate::sim::{simulate_config, Trace};

fn shipped(name: &str, duration: Option<f64>, dt: Option<f64>) -> Fleet {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/fleets")
        .join(name);
    let mut fleet = Fleet::load_file(&path).unwrap();
    let mut run = fleet.run().clone();
    run.duration = duration.unwrap_or(run.duration);
    run.dt = dt.unwrap_or(run.dt);
    fleet.set_run(run);
    fleet
}

/// The first time |e|/ρ ≥ 1 on the given stage (`x` or `v`), any axis.
fn first_exit(trace: &Trace, stage: SampledStage) -> Option<f64> {
    trace.rows.iter().find_map(|r| {
        let (e, rho) = match stage {
            SampledStage::X => (&r.e_x, &r.rho_x),
            SampledStage::V => (&r.e_v, &r.rho_v),
        };
        e.iter()
            .zip(rho)
            .any(|(e, rho)| e.abs() >= *rho)
            .then_some(r.t)
    })
}

/// The paper's SCARA at 1 ms over 90 s: the report says the velocity stage stops contracting
/// at t_c ≈ 47 s; the simulation leaves ρ_v after t_c and about when the drift-free exit
/// estimate says. With the floors raised to q_min the report holds and so does the run.
#[test]
fn scara_at_1_ms_leaves_rho_v_after_its_threshold_and_the_floor_keeps_it() {
    let mut fleet = shipped("scara-nominal.toml", Some(90.0), None);
    let cfg = fleet.robots[0].clone();
    let rs = robot_sampled(&cfg, 0).unwrap();
    assert_eq!(rs.gain_source, GainSource::ReferenceTube);
    let v = rs
        .report
        .axes
        .iter()
        .find(|a| a.stage == SampledStage::V)
        .unwrap();
    let (tc, te) = (v.t_contraction_lost.unwrap(), v.t_exit_expected.unwrap());
    assert!(!rs.report.holds && tc < te && te < 90.0);
    assert!(rs
        .report
        .axes
        .iter()
        .filter(|a| a.stage == SampledStage::X)
        .all(|a| a.pass));

    let trace = simulate_config(&cfg).unwrap();
    let out = first_exit(&trace, SampledStage::V).expect("the 90 s run leaves rho_v");
    eprintln!("scara 1 ms: t_c {tc:.2} s, exit estimate {te:.2} s, simulated exit {out:.3} s, worst |e_v|/rho_v {:.3}", trace.worst_ev_ratio());
    assert!(
        out > tc,
        "left at {out} before the contraction threshold {tc}"
    );
    assert!((out - te).abs() < 0.15 * te, "left at {out}, estimate {te}");
    // before t_c the run is inside both funnels
    assert!(trace
        .window(0.0, tc)
        .all(|r| r.e_v.iter().zip(&r.rho_v).all(|(e, p)| e.abs() < *p)));

    let raised = fleet.raise_sampled_floors(0);
    assert_eq!(raised.len(), 2, "{raised:?}");
    assert!(raised
        .iter()
        .all(|r| r.field.starts_with("q_v[") && r.to > r.from));
    let cfg = fleet.robots[0].clone();
    assert!(robot_sampled(&cfg, 0).unwrap().report.holds);
    let trace = simulate_config(&cfg).unwrap();
    eprintln!(
        "scara 1 ms, q_v raised to {:.4}: worst |e_x|/rho_x {:.3}, |e_v|/rho_v {:.3}",
        raised[0].to,
        trace.worst_ex_ratio(),
        trace.worst_ev_ratio()
    );
    assert_eq!(first_exit(&trace, SampledStage::V), None);
    assert_eq!(first_exit(&trace, SampledStage::X), None);
}

/// The same SCARA at its dt_max for the run holds for all 90 s.
#[test]
fn scara_at_dt_max_stays_inside() {
    let fleet = shipped("scara-nominal.toml", Some(90.0), None);
    let rs = robot_sampled(&fleet.robots[0], 0).unwrap();
    let dt_max = rs
        .report
        .axes
        .iter()
        .map(|a| a.dt_max)
        .fold(f64::INFINITY, f64::min);
    // a period the run's integer tick count accepts, just under dt_max
    let dt = (dt_max * 1e4).floor() / 1e4 * 0.9;
    let fleet = shipped("scara-nominal.toml", Some(90.0), Some(dt));
    let cfg = &fleet.robots[0];
    assert!(robot_sampled(cfg, 0).unwrap().report.holds);
    let trace = simulate_config(cfg).unwrap();
    eprintln!(
        "scara at dt = {dt}: worst |e_v|/rho_v {:.3}",
        trace.worst_ev_ratio()
    );
    assert_eq!(first_exit(&trace, SampledStage::V), None);
}

/// The share of ticks in [t0, t1) at which some axis's command changes sign: ≈ 1 when
/// the loop chatters (the period-2 orbit), ≈ 0 when it contracts.
fn flip_share(trace: &Trace, t0: f64, t1: f64) -> f64 {
    let rows: Vec<_> = trace.window(t0, t1).collect();
    let flips = rows
        .windows(2)
        .filter(|p| p[0].u.iter().zip(&p[1].u).any(|(a, b)| a * b < 0.0))
        .count();
    flips as f64 / rows.len().saturating_sub(1).max(1) as f64
}

/// The shipped Panda with link inertias only (armature 0), as it was before motor inertia.
fn link_inertias_only(fleet: &mut Fleet) {
    for r in &mut fleet.robots {
        if let protocol::PlantParams::Panda(p) = &mut r.plant {
            p.armature = protocol::manifest::PerAxis::Scalar(0.0);
        }
    }
}

fn velocity_axis(rs: &RobotSampled) -> &controller::sampled::SampledAxis {
    rs.report
        .axes
        .iter()
        .find(|a| a.stage == SampledStage::V)
        .unwrap()
}

/// The Panda (link inertias only) at 1 kHz: contraction is lost within the first second, and
/// the run leaves ρ_v once ρ_v has fallen to the exit level dt·b·Ψ(1)/2 — at or below it,
/// since b is the worst over the tube and the arm is not always there.
#[test]
fn panda_at_1_ms_leaves_rho_v_at_the_predicted_level() {
    let mut fleet = shipped("panda-nominal.toml", Some(5.0), Some(1e-3));
    link_inertias_only(&mut fleet);
    let cfg = &fleet.robots[0];
    let rs = robot_sampled(cfg, 0).unwrap();
    let v = velocity_axis(&rs);
    let tc = v.t_contraction_lost.unwrap();
    assert!(!rs.report.holds && tc < 1.0, "{tc}");
    let trace = simulate_config(cfg).unwrap();
    let out = first_exit(&trace, SampledStage::V).expect("leaves rho_v");
    let rho_exit = 1e-3 * v.b * 1.0 / 2.0; // sat-cubic: Psi(1) = 1
    let rho_out = trace.window(out, out + 1e-9).next().unwrap().rho_v[0];
    eprintln!("panda 1 ms: t_c {tc:.3} s, exit estimate {:.3} s, simulated exit {out:.3} s (rho_v {rho_out:.3} vs level {rho_exit:.3})", v.t_exit_expected.unwrap());
    assert!(out > tc);
    let level = rho_out / rho_exit;
    assert!(
        (0.85..=1.0).contains(&level),
        "left at rho_v = {level} x the exit level"
    );
    assert!(flip_share(&trace, 0.0, tc) < 0.01);
}

/// At 10 kHz (the shipped Panda period) the threshold moves to t_c ≈ 7 s: no chatter before
/// it, bang-bang chatter (a sign change every tick) after it. The exit level sits within
/// about 1 % of q_v here, so the chatter stays just inside ρ_v. Raising q_v to the floor
/// removes the chatter over the whole run.
#[test]
fn panda_at_0_1_ms_chatters_from_its_threshold_and_the_floor_removes_it() {
    let mut fleet = shipped("panda-nominal.toml", Some(20.0), Some(1e-4));
    link_inertias_only(&mut fleet);
    let rs = robot_sampled(&fleet.robots[0], 0).unwrap();
    let tc = velocity_axis(&rs).t_contraction_lost.unwrap();
    assert!(tc > 5.0 && tc < 10.0, "{tc}");
    let trace = simulate_config(&fleet.robots[0]).unwrap();
    let (before, after) = (
        flip_share(&trace, 0.0, tc),
        flip_share(&trace, tc + 2.0, 20.0),
    );
    eprintln!("panda 0.1 ms: t_c {tc:.2} s, sign changes {before:.4} before, {after:.3} after; worst |e_v|/rho_v {:.3}", trace.worst_ev_ratio());
    assert!(before < 0.01 && after > 0.9);

    let raised = fleet.raise_sampled_floors(0);
    assert_eq!(raised.len(), 7);
    let trace = simulate_config(&fleet.robots[0]).unwrap();
    let share = flip_share(&trace, 0.5, 20.0);
    eprintln!(
        "panda 0.1 ms, q_v {:.3}: sign changes {share:.4}, worst |e_v|/rho_v {:.3}",
        raised[0].to,
        trace.worst_ev_ratio()
    );
    assert!(share < 0.01);
    assert_eq!(first_exit(&trace, SampledStage::V), None);
    assert_eq!(first_exit(&trace, SampledStage::X), None);
}

/// The shipped Panda (motor inertia 0.1 kg·m² per joint) at 1 kHz: b falls by a factor of
/// about 20 and the loop stays contractive for the whole run, without chatter.
#[test]
fn panda_with_motor_inertia_holds_at_1_ms() {
    let fleet = shipped("panda-nominal.toml", Some(20.0), Some(1e-3));
    let rs = robot_sampled(&fleet.robots[0], 0).unwrap();
    let v = velocity_axis(&rs);
    eprintln!(
        "panda armature 0.1, 1 ms: b {:.1}, g(T) {:.3}, t_c {:?}",
        v.b, v.gain_at_end, v.t_contraction_lost
    );
    assert!(rs.report.holds && v.t_contraction_lost.is_none());
    let trace = simulate_config(&fleet.robots[0]).unwrap();
    let share = flip_share(&trace, 0.5, 20.0);
    assert!(share < 0.01, "{share}");
    assert_eq!(first_exit(&trace, SampledStage::V), None);
}

/// The dynamic omni robot (constant M): at 10 ms, above its dt_max of about 7 ms for the
/// run, it starts to chatter at t_c; at 5 ms, below dt_max, it never does.
#[test]
fn dynamic_omni_chatters_past_dt_max_and_not_below_it() {
    let fleet = shipped("omni-dynamic-nominal.toml", None, Some(0.01));
    let rs = robot_sampled(&fleet.robots[0], 0).unwrap();
    let v = velocity_axis(&rs);
    let tc = v.t_contraction_lost.unwrap();
    assert!(!rs.report.holds && tc > 5.0 && tc < 50.0, "{tc}");
    let trace = simulate_config(&fleet.robots[0]).unwrap();
    let (before, after) = (
        flip_share(&trace, 0.0, tc - 1.0),
        flip_share(&trace, tc + 5.0, 60.0),
    );
    eprintln!("omni-dyn 10 ms: t_c {tc:.2} s, dt_max {:.4}, sign changes {before:.4} before, {after:.3} after", v.dt_max);
    assert!(before < 0.01 && after > 0.5, "{before} {after}");

    let fleet = shipped("omni-dynamic-nominal.toml", None, Some(0.005));
    assert!(robot_sampled(&fleet.robots[0], 0).unwrap().report.holds);
    let trace = simulate_config(&fleet.robots[0]).unwrap();
    let share = flip_share(&trace, 1.0, 60.0);
    eprintln!(
        "omni-dyn 5 ms: sign changes {share:.4}, worst |e_v|/rho_v {:.3}",
        trace.worst_ev_ratio()
    );
    assert!(share < 0.01);
    assert_eq!(first_exit(&trace, SampledStage::V), None);
}
