//! Structural validation of a manifest, reporting every problem at once: the issue types,
//! and the fleet-level checks (`[deploy]`, `[run]`, `[references]`, robot ids); each robot's
//! own blocks are checked as they are resolved, in [`super::resolve`].

use std::collections::BTreeSet;
use std::fmt;

use super::types::{ControllerPlacement, Manifest, ReferenceDef, RobotDef, RunSettings};
use crate::keys::check_chunk;
use crate::messages::Mode;
use crate::JointSinusoid;

/// One problem, located by its path in the manifest (`robots[1] (scara-2).funnel_x.q`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ManifestIssue {
    /// Where.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ManifestIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

/// Every problem found in a manifest (never empty).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ManifestError {
    /// The file or source the manifest came from.
    pub source_name: String,
    /// The problems.
    pub issues: Vec<ManifestIssue>,
}

impl fmt::Display for ManifestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: {} problem(s) in the manifest:",
            self.source_name,
            self.issues.len()
        )?;
        for i in &self.issues {
            writeln!(f, "  - {i}")?;
        }
        Ok(())
    }
}

/// Collects issues.
#[derive(Debug, Default)]
pub struct Issues(pub Vec<ManifestIssue>);

impl Issues {
    /// Adds one.
    pub fn push(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.0.push(ManifestIssue {
            path: path.into(),
            message: message.into(),
        });
    }
}

/// The path prefix of robot `i`.
pub fn robot_path(i: usize, r: &RobotDef) -> String {
    format!("robots[{i}] ({})", r.id)
}

pub(crate) fn finite(issues: &mut Issues, path: &str, vals: &[f64]) {
    if let Some((k, v)) = vals.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        issues.push(format!("{path}[{k}]"), format!("{v} is not finite"));
    }
}

/// Checks names, kinds, references, dimensions and the presence of what each law needs.
/// Numeric rules of the law and plant parameters are checked by their builders.
pub fn validate(m: &Manifest) -> Vec<ManifestIssue> {
    super::resolve::fleet(m).err().unwrap_or_default()
}

/// The fleet-level checks: hosts, placement, `[run]`, the shared references, a robot at all.
pub(crate) fn check_fleet(is: &mut Issues, m: &Manifest) {
    check_deploy(is, m);
    check_run(is, &m.run);
    for (name, r) in &m.references {
        check_reference(is, name, r);
    }
    if m.robots.is_empty() {
        is.push("robots", "the fleet has no robots");
    }
}

/// The robot's id: a key-expression chunk, unique in the fleet (`seen` so far).
pub(crate) fn check_id<'a>(
    is: &mut Issues,
    seen: &mut BTreeSet<&'a str>,
    i: usize,
    r: &'a RobotDef,
) {
    if let Err(e) = check_chunk("id", &r.id) {
        is.push(format!("robots[{i}].id"), e.reason);
    }
    if !seen.insert(r.id.as_str()) {
        is.push(
            format!("{}.id", robot_path(i, r)),
            format!("duplicate id {:?}", r.id),
        );
    }
}

/// `[deploy]` and the robots' hosts and placement.
fn check_deploy(is: &mut Issues, m: &Manifest) {
    if let Some(d) = &m.deploy {
        let robots: Vec<(String, Option<String>, Option<String>)> = m
            .robots
            .iter()
            .map(|r| {
                (
                    r.id.clone(),
                    r.plant_host.clone(),
                    r.controller_host.clone(),
                )
            })
            .collect();
        for (path, msg) in d.issues(&robots) {
            is.push(path, msg);
        }
    }
    for (i, r) in m.robots.iter().enumerate() {
        let in_plant = r.controller.unwrap_or(m.run.controller) == ControllerPlacement::InPlant;
        if in_plant && r.controller_host.is_some() && r.controller_host != r.plant_host {
            is.push(
                format!("robots[{i}] ({}).controller_host", r.id),
                "the law runs in its plant's process (controller = \"in-plant\"): no controller host to set",
            );
        }
    }
    if m.deploy.is_none() {
        for (i, r) in m.robots.iter().enumerate() {
            if r.plant_host.is_some() || r.controller_host.is_some() {
                is.push(
                    format!("robots[{i}]"),
                    "plant_host/controller_host need a [deploy] section naming the hosts",
                );
            }
        }
    }
}

