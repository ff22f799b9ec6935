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

#[test]
#[ignore]
fn panda_experiment() {
    for (dt, dur) in [(1e-3, 10.0), (1e-4, 20.0)] {
        let fleet = shipped("panda-nominal.toml", Some(dur), Some(dt));
        let cfg = &fleet.robots[0];
        let rs = robot_sampled(cfg, 0).unwrap();
        let v = rs
            .report
            .axes
            .iter()
            .find(|a| a.stage == SampledStage::V)
            .unwrap();
        let t0 = std::time::Instant::now();
        let trace = simulate_config(cfg).unwrap();
        eprintln!("panda dt {dt}: b {:.1} t_c {:?} t_e {:?}; sim {:.1}s wall; first v exit {:?}, worst ev {:.3} ex {:.3}",
            v.b, v.t_contraction_lost, v.t_exit_expected, t0.elapsed().as_secs_f64(), first_exit(&trace, SampledStage::V), trace.worst_ev_ratio(), trace.worst_ex_ratio());
        // chatter: share of ticks where u flips sign on some axis, per 1 s window
        let mut line = String::new();
        for w in 0..(dur as usize) {
            let rows: Vec<_> = trace.window(w as f64, w as f64 + 1.0).collect();
            let flips = rows
                .windows(2)
                .filter(|p| p[0].u.iter().zip(&p[1].u).any(|(a, b)| a * b < 0.0))
                .count();
            let worst = rows
                .iter()
                .map(|r| {
                    r.e_v
                        .iter()
                        .zip(&r.rho_v)
                        .map(|(e, p)| e.abs() / p)
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            line += &format!(
                " [{w}s flips {:.2} ev {:.2}]",
                flips as f64 / rows.len().max(1) as f64,
                worst
            );
        }
        eprintln!("{line}");
    }
}
