//! `coordinator plan`: a manifest's `[deploy]` section turned into the exact processes to
//! start on each host — its Zenoh router (routers topology), a plant-sim for the robots whose
//! plants it hosts, a controller for those whose laws it runs, and the coordinator on its
//! host — and into systemd unit instances for them.

use std::collections::BTreeMap;

use protocol::manifest::{DeploySettings, Topology};

use crate::fleet::Fleet;

/// Options of a plan.
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// The manifest's path on the coordinator host.
    pub manifest_path: String,
    /// The coordinator's output directory.
    pub out: String,
    /// Nodes exit when the run ends (`--exit-on-stop`), for a single run; services omit it.
    pub one_shot: bool,
    /// Mutual TLS + access control: the directory of the role configs
    /// (`deploy/security/*.json5` with their certificate paths), on every host.
    pub tls_dir: Option<String>,
    /// Per-node access control (`crate::acl`, with `tls_dir`): each node takes its own
    /// config `<tls_dir>/<cn>.json5` and `--node-id <kind>-<host>`, the coordinator
    /// `<tls_dir>/coordinator.<fleet>.json5`.
    pub per_node: bool,
}

/// One process to start on a host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Process {
    /// What it is: `router`, `plant-sim`, `controller`, `coordinator`.
    pub role: &'static str,
    /// argv (the binary name first).
    pub argv: Vec<String>,
}

