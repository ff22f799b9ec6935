//! Structural validation of a manifest, reporting every problem at once.

use std::collections::BTreeSet;
use std::fmt;

use super::types::{LawKind, Manifest, PerAxis, ReferenceDef, RobotDef, RobotKind};
use crate::keys::check_chunk;
use crate::messages::Mode;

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

fn finite(issues: &mut Issues, path: &str, vals: &[f64]) {
    if let Some((k, v)) = vals.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        issues.push(format!("{path}[{k}]"), format!("{v} is not finite"));
    }
}

fn per_axis(issues: &mut Issues, path: &str, v: &PerAxis, n: usize) {
    if v.resolve(n).is_none() {
        issues.push(
            path,
            format!("has {} values; give one, or {n} (one per axis)", v.len()),
        );
    }
}

/// Checks names, kinds, references, dimensions and the presence of what each law needs.
/// Numeric rules of the law and plant parameters are checked by their builders.
pub fn validate(m: &Manifest) -> Vec<ManifestIssue> {
    let mut is = Issues::default();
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
        let in_plant =
            r.controller.unwrap_or(m.run.controller) == super::types::ControllerPlacement::InPlant;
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
    let run = &m.run;
    if let Err(e) = check_chunk("run.name", &run.name) {
        is.push("run.name", e.reason);
    }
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
    if run.substeps == 0 {
        is.push("run.substeps", "must be >= 1");
    }
    if run.telemetry_every == 0 {
        is.push("run.telemetry_every", "must be >= 1");
    }
    if run.watchdog_ticks == 0 {
        is.push("run.watchdog_ticks", "must be >= 1");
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
    for (name, r) in &m.references {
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
            ReferenceDef::JointSinusoid {
                offset,
                amplitude,
                omega,
                phase,
            } => {
                let n = offset.len();
                if n == 0 {
                    is.push(format!("{path}.offset"), "must have at least one axis");
                }
                for (f, v) in [("amplitude", amplitude), ("omega", omega)] {
                    if v.len() != n {
                        is.push(
                            format!("{path}.{f}"),
                            format!("has {} values, offset has {n}", v.len()),
                        );
                    }
                }
                if !phase.is_empty() && phase.len() != n {
                    is.push(
                        format!("{path}.phase"),
                        format!("has {} values, offset has {n}", phase.len()),
                    );
                }
                for (f, v) in [
                    ("offset", offset),
                    ("amplitude", amplitude),
                    ("omega", omega),
                    ("phase", phase),
                ] {
                    finite(&mut is, &format!("{path}.{f}"), v);
                }
            }
            other => {
                if let Some(p) = other.task_path() {
                    if !p.is_finite() {
                        is.push(&path, "has a non-finite parameter");
                    }
                }
            }
        }
    }
    if m.robots.is_empty() {
        is.push("robots", "the fleet has no robots");
    }
    let mut seen = BTreeSet::new();
    for (i, r) in m.robots.iter().enumerate() {
        let rp = robot_path(i, r);
        if let Err(e) = check_chunk("id", &r.id) {
            is.push(format!("robots[{i}].id"), e.reason);
        }
        if !seen.insert(r.id.as_str()) {
            is.push(format!("{rp}.id"), format!("duplicate id {:?}", r.id));
        }
        validate_robot(&mut is, m, &rp, r);
    }
    is.0
}

