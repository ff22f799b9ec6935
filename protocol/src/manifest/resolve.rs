//! From a robot as written ([`RobotDef`]) to its typed config ([`RobotConfig`]), in one
//! pass that checks what it builds: each block of the robot (law, reference, funnels,
//! bounds, plant tables, initial state) is resolved by its own function, which reports every
//! problem by field path and yields the typed value only when there is none. A dimension
//! that does not fit is an issue here, never a placeholder value.

use super::config::{FunnelParams, ResolvedBounds, ResolvedReference, RobotConfig};
use super::law::{ClassicSpec, ClassicVelocityStage, LawSpec, MpcSpec, PidSpec, TransformSpec};
use super::types::{
    BoundsDef, FunnelDef, LawKind, Manifest, PerAxis, ReferenceDef, RobotDef, RobotKind,
};
use std::collections::BTreeSet;

use super::validate::{check_fleet, check_id, finite, robot_path, Issues, ManifestIssue};
use crate::{JointSinusoid, PlantParams};

/// The manifest resolved: every robot's typed config, in manifest order, or every problem
/// of the fleet and its robots, by field path.
pub fn fleet(m: &Manifest) -> Result<Vec<RobotConfig>, Vec<ManifestIssue>> {
    let mut is = Issues::default();
    check_fleet(&mut is, m);
    let mut seen = BTreeSet::new();
    let mut robots = Vec::new();
    for (i, r) in m.robots.iter().enumerate() {
        check_id(&mut is, &mut seen, i, r);
        robots.extend(robot(&mut is, m, &robot_path(i, r), r));
    }
    match is.0.is_empty() {
        true => Ok(robots),
        false => Err(is.0),
    }
}

/// The values of `v` for `n` axes, or an issue at `path`.
pub(crate) fn axes(is: &mut Issues, path: &str, v: &PerAxis, n: usize) -> Option<Vec<f64>> {
    let r = v.resolve(n);
    if r.is_none() {
        is.push(
            path,
            format!("has {} values; give one, or {n} (one per axis)", v.len()),
        );
    }
    r
}

/// [`axes`] of an optional value (`Some(None)` when absent, `None` on an issue).
fn opt_axes(
    is: &mut Issues,
    path: &str,
    v: &Option<PerAxis>,
    n: usize,
) -> Option<Option<Vec<f64>>> {
    match v {
        None => Some(None),
        Some(v) => axes(is, path, v, n).map(Some),
    }
}

fn funnel(is: &mut Issues, path: &str, f: &FunnelDef, n: usize) -> Option<FunnelParams> {
    let p = axes(is, &format!("{path}.p"), &f.p, n);
    let q = axes(is, &format!("{path}.q"), &f.q, n);
    let mu = axes(is, &format!("{path}.mu"), &f.mu, n);
    Some(FunnelParams {
        p: p?,
        q: q?,
        mu: mu?,
    })
}

/// Robot `r` (path prefix `rp`) resolved against manifest `m`; `None` when it has issues.
pub(crate) fn robot(is: &mut Issues, m: &Manifest, rp: &str, r: &RobotDef) -> Option<RobotConfig> {
    let before = is.0.len();
    let n = r.dof();
    let law = law(is, rp, r, n);
    let transform = transform(is, rp, r);
    let plant = plant(is, rp, r);
    let reference = plant.as_ref().and_then(|p| reference(is, m, rp, r, n, p));
    check_angles(is, rp, r);
    let funnel_x = funnel(is, &format!("{rp}.funnel_x"), &r.funnel_x, n);
    let v_bar = axes(is, &format!("{rp}.v_bar"), &r.v_bar, n);
    let bounds = bounds(is, rp, r, n);
    let tau_bar = tau_bar(is, rp, r, n);
    check_plant_tables(is, rp, r);
    check_initial_state(is, rp, r, n);
    check_payload(is, rp, r, n);
    if let Err(e) = r.disturbance.validate(n) {
        is.push(format!("{rp}.{}", e.field), e.reason);
    }
    if is.0.len() > before {
        return None;
    }
    Some(RobotConfig {
        id: r.id.clone(),
        kind: r.kind,
        run: m.run.clone(),
        law: law?,
        transform: transform?,
        reference: reference?,
        funnel_x: funnel_x?,
        v_bar: v_bar?,
        tau_bar: tau_bar?,
        bounds: bounds?,
        disturbance: r.disturbance.clone(),
        plant: plant?,
        x0: r.x0.clone(),
        v0: r.v0.clone(),
        brake: r.brake.clone(),
        controller: r.controller.unwrap_or(m.run.controller),
    })
}

