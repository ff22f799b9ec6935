//! What a plant node's tap may carry. The router sees only the tap's key
//! (`ppc/<fleet>/tap/<node>`, which the generated ACL grants each plant for its own node id),
//! not the copied messages inside it; so the coordinator checks them: a tap of a node the
//! manifest's `[deploy]` places (node id `plant-<host>`) may carry only its own robots'
//! per-robot keys and its own node's batch keys. Taps of other node ids (`plant-<pid>`, the
//! default outside a per-node deployment) are taken as they are.

use std::collections::BTreeMap;

use protocol::keys::{parse, Key};

use super::{identities, NodeKind};
use crate::fleet::Fleet;

/// Per plant node id, the robots its tap may carry.
#[derive(Debug, Clone, Default)]
pub struct TapScope {
    fleet: String,
    nodes: BTreeMap<String, Vec<String>>,
}

impl TapScope {
    /// The scope of `fleet`'s plant nodes (none without `[deploy]`).
    pub fn of(fleet: &Fleet) -> TapScope {
        let nodes = identities(fleet)
            .unwrap_or_default()
            .into_iter()
            .filter(|n| n.kind == NodeKind::Plant)
            .map(|n| (n.node_id, n.robots))
            .collect();
        TapScope {
            fleet: fleet.name().to_string(),
            nodes,
        }
    }

    /// Whether the tap received on `tap_key` may carry a message of `item_key`.
    pub fn allows(&self, tap_key: &str, item_key: &str) -> bool {
        let Some(Key::Tap(node)) = parse(&self.fleet, tap_key) else {
            return true;
        };
        let Some(robots) = self.nodes.get(node) else {
            return true;
        };
        match parse(&self.fleet, item_key) {
            Some(Key::Robot { id, .. }) => robots.iter().any(|r| r == id),
            Some(Key::BatchState(n)) | Some(Key::BatchTelemetry(n)) => n == node,
            Some(Key::BatchCmd { plant, .. }) => plant == node,
            _ => false,
        }
    }
}