fn validate_robot(is: &mut Issues, m: &Manifest, rp: &str, r: &RobotDef) {
    let n = r.dof();
    let law = r.resolved_law();
    match (r.kind, law) {
        (k, LawKind::SingleStage) if k.torque_input() => is.push(
            format!("{rp}.law"),
            format!("single-stage needs a velocity-input robot; a {k:?} takes torques"),
        ),
        (RobotKind::Omni, LawKind::TwoStage) => is.push(
            format!("{rp}.law"),
            "two-stage needs a torque-input robot; omni takes velocities",
        ),
        (k, LawKind::Mpc) if k.torque_input() => is.push(
            format!("{rp}.law"),
            format!("mpc is built for velocity-input robots (its model is the integrator x⁺ = x + dt u); a {k:?} takes torques"),
        ),
        _ => {}
    }
    for (table, present, needed) in [
        ("classic", r.classic.is_some(), LawKind::PpcClassic),
        ("pid", r.pid.is_some(), LawKind::Pid),
        ("mpc", r.mpc.is_some(), LawKind::Mpc),
    ] {
        if law == needed && !present {
            is.push(
                format!("{rp}.{table}"),
                format!("law = {:?} needs its [robots.{table}] parameters", law),
            );
        }
        if present && law != needed {
            is.push(
                format!("{rp}.{table}"),
                format!("{table} parameters on a robot whose law is {law:?}"),
            );
        }
    }
    if let Some(c) = &r.classic {
        per_axis(is, &format!("{rp}.classic.k_x"), &c.k_x, n);
        match (&c.k_v, r.kind.torque_input()) {
            (Some(k), _) => per_axis(is, &format!("{rp}.classic.k_v"), k, n),
            (None, true) => is.push(
                format!("{rp}.classic.k_v"),
                "classic PPC on a torque-input robot has a velocity stage: give k_v",
            ),
            _ => {}
        }
    }
    if let Some(p) = &r.pid {
        for (f, v) in [("kp", &p.kp), ("ki", &p.ki), ("kd", &p.kd)] {
            per_axis(is, &format!("{rp}.pid.{f}"), v, n);
        }
        if let Some(u) = &p.u_limit {
            per_axis(is, &format!("{rp}.pid.u_limit"), u, n);
        }
    }
    if let Some(m) = &r.mpc {
        per_axis(is, &format!("{rp}.mpc.q"), &m.q, n);
        per_axis(is, &format!("{rp}.mpc.r"), &m.r, n);
    }
    match m.references.get(&r.reference) {
        None => {
            let known: Vec<_> = m.references.keys().map(String::as_str).collect();
            is.push(
                format!("{rp}.reference"),
                format!(
                    "unknown reference {:?} (known: {})",
                    r.reference,
                    known.join(", ")
                ),
            );
        }
        Some(ReferenceDef::JointSinusoid { offset, .. }) if offset.len() != n => {
            is.push(
                format!("{rp}.reference"),
                format!(
                    "{:?} has {} axes, a {:?} has {n}",
                    r.reference,
                    offset.len(),
                    r.kind
                ),
            );
        }
        Some(ReferenceDef::Streamed { dim, .. }) => {
            if *dim != n {
                is.push(
                    format!("{rp}.reference"),
                    format!("{:?} has {dim} axes, a {:?} has {n}", r.reference, r.kind),
                );
            }
            if r.x0.is_none() {
                is.push(
                    format!("{rp}.x0"),
                    "a robot on a streamed reference needs an explicit x0",
                );
            }
        }
        Some(def)
            if matches!(r.kind, RobotKind::Panda | RobotKind::Urdf)
                && def.task_path().is_some() =>
        {
            is.push(format!("{rp}.reference"), format!("{:?} is a task-space path; a {:?} arm tracks joint-space references (type = \"joint-sinusoid\")", r.reference, r.kind));
        }
        Some(def) => {
            if let (Some(off), Some(_)) = (&r.offset, def.task_path()) {
                if off.len() != 2 {
                    is.push(
                        format!("{rp}.offset"),
                        format!("a task-space offset has 2 values, not {}", off.len()),
                    );
                }
            }
        }
    }
    if let (Some(off), Some(ReferenceDef::JointSinusoid { .. })) =
        (&r.offset, m.references.get(&r.reference))
    {
        if off.len() != n {
            is.push(
                format!("{rp}.offset"),
                format!("a joint-space offset has {n} values, not {}", off.len()),
            );
        }
    }
    for (f, v) in [
        ("phase", r.phase),
        ("heading", r.heading),
        ("heading_rate", r.heading_rate),
    ] {
        if !v.is_finite() {
            is.push(format!("{rp}.{f}"), format!("{v} is not finite"));
        }
    }
    for (f, d) in [
        ("p", &r.funnel_x.p),
        ("q", &r.funnel_x.q),
        ("mu", &r.funnel_x.mu),
    ] {
        per_axis(is, &format!("{rp}.funnel_x.{f}"), d, n);
    }
    per_axis(is, &format!("{rp}.v_bar"), &r.v_bar, n);
    per_axis(is, &format!("{rp}.bounds.d_bar"), &r.bounds.d_bar, n);
    for (f, v) in [("a_r", &r.bounds.a_r), ("v_r_bar", &r.bounds.v_r_bar)] {
        if let Some(v) = v {
            per_axis(is, &format!("{rp}.bounds.{f}"), v, n);
        }
    }
    // what each law needs: a velocity funnel for the two-stage forms, τ̄ on torque robots
    let two_stage_form =
        law == LawKind::TwoStage || (law == LawKind::PpcClassic && r.kind.torque_input());
    if two_stage_form {
        match &r.funnel_v {
            None => is.push(
                format!("{rp}.funnel_v"),
                "a two-stage law needs a velocity funnel",
            ),
            Some(fv) => {
                for (f, d) in [("p", &fv.p), ("q", &fv.q), ("mu", &fv.mu)] {
                    per_axis(is, &format!("{rp}.funnel_v.{f}"), d, n);
                }
            }
        }
    } else if r.funnel_v.is_some() {
        is.push(
            format!("{rp}.funnel_v"),
            format!("the {law:?} law on this robot has no velocity funnel"),
        );
    }
    if r.kind.torque_input() {
        match &r.tau_bar {
            None => is.push(
                format!("{rp}.tau_bar"),
                "a torque-input robot's law needs a torque bound",
            ),
            Some(t) => per_axis(is, &format!("{rp}.tau_bar"), t, n),
        }
    } else if r.tau_bar.is_some() {
        is.push(
            format!("{rp}.tau_bar"),
            "a velocity-input robot has no torque bound",
        );
    }
    if law == LawKind::TwoStage {
        for (f, v) in [
            ("m_lower", &r.bounds.m_lower),
            ("m_i", &r.bounds.m_i),
            ("v_m", &r.bounds.v_m),
        ] {
            match v {
                None => is.push(
                    format!("{rp}.bounds.{f}"),
                    "the two-stage feasibility report needs it",
                ),
                Some(v) => per_axis(is, &format!("{rp}.bounds.{f}"), v, n),
            }
        }
    }
    let stray = [
        ("scara", r.scara.is_some(), RobotKind::Scara2),
        ("omni", r.omni.is_some(), RobotKind::Omni),
        ("panda", r.panda.is_some(), RobotKind::Panda),
        (
            "omni_dynamic",
            r.omni_dynamic.is_some(),
            RobotKind::OmniDynamic,
        ),
        ("urdf", r.urdf.is_some(), RobotKind::Urdf),
    ];
    for (table, present, kind) in stray {
        if present && r.kind != kind {
            is.push(
                format!("{rp}.{table}"),
                format!("{table} parameters on a {:?} robot", r.kind),
            );
        }
    }
    if let Some(k) = &r.brake {
        if k.iter().any(|k| !(k.is_finite() && *k >= 0.0)) {
            is.push(format!("{rp}.brake"), "gains must be finite and >= 0");
        }
    }
    for (f, v) in [("x0", &r.x0), ("v0", &r.v0), ("brake", &r.brake)] {
        if let Some(v) = v {
            if v.len() != n {
                is.push(
                    format!("{rp}.{f}"),
                    format!("has {} values, a {:?} has {n}", v.len(), r.kind),
                );
            }
            finite(is, &format!("{rp}.{f}"), v);
        }
    }
    if let Some(p) = r.panda.as_ref().and_then(|p| p.payload.as_ref()) {
        let ok = p.link < n
            && p.mass.is_finite()
            && p.mass >= 0.0
            && p.at.is_finite()
            && p.com.iter().all(|c| c.is_finite());
        if !ok {
            is.push(
                format!("{rp}.panda.payload"),
                format!("link must be < {n}, mass finite and >= 0, at and com finite"),
            );
        }
    }
    if let Err(e) = r.disturbance.validate(n) {
        is.push(format!("{rp}.{}", e.field), e.reason);
    }
}