fn transform(is: &mut Issues, rp: &str, r: &RobotDef) -> Option<TransformSpec> {
    match r.transform.parse() {
        Ok(t) => Some(t),
        Err(e) => {
            is.push(format!("{rp}.transform"), e.to_string());
            None
        }
    }
}

/// The law and what it needs: a law that fits the robot's input, its own table and no
/// other's, a velocity funnel exactly for the two-stage forms.
fn law(is: &mut Issues, rp: &str, r: &RobotDef, n: usize) -> Option<LawSpec> {
    let law = r.resolved_law();
    check_law_fits_input(is, rp, r.kind, law);
    check_law_tables(is, rp, r, law);
    let classic = r.classic.as_ref().and_then(|c| classic(is, rp, r, c, n));
    let pid = r.pid.as_ref().and_then(|p| pid(is, rp, p, n));
    let mpc = r.mpc.as_ref().and_then(|p| mpc(is, rp, p, n));
    let funnel_v = funnel_v(is, rp, r, law, n);
    match law {
        LawKind::TwoStage => Some(LawSpec::TwoStage {
            funnel_v: funnel_v??,
        }),
        // `resolved_law` turns ppc-bounded into one of the two paper laws
        LawKind::SingleStage | LawKind::PpcBounded => Some(LawSpec::SingleStage),
        LawKind::PpcClassic => {
            let (k_x, k_v) = classic?;
            let velocity_stage = match r.kind.torque_input() {
                true => Some(ClassicVelocityStage {
                    k_v: k_v?,
                    funnel_v: funnel_v??,
                }),
                false => None,
            };
            Some(LawSpec::Classic(ClassicSpec {
                k_x,
                velocity_stage,
            }))
        }
        LawKind::Pid => pid.map(LawSpec::Pid),
        LawKind::Mpc => mpc.map(LawSpec::Mpc),
    }
}

