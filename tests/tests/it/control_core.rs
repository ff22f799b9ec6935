//! Issue 2: the control core verified in closed loop (in-process lockstep simulation).

use controller::feasibility::{two_stage_report, ModelBounds, TwoStageFeasibilityInput};
use controller::{BoundedTransform, Law};
use coordinator::scenario::{omni_circle, paper_scara, paper_scara_disturbance, Setup};
use coordinator::sim::{simulate, Trace, TraceRow};
use plant_sim::Disturbance;

const DT: f64 = 1e-3;
const TICKS_20S: u64 = 20_000;

fn run(mut s: Setup, ticks: u64) -> Trace {
    simulate(&mut s.law, &mut s.plant, s.reference.as_ref(), ticks).expect("plant stays regular")
}

fn outside(r: &TraceRow) -> bool {
    r.e_x.iter().zip(&r.rho_x).any(|(e, p)| e.abs() >= *p)
        || r.e_v.iter().zip(&r.rho_v).any(|(e, p)| e.abs() >= *p)
}

/// The paper's feasibility inputs for its SCARA run, with the reference speed measured
/// from the reference itself and ā_r declared as given.
fn paper_report(s: &Setup, d_bar: f64, a_r: f64) -> controller::FeasibilityReport {
    let Law::TwoStage(law) = &s.law else {
        panic!("two-stage")
    };
    let v_r_bar = s.reference.speed_bound(20.0, 20_001);
    two_stage_report(&TwoStageFeasibilityInput {
        rho_x: law.rho_x(),
        rho_v: law.rho_v(),
        v_bar: law.v_bar().as_slice(),
        tau_bar: law.tau_bar().as_slice(),
        psi: law.transform(),
        bounds: &ModelBounds {
            m_lower: vec![1.5; 2],
            m_i: vec![1.6; 2],
            v_m: vec![5.0; 2],
        },
        d_bar: &[d_bar; 2],
        v_r_bar: &v_r_bar,
        a_r: Some(&[a_r; 2]),
    })
    .expect("valid inputs")
}

/// The paper's SCARA run: 20 s at 1 ms, sinusoidal d of amplitude 2 N·m, circle reference.
#[test]
fn paper_scara_run_stays_in_funnels_with_bounded_torque() {
    for psi in [
        BoundedTransform::SatCubic,
        BoundedTransform::Tanh { k: 5.0 },
    ] {
        let tr = run(paper_scara(psi, paper_scara_disturbance(), DT), TICKS_20S);
        assert_eq!(tr.rows.len() as u64, TICKS_20S);
        for r in &tr.rows {
            for i in 0..2 {
                assert!(
                    r.e_x[i].abs() < r.rho_x[i],
                    "{psi}: |e_x[{i}]| >= rho_x at t = {}",
                    r.t
                );
                assert!(
                    r.e_v[i].abs() < r.rho_v[i],
                    "{psi}: |e_v[{i}]| >= rho_v at t = {}",
                    r.t
                );
                assert!(
                    r.u[i].abs() <= 10.0 && r.u[i].is_finite(),
                    "{psi}: tau out of bound at t = {}",
                    r.t
                );
            }
            assert!(r.d.iter().any(|d| d.abs() > 0.0) || r.t == 0.0);
        }
        let max_d = tr
            .rows
            .iter()
            .flat_map(|r| r.d.iter().map(|d| d.abs()))
            .fold(0.0, f64::max);
        assert!(
            max_d > 1.99 && max_d <= 2.0,
            "the disturbance reaches its 2 N·m amplitude: {max_d}"
        );
        println!(
            "paper SCARA run, {psi}: worst |e_x|/rho_x = {:.4}, worst |e_v|/rho_v = {:.4}, worst |tau|/tau_bar = {:.4}, RMS e_x = {:?}",
            tr.worst_ex_ratio(),
            tr.worst_ev_ratio(),
            tr.worst_u_ratio(),
            tr.rms_error(0.0)
        );
    }
}

/// The paper's configuration passes feas1–feas2 with d̄ = 2 N·m when ā_r = v̄ = 6 rad/s², and
/// the closed loop respects that assumption: the observed |v̇_r| stays below it.
#[test]
fn paper_configuration_is_feasible_and_its_a_r_assumption_holds_in_closed_loop() {
    let s = paper_scara(BoundedTransform::SatCubic, paper_scara_disturbance(), DT);
    let report = paper_report(&s, 2.0, 6.0);
    assert!(report.feasible, "{report:?}");
    let tr = run(s, TICKS_20S);
    let mut a_max = 0.0f64;
    for w in tr.rows.windows(2) {
        for i in 0..2 {
            a_max = a_max.max(((w[1].v_r[i] - w[0].v_r[i]) / DT).abs());
        }
    }
    println!("observed max |v_r'| = {a_max:.3} rad/s^2 against the declared a_r = 6");
    assert!(a_max < 6.0, "observed |v_r'| = {a_max}");
}

