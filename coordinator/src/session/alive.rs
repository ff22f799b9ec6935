//! Step 3, waiting for the nodes: every robot's plant and controller liveliness token.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use node_runtime::node::Shutdown;
use protocol::Role;

use super::nodes::alive_nodes;
use super::RunError;
use crate::fleet::Fleet;

/// The (role, robot) tokens the run waits for: a plant and a controller per robot (a law in
/// its plant is announced as the robot's controller too).
pub fn expected_nodes(fleet: &Fleet) -> BTreeSet<(Role, String)> {
    fleet
        .robots
        .iter()
        .flat_map(|r| {
            [
                (Role::Plant, r.id.clone()),
                (Role::Controller, r.id.clone()),
            ]
        })
        .collect()
}

/// ` (on host H)` when the manifest's `[deploy]` places `role` of robot `id` on a host.
fn host_note(fleet: &Fleet, role: Role, id: &str) -> String {
    let d = fleet.manifest.deploy.as_ref();
    let r = fleet.manifest.robots.iter().find(|r| r.id == id);
    match (d, r) {
        (Some(d), Some(r)) => {
            let h = if role == Role::Plant {
                &r.plant_host
            } else {
                &r.controller_host
            };
            crate::plan::expected_host(d, h)
                .map(|h| format!(" (on host {h})"))
                .unwrap_or_default()
        }
        _ => String::new(),
    }
}

/// The expected tokens not in `alive`, as `role/id (on host H)`.
pub fn missing_nodes(
    fleet: &Fleet,
    expected: &BTreeSet<(Role, String)>,
    alive: &BTreeSet<(Role, String)>,
) -> Vec<String> {
    expected
        .difference(alive)
        .map(|(r, id)| format!("{}/{id}{}", r.as_str(), host_note(fleet, *r, id)))
        .collect()
}

/// Waits until every expected node is alive: `Ok(false)` when shut down meanwhile, an
/// error naming the missing nodes after `timeout_s`.
pub async fn wait_alive(
    session: &zenoh::Session,
    fleet: &Fleet,
    shutdown: &Shutdown,
    timeout_s: f64,
) -> Result<bool, RunError> {
    let expected = expected_nodes(fleet);
    let started = Instant::now();
    loop {
        if shutdown.is_triggered() {
            return Ok(false);
        }
        let alive = alive_nodes(session, &fleet.keys, Duration::from_millis(500)).await;
        let missing = missing_nodes(fleet, &expected, &alive);
        if missing.is_empty() {
            eprintln!(
                "all {} node(s) alive for {} robot(s)",
                expected.len(),
                fleet.robots.len()
            );
            return Ok(true);
        }
        if started.elapsed().as_secs_f64() > timeout_s {
            return Err(RunError::Failed(format!(
                "timed out after {timeout_s:.0} s waiting for nodes; missing: {}",
                missing.join(", ")
            )));
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_robot_needs_a_plant_and_a_controller() {
        let fleet = Fleet::default_fleet().expect("demo fleet");
        let expected = expected_nodes(&fleet);
        assert_eq!(expected.len(), 2 * fleet.robots.len());
        let first = &fleet.robots[0].id;
        let mut alive = expected.clone();
        alive.remove(&(Role::Controller, first.clone()));
        let missing = missing_nodes(&fleet, &expected, &alive);
        assert_eq!(
            missing,
            vec![format!("{}/{first}", Role::Controller.as_str())]
        );
        assert!(missing_nodes(&fleet, &expected, &expected).is_empty());
    }
}
