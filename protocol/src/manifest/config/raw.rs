//! The wire shape of `ppc.RobotConfig/v1`: a flat struct with `law` beside the optional
//! `classic`/`pid`/`mpc` tables and `funnel_v`, and `transform` as a name. [`RobotConfig`]
//! is serialized through it and checked back into its typed form when read.

use serde::{Deserialize, Serialize};

use super::{dof_of, FunnelParams, ResolvedBounds, ResolvedReference, RobotConfig};
use crate::manifest::law::{
    ClassicSpec, ClassicVelocityStage, LawSpec, MpcSpec, PidSpec, TransformSpec,
};
use crate::manifest::types::{ControllerPlacement, LawKind, PerAxis, RobotKind, RunSettings};
use crate::{ClassicParams, Disturbance, MpcParams, PidParams, PlantParams};

/// `ppc.RobotConfig/v1` as it travels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RawRobotConfig {
    id: String,
    kind: RobotKind,
    run: RunSettings,
    law: LawKind,
    transform: String,
    reference: ResolvedReference,
    funnel_x: FunnelParams,
    funnel_v: Option<FunnelParams>,
    v_bar: Vec<f64>,
    tau_bar: Option<Vec<f64>>,
    bounds: ResolvedBounds,
    disturbance: Disturbance,
    plant: PlantParams,
    #[serde(default)]
    classic: Option<ClassicParams>,
    #[serde(default)]
    pid: Option<PidParams>,
    #[serde(default)]
    mpc: Option<MpcParams>,
    x0: Option<Vec<f64>>,
    v0: Option<Vec<f64>>,
    #[serde(default)]
    brake: Option<Vec<f64>>,
    #[serde(default)]
    controller: ControllerPlacement,
}

fn axes(field: &str, v: &PerAxis, n: usize) -> Result<Vec<f64>, String> {
    v.resolve(n)
        .ok_or_else(|| format!("{field}: has {} values, the robot has {n} axes", v.len()))
}

fn needs<'a, T>(field: &str, law: LawKind, v: &'a Option<T>) -> Result<&'a T, String> {
    v.as_ref()
        .ok_or_else(|| format!("{field}: law {law:?} needs it"))
}

impl RawRobotConfig {
    /// The typed law of this config.
    fn law_spec(&self, n: usize) -> Result<LawSpec, String> {
        let law = match self.law {
            LawKind::PpcBounded => self.kind.default_law(),
            l => l,
        };
        Ok(match law {
            LawKind::TwoStage | LawKind::PpcBounded => LawSpec::TwoStage {
                funnel_v: needs("funnel_v", law, &self.funnel_v)?.clone(),
            },
            LawKind::SingleStage => LawSpec::SingleStage,
            LawKind::PpcClassic => {
                let c = needs("classic", law, &self.classic)?;
                let velocity_stage = match self.kind.torque_input() {
                    true => Some(ClassicVelocityStage {
                        k_v: axes("classic.k_v", needs("classic.k_v", law, &c.k_v)?, n)?,
                        funnel_v: needs("funnel_v", law, &self.funnel_v)?.clone(),
                    }),
                    false => None,
                };
                LawSpec::Classic(ClassicSpec {
                    k_x: axes("classic.k_x", &c.k_x, n)?,
                    velocity_stage,
                })
            }
            LawKind::Pid => {
                let p = needs("pid", law, &self.pid)?;
                LawSpec::Pid(PidSpec {
                    kp: axes("pid.kp", &p.kp, n)?,
                    ki: axes("pid.ki", &p.ki, n)?,
                    kd: axes("pid.kd", &p.kd, n)?,
                    u_limit: p
                        .u_limit
                        .as_ref()
                        .map(|u| axes("pid.u_limit", u, n))
                        .transpose()?,
                })
            }
            LawKind::Mpc => {
                let p = needs("mpc", law, &self.mpc)?;
                LawSpec::Mpc(MpcSpec {
                    horizon: p.horizon,
                    q: axes("mpc.q", &p.q, n)?,
                    r: axes("mpc.r", &p.r, n)?,
                    dt: p.dt,
                })
            }
        })
    }
}

impl TryFrom<RawRobotConfig> for RobotConfig {
    type Error = String;

    fn try_from(r: RawRobotConfig) -> Result<Self, String> {
        let law = r.law_spec(dof_of(r.kind, &r.plant))?;
        let transform = r
            .transform
            .parse::<TransformSpec>()
            .map_err(|e| e.to_string())?;
        Ok(RobotConfig {
            id: r.id,
            kind: r.kind,
            run: r.run,
            law,
            transform,
            reference: r.reference,
            funnel_x: r.funnel_x,
            v_bar: r.v_bar,
            tau_bar: r.tau_bar,
            bounds: r.bounds,
            disturbance: r.disturbance,
            plant: r.plant,
            x0: r.x0,
            v0: r.v0,
            brake: r.brake,
            controller: r.controller,
        })
    }
}

fn vector(v: Vec<f64>) -> PerAxis {
    PerAxis::Vector(v)
}

/// The optional tables of the flat form: (funnel_v, classic, pid, mpc).
type Tables = (
    Option<FunnelParams>,
    Option<ClassicParams>,
    Option<PidParams>,
    Option<MpcParams>,
);

fn tables(law: LawSpec) -> Tables {
    match law {
        LawSpec::TwoStage { funnel_v } => (Some(funnel_v), None, None, None),
        LawSpec::SingleStage => (None, None, None, None),
        LawSpec::Classic(c) => {
            let (k_v, funnel_v) = match c.velocity_stage {
                Some(s) => (Some(vector(s.k_v)), Some(s.funnel_v)),
                None => (None, None),
            };
            let classic = ClassicParams {
                k_x: vector(c.k_x),
                k_v,
            };
            (funnel_v, Some(classic), None, None)
        }
        LawSpec::Pid(p) => {
            let pid = PidParams {
                kp: vector(p.kp),
                ki: vector(p.ki),
                kd: vector(p.kd),
                u_limit: p.u_limit.map(vector),
            };
            (None, None, Some(pid), None)
        }
        LawSpec::Mpc(p) => {
            let mpc = MpcParams {
                horizon: p.horizon,
                q: vector(p.q),
                r: vector(p.r),
                dt: p.dt,
            };
            (None, None, None, Some(mpc))
        }
    }
}

impl From<RobotConfig> for RawRobotConfig {
    fn from(c: RobotConfig) -> Self {
        let law = c.law.kind();
        let (funnel_v, classic, pid, mpc) = tables(c.law);
        RawRobotConfig {
            id: c.id,
            kind: c.kind,
            run: c.run,
            law,
            transform: c.transform.to_string(),
            reference: c.reference,
            funnel_x: c.funnel_x,
            funnel_v,
            v_bar: c.v_bar,
            tau_bar: c.tau_bar,
            bounds: c.bounds,
            disturbance: c.disturbance,
            plant: c.plant,
            classic,
            pid,
            mpc,
            x0: c.x0,
            v0: c.v0,
            brake: c.brake,
            controller: c.controller,
        }
    }
}