#[test]
fn feasibility_flags_v_bar_below_stage1_requirement() {
    let s = paper_scara(BoundedTransform::SatCubic, Disturbance::None, DT);
    let Law::TwoStage(law) = &s.law else {
        unreachable!()
    };
    let v_r_bar = s.reference.speed_bound(20.0, 20_001);
    let need: Vec<f64> = (0..2)
        .map(|i| law.rho_x().max_contraction(i) + v_r_bar[i] + law.rho_v().p()[i])
        .collect();
    // v̄ just below μ_x(p_x − q_x) + v̄_r + p_v on axis 1
    let v_bar = [6.0, need[1] - 1e-3];
    let r = two_stage_report(&TwoStageFeasibilityInput {
        rho_x: law.rho_x(),
        rho_v: law.rho_v(),
        v_bar: &v_bar,
        tau_bar: &[10.0; 2],
        psi: law.transform(),
        bounds: &ModelBounds {
            m_lower: vec![1.5; 2],
            m_i: vec![1.6; 2],
            v_m: vec![5.0; 2],
        },
        d_bar: &[2.0; 2],
        v_r_bar: &v_r_bar,
        a_r: Some(&[6.0; 2]),
    })
    .unwrap();
    assert!(!r.feasible);
    assert!(r.axes[0].stage1.pass);
    assert!(!r.axes[1].stage1.pass);
    assert!((r.axes[1].stage1.margin + 1e-3).abs() < 1e-12);
    assert!((r.axes[1].v_bar_min - need[1]).abs() < 1e-12);
}

fn jerk(magnitude: f64, with_sinusoid: bool) -> Disturbance {
    let j = Disturbance::Impulse {
        magnitude: vec![magnitude, -magnitude],
        start: 5.0,
        duration: 0.2,
    };
    if with_sinusoid {
        Disturbance::Sum {
            terms: vec![paper_scara_disturbance(), j],
        }
    } else {
        j
    }
}

/// A 15 N·m jerk for 0.2 s is beyond what τ̄ = 10 N·m can reject (the report says so);
/// with a saturation transform the law keeps pushing and the error comes back.
#[test]
fn saturation_recovers_after_an_infeasible_jerk() {
    for psi in [
        BoundedTransform::SatCubic,
        BoundedTransform::Tanh { k: 5.0 },
    ] {
        let s = paper_scara(psi, jerk(15.0, true), DT);
        let report = paper_report(&s, 17.0, 6.0);
        assert!(!report.feasible, "the jerk must be infeasible");
        let tr = run(s, TICKS_20S);
        let first_out = tr
            .rows
            .iter()
            .find(|r| outside(r))
            .map(|r| r.t)
            .expect("the jerk pushes the error out");
        let last_out = tr
            .rows
            .iter()
            .filter(|r| outside(r))
            .map(|r| r.t)
            .fold(0.0, f64::max);
        assert!(
            (5.0..5.2).contains(&first_out),
            "{psi}: left the funnel at {first_out}"
        );
        assert!(tr.worst_ex_ratio() > 1.5, "{psi}: a real excursion");
        assert!(
            last_out < 15.0,
            "{psi}: back inside the funnels by {last_out} s and stays there"
        );
        assert!(tr.rows.iter().all(|r| r.u.iter().all(|u| u.abs() <= 10.0)));
        // while outside after the jerk the law keeps pushing at full input on some axis
        let pushing = tr
            .window(5.2, last_out)
            .filter(|r| outside(r))
            .filter(|r| r.u.iter().any(|u| u.abs() > 9.0))
            .count();
        let outside_ticks = tr.window(5.2, last_out).filter(|r| outside(r)).count();
        assert!(
            pushing * 2 > outside_ticks,
            "{psi}: saturation pushes while outside ({pushing}/{outside_ticks})"
        );
        println!("saturation {psi}: out of the funnels from {first_out:.3} s to {last_out:.3} s, worst |e_x|/rho_x {:.2}", tr.worst_ex_ratio());
    }
}

/// With a zeroing transform the same jerk leaves the error outside, and the law withdraws:
/// v_r → 0 (Ψ(ε_x) → 0), the arm halts, and τ decays to what holding still takes.
///
/// Only `zero-gauss` is asserted here: `zero-rational` (Ψ = 2s/(1+s²), decaying as 2/s)
/// leaves the arm spinning at ~10 rad/s after this jerk, because the spinning joints' velocity
/// errors keep crossing the funnel band where Ψ is large (see docs/control-core.md, "Zeroing functions").
#[test]
fn zeroing_withdraws_the_command_after_an_infeasible_jerk() {
    for psi in [BoundedTransform::ZeroGauss] {
        for with_sinusoid in [true, false] {
            let tr = run(paper_scara(psi, jerk(15.0, with_sinusoid), DT), TICKS_20S);
            let last = tr.rows.last().unwrap();
            assert!(outside(last), "{psi}: zeroing does not recover");
            // where the position error is far outside, the velocity demand is withdrawn
            for r in tr.window(5.0, 20.0) {
                for i in 0..2 {
                    let eps = (r.e_x[i] / r.rho_x[i]).abs();
                    if eps >= 3.0 {
                        assert!(
                            r.v_r[i].abs() <= 6.0 * psi.psi(3.0) + 1e-12,
                            "{psi}: v_r not withdrawn at t = {}",
                            r.t
                        );
                    }
                }
            }
            let tail = || tr.window(15.0, 20.0);
            let v_tail = tail()
                .flat_map(|r| r.v.iter().map(|v| v.abs()))
                .fold(0.0, f64::max);
            let u_tail = tail()
                .flat_map(|r| r.u.iter().map(|v| v.abs()))
                .fold(0.0, f64::max);
            let u_jerk = tr
                .window(5.0, 5.2)
                .flat_map(|r| r.u.iter().map(|v| v.abs()))
                .fold(0.0, f64::max);
            println!("zeroing {psi} (sinusoid: {with_sinusoid}): tail |v| <= {v_tail:.3}, tail |tau| <= {u_tail:.3}, jerk |tau| {u_jerk:.2}");
            assert!(u_jerk > 9.0, "{psi}: full input during the jerk");
            assert!(v_tail < 0.5, "{psi}: arm halted, |v| = {v_tail}");
            if with_sinusoid {
                // only the 2 N·m disturbance is being held
                assert!(u_tail < 2.5, "{psi}: |tau| in the tail {u_tail}");
            } else {
                assert!(
                    u_tail < 0.05 * 10.0,
                    "{psi}: |tau| decays towards zero, tail {u_tail}"
                );
            }
        }
    }
}

