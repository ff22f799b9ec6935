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
    let reference = controller::reference::reference_for(cfg).unwrap().unwrap();
    let mut tr = RobotTracker::new(cfg).expect("tracker");
    let mut opened = Vec::new();
    for seq in [
        0u64,
        10_000,
        40_000,
        (tc * 1e3) as u64,
        (tc * 1e3) as u64 + 2,
    ] {
        let t = seq as f64 * cfg.run.dt;
        let (mut x, mut v) = (vec![0.0; 2], vec![0.0; 2]);
        reference.eval(t, &mut x, &mut v);
        let s = StateMsg {
            robot: cfg.id.clone(),
            run_id: 1,
            seq,
            t,
            x,
            v,
            d: vec![0.0; 2],
            u_applied: vec![0.0; 2],
            deadline_misses: 0,
            clamps: 0,
            rtt_ns: 0,
            late_rtt_ns: 0,
            tick_late_ns: 0,
        };
        let evs = tr.on_state(&s, 0);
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