fn check_law_fits_input(is: &mut Issues, rp: &str, kind: RobotKind, law: LawKind) {
    match (kind, law) {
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
}

fn check_law_tables(is: &mut Issues, rp: &str, r: &RobotDef, law: LawKind) {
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
}

/// Classic PPC's k_x and, on a torque-input robot, k_v.
fn classic(
    is: &mut Issues,
    rp: &str,
    r: &RobotDef,
    c: &crate::ClassicParams,
    n: usize,
) -> Option<(Vec<f64>, Option<Vec<f64>>)> {
    let k_x = axes(is, &format!("{rp}.classic.k_x"), &c.k_x, n);
    let k_v = match (&c.k_v, r.kind.torque_input()) {
        (Some(k), _) => Some(axes(is, &format!("{rp}.classic.k_v"), k, n)?),
        (None, true) => {
            is.push(
                format!("{rp}.classic.k_v"),
                "classic PPC on a torque-input robot has a velocity stage: give k_v",
            );
            return None;
        }
        (None, false) => None,
    };
    Some((k_x?, k_v))
}

fn pid(is: &mut Issues, rp: &str, p: &crate::PidParams, n: usize) -> Option<PidSpec> {
    let kp = axes(is, &format!("{rp}.pid.kp"), &p.kp, n);
    let ki = axes(is, &format!("{rp}.pid.ki"), &p.ki, n);
    let kd = axes(is, &format!("{rp}.pid.kd"), &p.kd, n);
    let u_limit = opt_axes(is, &format!("{rp}.pid.u_limit"), &p.u_limit, n);
    Some(PidSpec {
        kp: kp?,
        ki: ki?,
        kd: kd?,
        u_limit: u_limit?,
    })
}

fn mpc(is: &mut Issues, rp: &str, p: &crate::MpcParams, n: usize) -> Option<MpcSpec> {
    let q = axes(is, &format!("{rp}.mpc.q"), &p.q, n);
    let r = axes(is, &format!("{rp}.mpc.r"), &p.r, n);
    Some(MpcSpec {
        horizon: p.horizon,
        q: q?,
        r: r?,
        dt: p.dt,
    })
}

/// ρ_v: required by the two-stage forms (two-stage, classic PPC on a torque robot),
/// refused elsewhere. `Some(None)`: none, rightly.
fn funnel_v(
    is: &mut Issues,
    rp: &str,
    r: &RobotDef,
    law: LawKind,
    n: usize,
) -> Option<Option<FunnelParams>> {
    let two_stage_form =
        law == LawKind::TwoStage || (law == LawKind::PpcClassic && r.kind.torque_input());
    match (&r.funnel_v, two_stage_form) {
        (None, true) => {
            is.push(
                format!("{rp}.funnel_v"),
                "a two-stage law needs a velocity funnel",
            );
            None
        }
        (Some(fv), true) => funnel(is, &format!("{rp}.funnel_v"), fv, n).map(Some),
        (Some(_), false) => {
            is.push(
                format!("{rp}.funnel_v"),
                format!("the {law:?} law on this robot has no velocity funnel"),
            );
            None
        }
        (None, false) => Some(None),
    }
}

/// The plant's parameters: the kind's table, or its defaults (a URDF arm needs its table).
fn plant(is: &mut Issues, rp: &str, r: &RobotDef) -> Option<PlantParams> {
    Some(match r.kind {
        RobotKind::Scara2 => PlantParams::Scara2(r.scara.clone().unwrap_or_default()),
        RobotKind::Omni => PlantParams::Omni(r.omni.clone().unwrap_or_default()),
        RobotKind::Panda => PlantParams::Panda(r.panda.clone().unwrap_or_default()),
        RobotKind::OmniDynamic => {
            PlantParams::OmniDynamic(r.omni_dynamic.clone().unwrap_or_default())
        }
        RobotKind::Urdf => match &r.urdf {
            Some(u) => PlantParams::Urdf(u.clone()),
            None => {
                is.push(
                    format!("{rp}.urdf"),
                    "a urdf robot needs its [robots.urdf] table (path = the URDF file)",
                );
                return None;
            }
        },
    })
}

/// The robot's own reference: the shared one, checked against the robot, with the robot's
/// offset and phase applied.
fn reference(
    is: &mut Issues,
    m: &Manifest,
    rp: &str,
    r: &RobotDef,
    n: usize,
    plant: &PlantParams,
) -> Option<ResolvedReference> {
    let Some(def) = m.references.get(&r.reference) else {
        let known: Vec<_> = m.references.keys().map(String::as_str).collect();
        is.push(
            format!("{rp}.reference"),
            format!(
                "unknown reference {:?} (known: {})",
                r.reference,
                known.join(", ")
            ),
        );
        return None;
    };
    match def {
        ReferenceDef::JointSinusoid(js) => joint_reference(is, rp, r, n, js),
        ReferenceDef::Streamed { dim, timeout } => streamed_reference(is, rp, r, n, *dim, *timeout),
        ReferenceDef::Task(path) => task_reference(is, rp, r, path, plant),
    }
}

fn joint_reference(
    is: &mut Issues,
    rp: &str,
    r: &RobotDef,
    n: usize,
    js: &JointSinusoid,
) -> Option<ResolvedReference> {
    let before = is.0.len();
    if js.offset.len() != n {
        is.push(
            format!("{rp}.reference"),
            format!(
                "{:?} has {} axes, a {:?} has {n}",
                r.reference,
                js.offset.len(),
                r.kind
            ),
        );
    }
    if let Some(off) = r.offset.as_ref().filter(|off| off.len() != n) {
        is.push(
            format!("{rp}.offset"),
            format!("a joint-space offset has {n} values, not {}", off.len()),
        );
    }
    if is.0.len() > before {
        return None;
    }
    let mut js = js.clone();
    if js.phase.is_empty() {
        js.phase = vec![0.0; js.offset.len()];
    }
    if let Some(off) = &r.offset {
        js.offset.iter_mut().zip(off).for_each(|(o, d)| *o += d);
    }
    js.phase.iter_mut().for_each(|p| *p += r.phase);
    Some(ResolvedReference::Joint(js))
}

fn streamed_reference(
    is: &mut Issues,
    rp: &str,
    r: &RobotDef,
    n: usize,
    dim: usize,
    timeout: f64,
) -> Option<ResolvedReference> {
    let before = is.0.len();
    if dim != n {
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
    (is.0.len() == before).then(|| ResolvedReference::Streamed {
        name: r.reference.clone(),
        dim,
        timeout,
    })
}

fn task_reference(
    is: &mut Issues,
    rp: &str,
    r: &RobotDef,
    path: &crate::TaskPath,
    plant: &PlantParams,
) -> Option<ResolvedReference> {
    if matches!(r.kind, RobotKind::Panda | RobotKind::Urdf) {
        is.push(format!("{rp}.reference"), format!("{:?} is a task-space path; a {:?} arm tracks joint-space references (type = \"joint-sinusoid\")", r.reference, r.kind));
        return None;
    }
    let off = match r.offset.as_deref() {
        None => [0.0; 2],
        Some(&[x, y]) => [x, y],
        Some(o) => {
            is.push(
                format!("{rp}.offset"),
                format!("a task-space offset has 2 values, not {}", o.len()),
            );
            return None;
        }
    };
    let path = path.shifted(off, r.phase);
    Some(match plant {
        PlantParams::Scara2(p) => ResolvedReference::ScaraIk {
            path,
            l1: p.l,
            l2: p.l,
            elbow: r.elbow,
        },
        _ => ResolvedReference::PlanarPose {
            path,
            heading: r.heading,
            heading_rate: r.heading_rate,
        },
    })
}

fn check_angles(is: &mut Issues, rp: &str, r: &RobotDef) {
    for (f, v) in [
        ("phase", r.phase),
        ("heading", r.heading),
        ("heading_rate", r.heading_rate),
    ] {
        if !v.is_finite() {
            is.push(format!("{rp}.{f}"), format!("{v} is not finite"));
        }
    }
}

/// The feasibility bounds; the two-stage report needs m̲, m̲_i and V_M.
fn bounds(is: &mut Issues, rp: &str, r: &RobotDef, n: usize) -> Option<ResolvedBounds> {
    let b: &BoundsDef = &r.bounds;
    let path = |f: &str| format!("{rp}.bounds.{f}");
    if r.resolved_law() == LawKind::TwoStage {
        for (f, v) in [("m_lower", &b.m_lower), ("m_i", &b.m_i), ("v_m", &b.v_m)] {
            if v.is_none() {
                is.push(path(f), "the two-stage feasibility report needs it");
            }
        }
    }
    let d_bar = axes(is, &path("d_bar"), &b.d_bar, n);
    let a_r = opt_axes(is, &path("a_r"), &b.a_r, n);
    let v_r_bar = opt_axes(is, &path("v_r_bar"), &b.v_r_bar, n);
    let m_lower = opt_axes(is, &path("m_lower"), &b.m_lower, n);
    let m_i = opt_axes(is, &path("m_i"), &b.m_i, n);
    let v_m = opt_axes(is, &path("v_m"), &b.v_m, n);
    Some(ResolvedBounds {
        m_lower: m_lower?,
        m_i: m_i?,
        v_m: v_m?,
        d_bar: d_bar?,
        a_r: a_r?,
        v_r_bar: v_r_bar?,
    })
}

/// τ̄: required on a torque-input robot, refused on a velocity-input one.
fn tau_bar(is: &mut Issues, rp: &str, r: &RobotDef, n: usize) -> Option<Option<Vec<f64>>> {
    let path = format!("{rp}.tau_bar");
    match (&r.tau_bar, r.kind.torque_input()) {
        (None, true) => {
            is.push(path, "a torque-input robot's law needs a torque bound");
            None
        }
        (Some(t), true) => axes(is, &path, t, n).map(Some),
        (Some(_), false) => {
            is.push(path, "a velocity-input robot has no torque bound");
            None
        }
        (None, false) => Some(None),
    }
}

/// No parameter table of another kind.
fn check_plant_tables(is: &mut Issues, rp: &str, r: &RobotDef) {
    let tables = [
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
    for (table, present, kind) in tables {
        if present && r.kind != kind {
            is.push(
                format!("{rp}.{table}"),
                format!("{table} parameters on a {:?} robot", r.kind),
            );
        }
    }
}

/// x0, v0 and the brake gains: one finite value per axis (gains >= 0).
fn check_initial_state(is: &mut Issues, rp: &str, r: &RobotDef, n: usize) {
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
}

fn check_payload(is: &mut Issues, rp: &str, r: &RobotDef, n: usize) {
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
}

#[cfg(test)]
mod tests;
