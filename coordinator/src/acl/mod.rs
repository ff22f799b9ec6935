//! Least-privilege access control per node and per robot, generated from a manifest's
//! `[deploy]` (`coordinator plan --acl-out`): one certificate subject per node, a router
//! config whose default-deny ACL lets each node send and receive only its own robots' keys,
//! and each node's client config pointing at its own certificate.
//!
//! * [`identities`]: the fleet's nodes as the plan starts them (one plant-sim and at most one
//!   controller per host), each with its certificate common name ([`cn`]), its node id on
//!   the wire (`--node-id`) and its robots.
//! * `rules` ([`access_control`], [`router_config`]): the router's `access_control` section for
//!   them (JSON).
//! * [`TapScope`]: what a plant node's tap may carry (the coordinator's check of what the
//!   router cannot see inside it).
//! * [`files`]: the files to write: `router.json5`, `<cn>.json5` per node and
//!   `coordinator.<fleet>.json5`.
//!
//! The common-name scheme is `<role>.<host>.<fleet>` (`plant.arms.demo`,
//! `controller.control.demo`) and `coordinator.<fleet>`: dot-separated key chunks, so a
//! valid X.509 common name in PrintableString's alphabet, a safe file name (`<cn>.pem`) and
//! unique across the fleets one CA may sign for. Monitors, operators and the routers keep the
//! shipped shared roles (`monitor`, `operator`, `router`).

mod rules;
mod tap_scope;

use protocol::keys::check_chunk;

use crate::fleet::Fleet;
use crate::plan::expected_host;

pub use rules::{access_control, router_config};
pub use tap_scope::TapScope;

/// What a node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum NodeKind {
    /// A plant-sim (and the laws of its in-plant robots).
    Plant,
    /// A controller process.
    Controller,
}

impl NodeKind {
    /// `plant` or `controller`: the first part of its common name and of its node id.
    pub fn as_str(&self) -> &'static str {
        match self {
            NodeKind::Plant => "plant",
            NodeKind::Controller => "controller",
        }
    }
}

/// One node of the plan and what it may touch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// Plant-sim or controller.
    pub kind: NodeKind,
    /// Its `[deploy.hosts]` name.
    pub host: String,
    /// Its certificate's common name ([`cn`]).
    pub cn: String,
    /// Its id on the wire (`--node-id`): `<kind>-<host>`.
    pub node_id: String,
    /// The robots it hosts (a plant: their plants; a controller: their laws).
    pub robots: Vec<String>,
    /// A plant's robots whose laws run in it (`controller = "in-plant"`).
    pub laws: Vec<String>,
}

/// Why no access control can be generated.
#[derive(Debug, thiserror::Error)]
pub enum AclError {
    /// The manifest has no `[deploy]` section.
    #[error("{0}: no [deploy] section (hosts, coordinator_host) to generate access control from")]
    NoDeploy(String),
    /// A host name is not a key chunk (it goes into common names and node ids).
    #[error("deploy.hosts.{host}: {reason}")]
    Host {
        /// The host.
        host: String,
        /// Why.
        reason: String,
    },
}

/// The common name of `kind`'s node on `host` in `fleet`: `<kind>.<host>.<fleet>`.
pub fn cn(kind: NodeKind, host: &str, fleet: &str) -> String {
    format!("{}.{host}.{fleet}", kind.as_str())
}

/// The node id on the wire of `kind`'s node on `host`: `<kind>-<host>` (`--node-id`).
pub fn node_id(kind: NodeKind, host: &str) -> String {
    format!("{}-{host}", kind.as_str())
}

/// The coordinator's common name: `coordinator.<fleet>`.
pub fn coordinator_cn(fleet: &str) -> String {
    format!("coordinator.{fleet}")
}