impl Process {
    /// The command line, shell-quoted.
    pub fn shell(&self) -> String {
        self.argv
            .iter()
            .map(|a| shell_quote(a))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// `s` quoted for a POSIX shell when it needs it.
pub fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=,@%+".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// Why a fleet has no plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The manifest has no `[deploy]` section.
    #[error("{0}: no [deploy] section (hosts, coordinator_host) to plan from")]
    NoDeploy(String),
}

/// The processes of each host (in start order: router, plant-sim, controller, coordinator).
pub fn plan(fleet: &Fleet, o: &PlanOptions) -> Result<BTreeMap<String, Vec<Process>>, PlanError> {
    let d = fleet
        .manifest
        .deploy
        .as_ref()
        .ok_or_else(|| PlanError::NoDeploy(fleet.source.clone()))?;
    let mut out = BTreeMap::new();
    for host in d.hosts.keys() {
        let mut procs = Vec::new();
        if d.topology == Topology::Routers {
            procs.push(router(d, o, host));
        }
        for (role, bin) in [("plant", "plant-sim"), ("controller", "controller")] {
            procs.extend(node(fleet, d, o, host, role, bin));
        }
        if *host == d.coordinator_host {
            let name = match o.per_node {
                true => crate::acl::coordinator_cn(fleet.name()),
                false => "coordinator".into(),
            };
            procs.push(coordinator(d, o, &name));
        }
        out.insert(host.clone(), procs);
    }
    Ok(out)
}

/// The Zenoh arguments by which a node of `role` reaches the fleet from its host.
fn zenoh_args(d: &DeploySettings, o: &PlanOptions, role: &str) -> Vec<String> {
    let port = d.router_port;
    match (d.topology, &o.tls_dir) {
        (Topology::Routers, Some(dir)) => vec![
            "-c".into(),
            format!("{dir}/{role}.json5"),
            "-e".into(),
            format!("quic/localhost:{port}"),
            "--cfg".into(),
            "connect/timeout_ms:{client:60000}".into(),
        ],
        (Topology::Routers, None) => vec![
            "-m".into(),
            "client".into(),
            "-e".into(),
            format!("tcp/127.0.0.1:{port}"),
            "--no-multicast-scouting".into(),
            "--cfg".into(),
            "connect/timeout_ms:{client:60000}".into(),
        ],
        (Topology::Peers, Some(dir)) => vec!["-c".into(), format!("{dir}/{role}.json5")],
        (Topology::Peers, None) => vec![],
    }
}

/// The Zenoh router of `host` (routers topology); every other host's connects to the
/// coordinator host's.
fn router(d: &DeploySettings, o: &PlanOptions, host: &str) -> Process {
    let (port, coord_addr) = (d.router_port, &d.hosts[&d.coordinator_host]);
    let scheme = if o.tls_dir.is_some() { "quic" } else { "tcp" };
    let mut argv = vec!["zenoh-router".to_string()];
    if let Some(dir) = &o.tls_dir {
        argv.extend(["-c".into(), format!("{dir}/router.json5")]);
    } else {
        argv.push("--no-multicast-scouting".into());
    }
    argv.extend(["-l".into(), format!("{scheme}/0.0.0.0:{port}")]);
    if host != d.coordinator_host {
        argv.extend(["-e".into(), format!("{scheme}/{coord_addr}:{port}")]);
    }
    Process {
        role: "router",
        argv,
    }
}

/// The `bin` node (`role` plant or controller) of `host`, for the robots it hosts there;
/// `None` when it hosts none.
fn node(
    fleet: &Fleet,
    d: &DeploySettings,
    o: &PlanOptions,
    host: &str,
    role: &str,
    bin: &'static str,
) -> Option<Process> {
    let in_plant = |id: &str| fleet.robots.iter().any(|c| c.id == id && c.in_plant());
    let ids: Vec<&str> = fleet
        .manifest
        .robots
        .iter()
        .filter(|r| {
            let h = if role == "plant" {
                &r.plant_host
            } else {
                &r.controller_host
            };
            expected_host(d, h).unwrap_or_default() == host
        })
        // a law in its plant's process needs no controller process
        .filter(|r| role == "plant" || !in_plant(&r.id))
        .map(|r| r.id.as_str())
        .collect();
    if ids.is_empty() {
        return None;
    }
    let mut argv = vec![
        bin.to_string(),
        "--fleet".into(),
        fleet.name().to_string(),
        "--robots".into(),
        ids.join(","),
    ];
    if o.one_shot {
        argv.push("--exit-on-stop".into());
    }
    // a plant-sim running laws needs the rights of both (the plant-controller role)
    let runs_laws = role == "plant" && ids.iter().any(|id| in_plant(id));
    let config = if o.per_node {
        // its own certificate and node id (crate::acl names both)
        let kind = match role {
            "plant" => crate::acl::NodeKind::Plant,
            _ => crate::acl::NodeKind::Controller,
        };
        argv.extend(["--node-id".into(), crate::acl::node_id(kind, host)]);
        crate::acl::cn(kind, host, fleet.name())
    } else if runs_laws {
        "plant-controller".into()
    } else {
        role.into()
    };
    argv.extend(zenoh_args(d, o, &config));
    Some(Process { role: bin, argv })
}

/// The coordinator, on the coordinator host, attaching to the nodes the plan starts.
fn coordinator(d: &DeploySettings, o: &PlanOptions, config: &str) -> Process {
    let mut argv = vec![
        "coordinator".to_string(),
        "run".into(),
        o.manifest_path.clone(),
        "--no-spawn".into(),
        "--out".into(),
        o.out.clone(),
    ];
    argv.extend(zenoh_args(d, o, config));
    Process {
        role: "coordinator",
        argv,
    }
}

/// Where a node of a host is expected, for messages naming missing nodes.
pub fn expected_host(d: &DeploySettings, host: &Option<String>) -> Option<String> {
    host.clone().or(d.default_host.clone())
}

/// systemd unit instances of a plan: per host, `(file name, contents)` of the environment
/// files the template units in `deploy/systemd/` read (`/etc/ppc/<instance>.env`), and an
/// `enable.sh` that enables them.
pub fn systemd_files(
    fleet: &str,
    plan: &BTreeMap<String, Vec<Process>>,
) -> BTreeMap<String, Vec<(String, String)>> {
    let mut out = BTreeMap::new();
    for (host, procs) in plan {
        let mut files = Vec::new();
        let mut enable = String::from("#!/bin/sh\n# enable this host's units of fleet ");
        enable += &format!("{fleet}\nset -e\n");
        for p in procs {
            let unit = match p.role {
                "router" => "ppc-zenoh-router",
                "plant-sim" => "ppc-plant-sim",
                "controller" => "ppc-controller",
                _ => "ppc-coordinator",
            };
            let instance = format!("{fleet}-{host}");
            let args: Vec<String> = p.argv[1..].iter().map(|a| shell_quote(a)).collect();
            files.push((
                format!("{unit}-{instance}.env"),
                format!(
                    "# {unit}@{instance}: written by `coordinator plan --systemd`\n\
                     PPC_ARGS=\"{}\"\n",
                    args.join(" ")
                ),
            ));
            enable += &format!(
                "install -m 644 {unit}-{instance}.env /etc/ppc/{unit}-{instance}.env\n\
                 systemctl enable --now {unit}@{instance}.service\n"
            );
        }
        files.push(("enable.sh".into(), enable));
        out.insert(host.clone(), files);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting_keeps_plain_words_and_quotes_the_rest() {
        assert_eq!(shell_quote("tcp/127.0.0.1:7447"), "tcp/127.0.0.1:7447");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(
            shell_quote("connect/timeout_ms:{client:60000}"),
            "'connect/timeout_ms:{client:60000}'"
        );
    }
}
