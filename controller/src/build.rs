//! Laws and feasibility reports from a robot's resolved configuration.

use protocol::manifest::LawSpec;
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
    BoundedTransform::from_spec(cfg.transform)
}

/// τ̄, which every torque-input robot's config carries.
fn tau_bar(cfg: &RobotConfig) -> Result<&[f64], ParamError> {
    cfg.tau_bar.as_deref().ok_or_else(|| missing("tau_bar"))
}

/// Builds the law of `cfg`; errors name the manifest field.
pub fn law_for(cfg: &RobotConfig) -> Result<Law, ParamError> {
    let psi = transform_for(cfg)?;
    let fx = funnel("x", &cfg.funnel_x)?;
    Ok(match &cfg.law {
        LawSpec::TwoStage { funnel_v } => {
            let law = TwoStageLaw::new(fx, funnel("v", funnel_v)?, &cfg.v_bar, tau_bar(cfg)?, psi)?;
            Law::TwoStage(match cfg.kind {
                RobotKind::OmniDynamic => law.in_frame(Frame::PlanarBody { heading: 2 })?,
                _ => law,
            })
        }
        LawSpec::SingleStage => {
            Law::SingleStage(SingleStageLaw::new(fx, &cfg.v_bar, psi, frame_of(cfg))?)
        }
        LawSpec::Classic(c) => Law::Classic(match &c.velocity_stage {
            Some(s) => ClassicPpcLaw::two_stage(
                fx,
                funnel("v", &s.funnel_v)?,
                &c.k_x,
                &s.k_v,
                tau_bar(cfg)?,
            )?,
            None => ClassicPpcLaw::single_stage(fx, &c.k_x, &cfg.v_bar, frame_of(cfg))?,
        }),
        LawSpec::Pid(p) => {
            let limit = match (&p.u_limit, cfg.kind.torque_input()) {
                (Some(u), _) => u.as_slice(),
                (None, true) => tau_bar(cfg)?,
                (None, false) => cfg.v_bar.as_slice(),
            };
            Law::Pid(PidLaw::new(fx, &p.kp, &p.ki, &p.kd, limit, frame_of(cfg))?)
        }
        LawSpec::Mpc(p) => Law::Mpc(Box::new(MpcLaw::new(
            fx,
            &cfg.v_bar,
            &p.q,
            &p.r,
            p.horizon,
            p.dt.unwrap_or(cfg.run.dt),
            frame_of(cfg),
        )?)),
    })
}

/// The frame a robot takes its command in.
fn frame_of(cfg: &RobotConfig) -> Frame {
    match cfg.kind {
        RobotKind::Omni | RobotKind::OmniDynamic => Frame::PlanarBody { heading: 2 },
        _ => Frame::World,
    }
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