/// The omni robot tracks a circle within its funnels under both transform categories, with
/// the body-frame command inside the hardware limits (0.1 m/s, 0.1 rad/s).
#[test]
fn omni_tracks_a_circle_within_funnels_and_limits() {
    for psi in [BoundedTransform::SatCubic, BoundedTransform::ZeroGauss] {
        let dt = 0.01;
        let s = omni_circle(
            psi,
            Disturbance::Sinusoid {
                amplitude: vec![0.005],
                omega: vec![0.5],
                phase: vec![],
            },
            dt,
        );
        let tr = run(s, 12_000); // 120 s, nearly two laps
        for r in &tr.rows {
            for i in 0..3 {
                assert!(
                    r.e_x[i].abs() < r.rho_x[i],
                    "{psi}: axis {i} outside at t = {}",
                    r.t
                );
                assert!(
                    r.u[i].abs() <= 0.1,
                    "{psi}: |u[{i}]| = {} at t = {}",
                    r.u[i],
                    r.t
                );
                assert_eq!(r.u[i], r.u_applied[i], "the plant never had to clamp");
            }
        }
        let lap = tr.rows.iter().map(|r| r.x[1]).fold(f64::MIN, f64::max);
        assert!(lap > 0.45, "went round the circle");
        println!(
            "omni {psi}: worst |e_x|/rho_x {:.3}, worst |u|/v_bar {:.3}",
            tr.worst_ex_ratio(),
            tr.worst_u_ratio()
        );
    }
}

#[test]
fn nan_measurement_in_closed_loop_gives_zero_command_not_panic() {
    let mut s = paper_scara(BoundedTransform::SatCubic, Disturbance::None, DT);
    let out = s
        .law
        .step(
            0.1,
            &controller::Measurement {
                x: &[f64::NAN, 0.0],
                v: &[0.0, 0.0],
            },
            &[0.0, 0.0],
        )
        .clone();
    assert!(out.fault.is_some());
    assert!(out.u.iter().all(|u| *u == 0.0));
    s.plant.step(out.u.as_slice()).unwrap();
    assert!(s.plant.x().iter().all(|x| x.is_finite()));
}

/// Issue 5 (in progress): the Panda scenarios, simulated in process from their manifests.
/// Every one keeps |τ| ≤ τ̄ at every step; the nominal one stays inside both funnels.
#[test]
fn panda_scenarios_bound_the_torque_and_nominal_keeps_its_funnels() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/fleets");
    for (name, nominal) in [
        ("panda-nominal", true),
        ("panda-payload", false),
        ("panda-disturbed", false),
    ] {
        let mut fleet = coordinator::fleet::Fleet::load_file(&root.join(format!("{name}.toml")))
            .expect("scenario manifest is valid");
        let cfg = &mut fleet.robots[0];
        cfg.run.duration = match name {
            "panda-payload" => 11.0,
            "panda-disturbed" => 9.0,
            _ => 20.0,
        };
        let trace = coordinator::sim::simulate_config(cfg).expect("simulates");
        let tau_bar = cfg.tau_bar.clone().unwrap();
        for r in &trace.rows {
            for (u, b) in r.u.iter().zip(&tau_bar) {
                assert!(
                    u.is_finite() && u.abs() <= *b,
                    "{name}: |tau| = {u} > {b} at t = {}",
                    r.t
                );
            }
        }
        println!(
            "{name}: worst |e_x|/rho_x {:.4}, |e_v|/rho_v {:.4}, |tau|/tau_bar {:.4}",
            trace.worst_ex_ratio(),
            trace.worst_ev_ratio(),
            trace.worst_u_ratio()
        );
        if nominal {
            assert!(
                trace.worst_ex_ratio() < 1.0 && trace.worst_ev_ratio() < 1.0,
                "{name}: in its funnels"
            );
        }
    }
}
