//! `[deploy]`: where a multi-host run's nodes go. Each robot names the host of its
//! plant-sim and of its controller (`plant_host`, `controller_host`, default
//! `deploy.default_host`); `coordinator plan` prints, per host, the commands to start there.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// How the hosts' Zenoh sessions find each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Topology {
    /// One Zenoh router per host (`zenoh-router` or `zenohd`); every node is a client of its
    /// host's router; the routers of the other hosts connect to the coordinator host's.
    #[default]
    Routers,
    /// Peers on one LAN finding each other by multicast scouting (no routers).
    Peers,
}

/// `[deploy]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeploySettings {
    /// Topology.
    #[serde(default)]
    pub topology: Topology,
    /// Host name → the address the other hosts reach it at.
    pub hosts: BTreeMap<String, String>,
    /// The host of the coordinator.
    pub coordinator_host: String,
    /// The host of a robot's nodes when it names none.
    #[serde(default)]
    pub default_host: Option<String>,
    /// The routers' TCP (or TLS) port.
    #[serde(default = "default_port")]
    pub router_port: u16,
}

fn default_port() -> u16 {
    7447
}

impl DeploySettings {
    /// Field problems (path, message): unknown hosts, an empty host list.
    pub fn issues(
        &self,
        robots: &[(String, Option<String>, Option<String>)],
    ) -> Vec<(String, String)> {
        let mut is = Vec::new();
        if self.hosts.is_empty() {
            is.push(("deploy.hosts".into(), "names no host".into()));
        }
        let known = |h: &str| self.hosts.contains_key(h);
        if !known(&self.coordinator_host) {
            is.push((
                "deploy.coordinator_host".into(),
                format!("{:?} is not in deploy.hosts", self.coordinator_host),
            ));
        }
        if let Some(d) = &self.default_host {
            if !known(d) {
                is.push((
                    "deploy.default_host".into(),
                    format!("{d:?} is not in deploy.hosts"),
                ));
            }
        }
        for (name, addr) in &self.hosts {
            if addr.trim().is_empty() || addr.contains('/') {
                is.push((
                    format!("deploy.hosts.{name}"),
                    format!("{addr:?} is not a host address"),
                ));
            }
        }
        for (id, plant, ctl) in robots {
            for (field, h) in [("plant_host", plant), ("controller_host", ctl)] {
                match h.as_deref().or(self.default_host.as_deref()) {
                    Some(h) if known(h) => {}
                    Some(h) => is.push((
                        format!("robots[{id}].{field}"),
                        format!("{h:?} is not in deploy.hosts"),
                    )),
                    None => is.push((
                        format!("robots[{id}].{field}"),
                        "no host, and no deploy.default_host".into(),
                    )),
                }
            }
        }
        is
    }
}
