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
