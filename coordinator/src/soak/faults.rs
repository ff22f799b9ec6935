//! `faults.jsonl`: the fault schedule as it was applied, one JSON object per line, and which
//! robots each fault concerns ([`Topology`]: the manifest's `[deploy]` hosts as a star whose
//! hub is the coordinator's host).

use std::collections::BTreeSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::SoakError;
use crate::fleet::Fleet;

/// What was done to the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The controller process on `host` was SIGKILLed at start and started again at end.
    ControllerKill,
    /// `host`'s link to the coordinator's host was down from start to end.
    LinkCut,
    /// The coordinator was SIGKILLed at start and started again (attaching) at end.
    CoordinatorRestart,
}

impl FaultKind {
    /// The kind as `faults.jsonl` spells it.
    pub fn as_str(&self) -> &'static str {
        match self {
            FaultKind::ControllerKill => "controller-kill",
            FaultKind::LinkCut => "link-cut",
            FaultKind::CoordinatorRestart => "coordinator-restart",
        }
    }
}

/// One line of `faults.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    /// What was done.
    pub kind: FaultKind,
    /// The host it was done on (a `[deploy]` host).
    pub host: String,
    /// When it began (Unix ns).
    pub start_unix_ns: u64,
    /// When it ended: the process started again, the link up again (Unix ns).
    pub end_unix_ns: u64,
    /// The line of `faults.jsonl` (1-based).
    #[serde(skip_deserializing, default)]
    pub line: usize,
}

/// Where one robot's nodes run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RobotPlace {
    /// Robot id.
    pub robot: String,
    /// Its plant-sim's host.
    pub plant_host: String,
    /// Its controller's host (the plant's when its law runs in the plant's process).
    pub controller_host: String,
    /// Whether its law runs in the plant's process (no controller process to kill).
    pub in_plant: bool,
}

/// The hosts of a run: a star with the coordinator's host as its hub.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Topology {
    /// The coordinator's host.
    pub hub: String,
    /// Every `[deploy]` host.
    pub hosts: BTreeSet<String>,
    /// Every robot, in manifest order.
    pub robots: Vec<RobotPlace>,
}

impl Topology {
    /// The topology of `fleet` (loaded from `path`, named in errors): its `[deploy]` section.
    pub fn of_fleet(fleet: &Fleet, path: &Path) -> Result<Topology, SoakError> {
        let d =
            fleet.manifest.deploy.as_ref().ok_or_else(|| {
                SoakError::file(path, "no [deploy] section: the hosts are unknown")
            })?;
        let mut robots = Vec::new();
        for r in &fleet.manifest.robots {
            let host = |h: &Option<String>, field: &str| {
                crate::plan::expected_host(d, h).ok_or_else(|| {
                    SoakError::file(path, format!("robots[{}].{field}: no host", r.id))
                })
            };
            let in_plant = fleet.robot(&r.id).is_some_and(|c| c.in_plant());
            let plant_host = host(&r.plant_host, "plant_host")?;
            let controller_host = if in_plant {
                plant_host.clone()
            } else {
                host(&r.controller_host, "controller_host")?
            };
            robots.push(RobotPlace {
                robot: r.id.clone(),
                plant_host,
                controller_host,
                in_plant,
            });
        }
        Ok(Topology {
            hub: d.coordinator_host.clone(),
            hosts: d.hosts.keys().cloned().collect(),
            robots,
        })
    }

    /// The robot `id`'s place.
    pub fn robot(&self, id: &str) -> Option<&RobotPlace> {
        self.robots.iter().find(|r| r.robot == id)
    }

    /// The links robot `r`'s control loop crosses: none when plant and controller share a
    /// host; else the link of each of the two hosts that is not the hub.
    pub fn loop_links<'a>(&self, r: &'a RobotPlace) -> Vec<&'a str> {
        if r.plant_host == r.controller_host {
            return Vec::new();
        }
        [r.plant_host.as_str(), r.controller_host.as_str()]
            .into_iter()
            .filter(|h| *h != self.hub)
            .collect()
    }

    /// The robots fault `f` should safe-stop: a controller kill on H, those whose controller
    /// (a separate process) runs on H; a link cut of H, those whose loop crosses H's link;
    /// a coordinator restart, none.
    pub fn stops_expected(&self, f: &Fault) -> Vec<String> {
        let hit = |r: &RobotPlace| match f.kind {
            FaultKind::ControllerKill => !r.in_plant && r.controller_host == f.host,
            FaultKind::LinkCut => self.loop_links(r).contains(&f.host.as_str()),
            FaultKind::CoordinatorRestart => false,
        };
        self.robots
            .iter()
            .filter(|r| hit(r))
            .map(|r| r.robot.clone())
            .collect()
    }

    /// Whether fault `f` explains states of robot `id` missing from the recording: a cut of
    /// its plant's host (not the hub: its states cross that link to the coordinator), or
    /// the coordinator's restart (nobody recorded).
    pub fn explains_gap(&self, f: &Fault, id: &str) -> bool {
        match f.kind {
            FaultKind::ControllerKill => false,
            FaultKind::LinkCut => self
                .robot(id)
                .is_some_and(|r| r.plant_host == f.host && f.host != self.hub),
            FaultKind::CoordinatorRestart => true,
        }
    }
}

/// Parses `faults.jsonl` (`text`, read from `path`): every non-blank line one [`Fault`] on
/// a host of `topo`, ending no earlier than it starts. Errors name the file and line.
pub fn parse_faults(path: &Path, text: &str, topo: &Topology) -> Result<Vec<Fault>, SoakError> {
    let mut faults = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let mut f: Fault = serde_json::from_str(line)
            .map_err(|e| SoakError::line(path, n, format!("not a fault: {e}")))?;
        f.line = n;
        if f.end_unix_ns < f.start_unix_ns {
            return Err(SoakError::line(
                path,
                n,
                format!(
                    "end_unix_ns {} is before start_unix_ns {}",
                    f.end_unix_ns, f.start_unix_ns
                ),
            ));
        }
        if !topo.hosts.contains(&f.host) {
            let known: Vec<&str> = topo.hosts.iter().map(String::as_str).collect();
            return Err(SoakError::line(
                path,
                n,
                format!(
                    "unknown host {:?} (deploy.hosts: {})",
                    f.host,
                    known.join(", ")
                ),
            ));
        }
        faults.push(f);
    }
    faults.sort_by_key(|f| f.start_unix_ns);
    Ok(faults)
}
