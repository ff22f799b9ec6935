//! The run's events: published for the recorder and any listener, kept in the status (for
//! `ppc events`), and printed when they open.

use protocol::{EventMsg, Severity, WireMessage};

use super::serve::Served;
use crate::feasibility::RobotFeasibility;
use crate::live_view::LineSink;

/// Publishes `evs`, keeps them in the status, and prints those that open an interval (and
/// stale ones) through `lines` (above the live view).
pub async fn publish_events(served: &Served, evs: &[EventMsg], lines: &LineSink) {
    served.status.events(evs);
    for e in evs {
        if let Err(err) = served.events.put(e.encode()).await {
            tracing::warn!("publishing an event: {err}");
        }
        if e.t_end.is_none() || e.kind == "stale" {
            lines.print(&format!("EVENT [{:?}] {}", e.severity, e.message));
        }
    }
}

/// One `infeasible` warning per robot whose feasibility conditions fail, naming the axes.
pub fn infeasible_flags(feas: &[RobotFeasibility]) -> Vec<EventMsg> {
    feas.iter()
        .filter(|f| !f.report.feasible)
        .map(|f| {
            let axes: Vec<String> = f
                .report
                .failing_axes()
                .map(|a| a.axis.to_string())
                .collect();
            EventMsg {
                kind: "infeasible".into(),
                robot: Some(f.robot.clone()),
                axis: f.report.failing_axes().next().map(|a| a.axis),
                severity: Severity::Warning,
                t_start: 0.0,
                t_end: None,
                value: None,
                message: format!(
                    "{}: feasibility conditions fail on axes {}: no funnel guarantee",
                    f.robot,
                    axes.join(",")
                ),
            }
        })
        .collect()
}

/// Whether a node's event is one the trackers take: a joint-range or safe-stop event with
/// finite times.
pub fn is_tracked_node_event(e: &EventMsg) -> bool {
    (e.kind == protocol::JOINT_RANGE_EVENT || e.kind == protocol::SAFE_STOP_EVENT)
        && e.t_start.is_finite()
        && e.t_end.is_none_or(f64::is_finite)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(kind: &str, t_start: f64, t_end: Option<f64>) -> EventMsg {
        EventMsg {
            kind: kind.into(),
            robot: Some("arm-0".into()),
            axis: None,
            severity: Severity::Warning,
            t_start,
            t_end,
            value: None,
            message: String::new(),
        }
    }

    #[test]
    fn only_finite_joint_range_and_safe_stop_events_are_tracked() {
        assert!(is_tracked_node_event(&event(
            protocol::JOINT_RANGE_EVENT,
            1.0,
            None
        )));
        assert!(is_tracked_node_event(&event(
            protocol::SAFE_STOP_EVENT,
            1.0,
            Some(2.0)
        )));
        assert!(!is_tracked_node_event(&event("stale", 1.0, None)));
        assert!(!is_tracked_node_event(&event(
            protocol::JOINT_RANGE_EVENT,
            f64::NAN,
            None
        )));
        assert!(!is_tracked_node_event(&event(
            protocol::SAFE_STOP_EVENT,
            1.0,
            Some(f64::INFINITY)
        )));
    }
}