/// The fleet's plant-sim and controller nodes per host, as `coordinator plan` starts them.
pub fn identities(fleet: &Fleet) -> Result<Vec<NodeIdentity>, AclError> {
    let d = fleet
        .manifest
        .deploy
        .as_ref()
        .ok_or_else(|| AclError::NoDeploy(fleet.source.clone()))?;
    let in_plant = |id: &str| fleet.robots.iter().any(|c| c.id == id && c.in_plant());
    let mut out = Vec::new();
    for host in d.hosts.keys() {
        check_chunk("host", host).map_err(|e| AclError::Host {
            host: host.clone(),
            reason: e.to_string(),
        })?;
        for kind in [NodeKind::Plant, NodeKind::Controller] {
            let here: Vec<String> = fleet
                .manifest
                .robots
                .iter()
                .filter(|r| {
                    let h = match kind {
                        NodeKind::Plant => &r.plant_host,
                        NodeKind::Controller => &r.controller_host,
                    };
                    expected_host(d, h).as_deref() == Some(host.as_str())
                })
                .filter(|r| kind == NodeKind::Plant || !in_plant(&r.id))
                .map(|r| r.id.clone())
                .collect();
            if here.is_empty() {
                continue;
            }
            let laws = match kind {
                NodeKind::Plant => here.iter().filter(|id| in_plant(id)).cloned().collect(),
                NodeKind::Controller => Vec::new(),
            };
            out.push(NodeIdentity {
                kind,
                host: host.clone(),
                cn: cn(kind, host, fleet.name()),
                node_id: node_id(kind, host),
                robots: here,
                laws,
            });
        }
    }
    Ok(out)
}

/// Every common name to issue a certificate for, beyond the shipped roles:
/// the coordinator's and every node's.
pub fn common_names(fleet: &Fleet) -> Result<Vec<String>, AclError> {
    let mut v = vec![coordinator_cn(fleet.name())];
    v.extend(identities(fleet)?.into_iter().map(|n| n.cn));
    Ok(v)
}

/// The files of a fleet's generated access control, `(file name, contents)`: the router's
/// config (`router.json5`, certificates under `cert_dir`), and one client config per node
/// and for the coordinator (`<cn>.json5`, connecting to `quic/localhost:<router_port>`).
pub fn files(fleet: &Fleet, cert_dir: &str) -> Result<Vec<(String, String)>, AclError> {
    let d = fleet
        .manifest
        .deploy
        .as_ref()
        .ok_or_else(|| AclError::NoDeploy(fleet.source.clone()))?;
    let nodes = identities(fleet)?;
    let mut out = vec![(
        "router.json5".to_string(),
        router_config(
            fleet.name(),
            &nodes,
            fleet.manifest.run.batch,
            cert_dir,
            d.router_port,
        ),
    )];
    for cn in common_names(fleet)? {
        let text = client_config(&cn, cert_dir, d.router_port);
        out.push((format!("{cn}.json5"), text));
    }
    Ok(out)
}

/// A node's client config: mutual TLS over QUIC with its own certificate
/// (`<cert_dir>/<cn>.{pem,key}`), to its host's router.
pub fn client_config(cn: &str, cert_dir: &str, port: u16) -> String {
    format!(
        "// {cn}: a client of its host's router over mutual TLS with its own certificate \
         (CN={cn}),\n// written by `coordinator plan --acl-out`; the router's generated \
         access control grants\n// this common name only its own robots' keys.\n\
         {{\n  mode: \"client\",\n  connect: {{ endpoints: [\"quic/localhost:{port}\"] }},\n  \
         scouting: {{ multicast: {{ enabled: false }} }},\n  transport: {{\n    link: {{\n      \
         tls: {{\n        root_ca_certificate: \"{cert_dir}/ca.pem\",\n        \
         connect_private_key: \"{cert_dir}/{cn}.key\",\n        \
         connect_certificate: \"{cert_dir}/{cn}.pem\",\n        enable_mtls: true,\n        \
         verify_name_on_connect: true,\n      }},\n    }},\n  }},\n}}\n"
    )
}

#[cfg(test)]
mod tests;