/// `[run]`: the fleet name, the clock, the counts and shares.
fn check_run(is: &mut Issues, run: &RunSettings) {
    if let Err(e) = check_chunk("run.name", &run.name) {
        is.push("run.name", e.reason);
    }
    check_clock(is, run);
    for (f, v) in [
        ("run.substeps", run.substeps as u64),
        ("run.telemetry_every", run.telemetry_every),
        ("run.watchdog_ticks", run.watchdog_ticks),
    ] {
        if v == 0 {
            is.push(f, "must be >= 1");
        }
    }
    if !(run.lockstep_timeout.is_finite() && run.lockstep_timeout > 0.0) {
        is.push(
            "run.lockstep_timeout",
            "must be finite and > 0 (wall seconds)",
        );
    }
    if !(run.miss_budget.is_finite() && (0.0..=1.0).contains(&run.miss_budget)) {
        is.push(
            "run.miss_budget",
            format!("{} must be a share in [0, 1]", run.miss_budget),
        );
    }
    if run.stale_periods == 0 {
        is.push("run.stale_periods", "must be >= 1");
    }
    if run.mode == Mode::Realtime && run.dt < 1e-4 {
        is.push(
            "run.dt",
            format!("{} s is below the 100 µs realtime mode can tick", run.dt),
        );
    }
}

/// `run.duration` and `run.dt`.
fn check_clock(is: &mut Issues, run: &RunSettings) {
    if !(run.duration.is_finite() && run.duration > 0.0) {
        is.push(
            "run.duration",
            format!("{} must be finite and > 0", run.duration),
        );
    }
    if !(run.dt.is_finite() && run.dt > 0.0) {
        is.push("run.dt", format!("{} must be finite and > 0", run.dt));
    } else if run.duration.is_finite() && run.dt > run.duration {
        is.push(
            "run.dt",
            format!("{} is longer than run.duration = {}", run.dt, run.duration),
        );
    }
}

/// `[references.<name>]`.
fn check_reference(is: &mut Issues, name: &str, r: &ReferenceDef) {
    let path = format!("references.{name}");
    if let Err(e) = check_chunk(&path, name) {
        is.push(&path, e.reason);
    }
    match r {
        ReferenceDef::Streamed { dim, timeout } => {
            if *dim == 0 {
                is.push(format!("{path}.dim"), "must be >= 1");
            }
            if !(timeout.is_finite() && *timeout > 0.0) {
                is.push(
                    format!("{path}.timeout"),
                    format!("{timeout} must be finite and > 0"),
                );
            }
        }
        ReferenceDef::JointSinusoid(js) => check_joint_sinusoid(is, &path, js),
        ReferenceDef::Task(p) => {
            if !p.is_finite() {
                is.push(&path, "has a non-finite parameter");
            }
        }
    }
}

fn check_joint_sinusoid(is: &mut Issues, path: &str, js: &JointSinusoid) {
    let n = js.offset.len();
    if n == 0 {
        is.push(format!("{path}.offset"), "must have at least one axis");
    }
    for (f, v) in [("amplitude", &js.amplitude), ("omega", &js.omega)] {
        if v.len() != n {
            is.push(
                format!("{path}.{f}"),
                format!("has {} values, offset has {n}", v.len()),
            );
        }
    }
    if !js.phase.is_empty() && js.phase.len() != n {
        is.push(
            format!("{path}.phase"),
            format!("has {} values, offset has {n}", js.phase.len()),
        );
    }
    for (f, v) in [
        ("offset", &js.offset),
        ("amplitude", &js.amplitude),
        ("omega", &js.omega),
        ("phase", &js.phase),
    ] {
        finite(is, &format!("{path}.{f}"), v);
    }
}
