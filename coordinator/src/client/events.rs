//! `ppc events`: the run's events. Without `--follow`: those the coordinator's status keeps
//! (the run's latest [`crate::session::status::EVENTS_KEPT`], its monitors' and the nodes'),
//! then exit. With `--follow`: those, then every event published on `ppc/<fleet>/events`
//! as it comes, until interrupted.

use std::time::Duration;

use node_runtime::ZenohCodec;
use protocol::EventMsg;
use zenoh::Wait;

use super::{status, Client, ClientError};

/// The events the status keeps, and how many earlier ones it no longer holds.
pub fn history(client: &Client, timeout: Duration) -> Result<(Vec<EventMsg>, u64), ClientError> {
    let s = status::fetch(client, timeout)?;
    Ok((s.events, s.events_dropped))
}

/// One event as a line: its JSON, or `t = … [severity] kind robot axis: message`.
pub fn line(e: &EventMsg, json: bool) -> String {
    if json {
        return serde_json::to_string(e).unwrap_or_default();
    }
    let end = match e.t_end {
        Some(t) => format!("–{t:.3}"),
        None => String::new(),
    };
    let axis = e.axis.map(|a| format!(" axis {a}")).unwrap_or_default();
    format!(
        "t = {:.3}{end} s [{:?}] {} {}{axis}: {}",
        e.t_start,
        e.severity,
        e.kind,
        e.robot.as_deref().unwrap_or("-"),
        e.message
    )
}

/// Prints the history, then (with `follow`) every new event, through `out`, until `out`
/// returns false or the subscription ends.
pub fn run(
    client: &Client,
    timeout: Duration,
    follow: bool,
    mut out: impl FnMut(&EventMsg) -> bool,
) -> Result<(), ClientError> {
    // subscribe before reading the history, so nothing falls between the two
    let sub = if follow {
        Some(
            client
                .session
                .declare_subscriber(client.keys.events())
                .with(zenoh::handlers::FifoChannel::new(4096))
                .wait()
                .map_err(|e| ClientError::Zenoh(format!("subscribing: {e}")))?,
        )
    } else {
        None
    };
    let (seen, _) = history(client, timeout)?;
    for e in &seen {
        if !out(e) {
            return Ok(());
        }
    }
    let Some(sub) = sub else { return Ok(()) };
    while let Ok(sample) = sub.recv() {
        let bytes = sample.payload().to_bytes();
        match EventMsg::decode(sample.encoding(), &bytes) {
            // an event already printed from the history is not printed twice
            Ok(e) if seen.contains(&e) => {}
            Ok(e) => {
                if !out(&e) {
                    return Ok(());
                }
            }
            Err(err) => tracing::warn!("{}: {err}", sample.key_expr()),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_event_line_names_its_kind_robot_axis_and_times() {
        let e = EventMsg {
            kind: "funnel-x".into(),
            robot: Some("arm-0".into()),
            axis: Some(1),
            severity: protocol::Severity::Warning,
            t_start: 1.5,
            t_end: Some(1.75),
            value: Some(1.02),
            message: "left its funnel".into(),
        };
        assert_eq!(
            line(&e, false),
            "t = 1.500–1.750 s [Warning] funnel-x arm-0 axis 1: left its funnel"
        );
        let back: EventMsg = serde_json::from_str(&line(&e, true)).expect("JSON line");
        assert_eq!(back, e);
    }
}
