//! `ppc stop`: asks the coordinator to end the run now (its queryable
//! `ppc/<fleet>/control/stop`): the run ends as if its duration were over (Stop published,
//! recording closed, summary and verdict written). Under the shipped access control only
//! the coordinator and the `operator` role may send it.

use std::time::Duration;

use super::{Client, ClientError};

/// What an unanswered stop may mean.
const HINT: &str = "no coordinator of this fleet is reachable, or the access control refused \
                    this role (under deploy/security only the operator and coordinator \
                    certificates may stop a run)";

/// The coordinator's acknowledgement (`accepted`, `run_id`, `t`, `phase`, `message`).
pub fn stop(client: &Client, timeout: Duration) -> Result<serde_json::Value, ClientError> {
    let key = client.keys.control_stop();
    let bytes = client.query(&key, timeout, HINT)?;
    serde_json::from_slice(&bytes).map_err(|e| ClientError::Decode {
        key,
        message: format!("not a stop acknowledgement: {e}"),
    })
}
