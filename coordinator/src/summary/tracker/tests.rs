//! Tests of the tracker.

use super::*;

/// A lockstep re-send of a state is answered again with the same command: each tick's
/// command is counted once, and the saturation share is over distinct ticks.
#[test]
fn a_repeated_command_is_counted_once() {
    let fleet = crate::fleet::Fleet::default_fleet().expect("embedded fleet");
    let cfg = &fleet.robots[0];
    let mut tr = RobotTracker::new(cfg).expect("tracker");
    let cmd = |seq: u64, u: f64| CmdMsg {
        robot: cfg.id.clone(),
        run_id: 1,
        seq,
        t: seq as f64 * cfg.run.dt,
        u: vec![u; cfg.dof()],
    };
    let at_bound = tr.u_bar[0];
    tr.on_cmd(&cmd(0, 0.0));
    tr.on_cmd(&cmd(1, at_bound));
    tr.on_cmd(&cmd(1, at_bound)); // the re-send's answer
    tr.on_cmd(&cmd(3, 0.0));
    tr.on_cmd(&cmd(2, 0.0)); // reordered, not repeated
    assert_eq!(tr.stats.cmds_seen, 4);
    assert_eq!(tr.stats.last_cmd_seq, Some(3));
    assert!((tr.saturation_now() - 0.25).abs() < 1e-12);
}

/// The `sampled-limit-v` monitor opens when ρ_v(t) has shrunk to the sampled loop's
/// contraction level, on both axes of the paper's SCARA at 1 ms, and not before.
#[test]
fn the_sampled_limit_opens_at_the_contraction_time() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/fleets/scara-nominal.toml");
    let mut fleet = crate::fleet::Fleet::load_file(&path).expect("shipped manifest");
    let mut run = fleet.run().clone();
    run.duration = 90.0;
    fleet.set_run(run);
    let cfg = &fleet.robots[0];
    let tc = crate::sampled::robot_sampled(cfg, 0)
        .and_then(|r| r.report.first_loss().and_then(|a| a.t_contraction_lost))
        .expect("loses contraction within 90 s");
    let mut tr = RobotTracker::new(cfg).expect("tracker");
    let k_c = (tc / cfg.run.dt) as u64; // the last tick at or before t_c
    let mut opened = Vec::new();
    for seq in [0, 10_000, 40_000, k_c, k_c + 2] {
        // the monitor reads ρ(t) alone: a state on the reference does
        let evs = tr.on_state(&state(cfg, seq, 0.0, vec![0.0; 2]), 0);
        opened.extend(
            evs.into_iter()
                .filter(|e| e.kind == kinds::SAMPLED_V)
                .map(|e| (e.axis, e.t_start)),
        );
    }
    assert_eq!(opened.len(), 2, "{opened:?}");
    for (axis, t) in &opened {
        assert!(axis.is_some() && *t > tc && *t - tc < 0.01, "{t} vs {tc}");
    }
}
/// A state of `cfg` at tick `seq`: x = x_ref(t) + `dx` on axis 0, v = 0, disturbance `d`.
fn state(cfg: &RobotConfig, seq: u64, dx: f64, d: Vec<f64>) -> StateMsg {
    let t = seq as f64 * cfg.run.dt;
    let reference = controller::reference::reference_for(cfg)
        .expect("reference")
        .expect("not streamed");
    let (mut x, mut v) = (vec![0.0; cfg.dof()], vec![0.0; cfg.dof()]);
    reference.eval(t, &mut x, &mut v);
    x[0] += dx;
    StateMsg {
        robot: cfg.id.clone(),
        run_id: 1,
        seq,
        t,
        x,
        v: vec![0.0; cfg.dof()],
        d,
        u_applied: vec![],
        deadline_misses: 0,
        clamps: 0,
        rtt_ns: 0,
        late_rtt_ns: 0,
        tick_late_ns: 0,
    }
}

/// The plot series keeps each state's disturbance and the declared d̄ for a robot with a
/// scripted disturbance, and no disturbance rows for one without.
#[test]
fn the_series_keeps_the_states_disturbance_and_the_declared_bound() {
    let fleet = crate::fleet::Fleet::default_fleet().expect("embedded fleet");
    let cfg = &fleet.robots[0];
    assert_ne!(cfg.disturbance, protocol::Disturbance::None);
    let mut tr = RobotTracker::new(cfg).expect("tracker");
    tr.keep_series();
    let ds: Vec<Vec<f64>> = (0..5)
        .map(|k| vec![0.1 * k as f64, -0.2 * k as f64])
        .collect();
    for (k, d) in ds.iter().enumerate() {
        tr.on_state(&state(cfg, k as u64, 0.0, d.clone()), 0);
    }
    let s = tr.series().expect("series kept");
    assert_eq!(s.d, ds);
    assert_eq!(s.d_bar, cfg.bounds.d_bar);
    assert_eq!(s.d.len(), s.t.len());

    let mut quiet = cfg.clone();
    quiet.disturbance = protocol::Disturbance::None;
    let mut tr = RobotTracker::new(&quiet).expect("tracker");
    tr.keep_series();
    tr.on_state(&state(&quiet, 0, 0.0, vec![0.0, 0.0]), 0);
    let s = tr.series().expect("series kept");
    assert_eq!(s.d, vec![Vec::<f64>::new()]);
}

/// The time to the q-level from the shadow law's errors: off by 2 q_x on axis 0 for the
/// first three ticks, then on the reference (at rest, so v_r = 0 and e_v = 0 there).
#[test]
fn the_time_to_the_q_level_is_the_first_tick_within_q_on_every_axis() {
    let fleet = crate::fleet::Fleet::default_fleet().expect("embedded fleet");
    let cfg = &fleet.robots[0];
    let q_x = cfg.funnel_x.q[0];
    let mut tr = RobotTracker::new(cfg).expect("tracker");
    for k in 0..6u64 {
        let dx = if k < 3 { 2.0 * q_x } else { 0.0 };
        tr.on_state(&state(cfg, k, dx, vec![0.0, 0.0]), 0);
    }
    let st = tr.finish();
    assert_eq!(st.q_level_x.first, Some(3.0 * cfg.run.dt));
    assert_eq!(st.q_level_x.settled, Some(3.0 * cfg.run.dt));
    // e_v = v − v_r = v̄ Ψ(2 q_x / ρ_x) while off: beyond q_v = 0.02 for this law
    let v = st.q_level_v.expect("two-stage law");
    assert_eq!(v.first, Some(3.0 * cfg.run.dt));
}
