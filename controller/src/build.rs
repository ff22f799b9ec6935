//! Laws and feasibility reports from a robot's resolved configuration.

use protocol::manifest::LawKind;
use protocol::{RobotConfig, RobotKind};

use crate::error::ParamError;
use crate::feasibility::{
    single_stage_report, two_stage_report, FeasibilityReport, ModelBounds, TwoStageFeasibilityInput,
};
use crate::{
    BoundedTransform, ClassicPpcLaw, Frame, Funnel, Law, MpcLaw, PidLaw, SingleStageLaw,
    TwoStageLaw,
};

fn funnel(stage: &str, f: &protocol::manifest::FunnelParams) -> Result<Funnel, ParamError> {
    Funnel::new(stage, &f.p, &f.q, &f.mu).map_err(|e| rename_funnel(e, stage))
}

/// `q_x[1]` → `funnel_x.q[1]`, the manifest's spelling.
fn rename_funnel(mut e: ParamError, stage: &str) -> ParamError {
    let suffix = format!("_{stage}");
    if let Some((name, rest)) = e.field.split_once('[') {
        if let Some(base) = name.strip_suffix(&suffix) {
            e.field = format!("funnel_{stage}.{base}[{rest}");
        }
    } else if let Some(base) = e.field.strip_suffix(&suffix) {
        e.field = format!("funnel_{stage}.{base}");
    }
    e
}

fn missing(field: &str) -> ParamError {
    ParamError::new(field, f64::NAN, "is required by this law")
}

/// The transform named in `cfg`.
pub fn transform_for(cfg: &RobotConfig) -> Result<BoundedTransform, ParamError> {
    cfg.transform.parse()
}

/// Builds the law of `cfg`; errors name the manifest field.
pub fn law_for(cfg: &RobotConfig) -> Result<Law, ParamError> {
    let psi = transform_for(cfg)?;
    let fx = funnel("x", &cfg.funnel_x)?;
    Ok(match cfg.law {
        LawKind::TwoStage => {
            let fv = funnel(
                "v",
                cfg.funnel_v.as_ref().ok_or_else(|| missing("funnel_v"))?,
            )?;
            let tau = cfg.tau_bar.as_ref().ok_or_else(|| missing("tau_bar"))?;
            let law = TwoStageLaw::new(fx, fv, &cfg.v_bar, tau, psi)?;
            Law::TwoStage(match cfg.kind {
                RobotKind::OmniDynamic => law.in_frame(Frame::PlanarBody { heading: 2 })?,
                _ => law,
            })
        }
        LawKind::SingleStage | LawKind::PpcBounded => {
            Law::SingleStage(SingleStageLaw::new(fx, &cfg.v_bar, psi, frame_of(cfg))?)
        }
        LawKind::PpcClassic => {
            let c = cfg.classic.as_ref().ok_or_else(|| missing("classic"))?;
            let n = cfg.dof();
            let k_x = per_axis("classic.k_x", &c.k_x, n)?;
            if cfg.kind.torque_input() {
                let fv = funnel(
                    "v",
                    cfg.funnel_v.as_ref().ok_or_else(|| missing("funnel_v"))?,
                )?;
                let k_v = per_axis(
                    "classic.k_v",
                    c.k_v.as_ref().ok_or_else(|| missing("classic.k_v"))?,
                    n,
                )?;
                let tau = cfg.tau_bar.as_ref().ok_or_else(|| missing("tau_bar"))?;
                Law::Classic(ClassicPpcLaw::two_stage(fx, fv, &k_x, &k_v, tau)?)
            } else {
                Law::Classic(ClassicPpcLaw::single_stage(
                    fx,
                    &k_x,
                    &cfg.v_bar,
                    frame_of(cfg),
                )?)
            }
        }
        LawKind::Pid => {
            let p = cfg.pid.as_ref().ok_or_else(|| missing("pid"))?;
            let n = cfg.dof();
            let default_limit = if cfg.kind.torque_input() {
                cfg.tau_bar.clone().ok_or_else(|| missing("tau_bar"))?
            } else {
                cfg.v_bar.clone()
            };
            let limit = match &p.u_limit {
                Some(u) => per_axis("pid.u_limit", u, n)?,
                None => default_limit,
            };
            Law::Pid(PidLaw::new(
                fx,
                &per_axis("pid.kp", &p.kp, n)?,
                &per_axis("pid.ki", &p.ki, n)?,
                &per_axis("pid.kd", &p.kd, n)?,
                &limit,
                frame_of(cfg),
            )?)
        }
        LawKind::Mpc => {
            let p = cfg.mpc.as_ref().ok_or_else(|| missing("mpc"))?;
            let n = cfg.dof();
            Law::Mpc(Box::new(MpcLaw::new(
                fx,
                &cfg.v_bar,
                &per_axis("mpc.q", &p.q, n)?,
                &per_axis("mpc.r", &p.r, n)?,
                p.horizon,
                p.dt.unwrap_or(cfg.run.dt),
                frame_of(cfg),
            )?))
        }
    })
}

/// The frame a robot takes its command in.
fn frame_of(cfg: &RobotConfig) -> Frame {
    match cfg.kind {
        RobotKind::Omni | RobotKind::OmniDynamic => Frame::PlanarBody { heading: 2 },
        _ => Frame::World,
    }
}

fn per_axis(
    field: &str,
    v: &protocol::manifest::PerAxis,
    n: usize,
) -> Result<Vec<f64>, ParamError> {
    v.resolve(n)
        .ok_or_else(|| ParamError::new(field, f64::NAN, format!("needs 1 or {n} values")))
}

/// The feasibility report of `cfg` for a reference whose speed is bounded by `v_r_bar`.
pub fn feasibility_for(
    cfg: &RobotConfig,
    v_r_bar: &[f64],
) -> Result<FeasibilityReport, ParamError> {
    let law = law_for(cfg)?;
    match &law {
        Law::TwoStage(l) => {
            let b = &cfg.bounds;
            let bounds = ModelBounds {
                m_lower: b.m_lower.clone().ok_or_else(|| missing("bounds.m_lower"))?,
                m_i: b.m_i.clone().ok_or_else(|| missing("bounds.m_i"))?,
                v_m: b.v_m.clone().ok_or_else(|| missing("bounds.v_m"))?,
            };
            two_stage_report(&TwoStageFeasibilityInput {
                rho_x: l.rho_x(),
                rho_v: l.rho_v(),
                v_bar: l.v_bar().as_slice(),
                tau_bar: l.tau_bar().as_slice(),
                psi: l.transform(),
                bounds: &bounds,
                d_bar: &b.d_bar,
                v_r_bar,
                a_r: b.a_r.as_deref(),
            })
            .map_err(|e| e.within("bounds"))
        }
        Law::SingleStage(l) => {
            single_stage_report(l.rho_x(), l.v_bar().as_slice(), &cfg.bounds.d_bar, v_r_bar)
                .map_err(|e| e.within("bounds"))
        }
        Law::Classic(_) | Law::Pid(_) | Law::Mpc(_) => Err(ParamError::new(
            "law",
            f64::NAN,
            "a baseline law has no feasibility conditions",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn funnel_errors_use_manifest_names() {
        let e = rename_funnel(ParamError::new("q_x[1]", 0.3, "must be < p"), "x");
        assert_eq!(e.field, "funnel_x.q[1]");
        let e = rename_funnel(ParamError::new("q_v", 1.0, "len"), "v");
        assert_eq!(e.field, "funnel_v.q");
    }
}
