//! The typed law of a resolved robot: [`LawSpec`], one variant per law carrying its own
//! parameters (resolved to one value per axis), and [`TransformSpec`], the parsed name of
//! the bounded transformation Ψ. Numeric rules (positive gains, k > 0, …) are the law
//! builders'; what these types guarantee is that every table a law needs is there, with the
//! robot's number of axes.

use std::fmt;
use std::str::FromStr;

use super::config::FunnelParams;
use super::types::LawKind;

/// The law a robot runs, with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum LawSpec {
    /// The paper's two-stage law (torque-input robots), with its velocity funnel ρ_v.
    TwoStage {
        /// ρ_v.
        funnel_v: FunnelParams,
    },
    /// The paper's single-stage law (velocity-input robots).
    SingleStage,
    /// Classic PPC (Bechlioulis–Rovithakis), table `classic`.
    Classic(ClassicSpec),
    /// PID with output limits and anti-windup, table `pid`.
    Pid(PidSpec),
    /// Linear MPC (velocity-input robots), table `mpc`.
    Mpc(MpcSpec),
}

/// Classic PPC gains, per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassicSpec {
    /// k_x: gain of the position stage.
    pub k_x: Vec<f64>,
    /// The velocity stage of a torque-input robot (`None` on a velocity-input robot).
    pub velocity_stage: Option<ClassicVelocityStage>,
}

/// The velocity stage of classic PPC on a torque-input robot.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassicVelocityStage {
    /// k_v.
    pub k_v: Vec<f64>,
    /// ρ_v.
    pub funnel_v: FunnelParams,
}

/// PID gains, per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct PidSpec {
    /// Proportional gain.
    pub kp: Vec<f64>,
    /// Integral gain.
    pub ki: Vec<f64>,
    /// Derivative gain.
    pub kd: Vec<f64>,
    /// Output limit; `None`: the robot's command bound (τ̄, or v̄).
    pub u_limit: Option<Vec<f64>>,
}

/// Linear MPC settings, weights per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSpec {
    /// Prediction horizon N (steps).
    pub horizon: usize,
    /// State weight Q (diagonal).
    pub q: Vec<f64>,
    /// Input weight R (diagonal).
    pub r: Vec<f64>,
    /// Prediction step (s); `None`: the control period.
    pub dt: Option<f64>,
}

impl LawSpec {
    /// The law's kind (never [`LawKind::PpcBounded`]: that resolves to one of the paper's).
    pub fn kind(&self) -> LawKind {
        match self {
            LawSpec::TwoStage { .. } => LawKind::TwoStage,
            LawSpec::SingleStage => LawKind::SingleStage,
            LawSpec::Classic(_) => LawKind::PpcClassic,
            LawSpec::Pid(_) => LawKind::Pid,
            LawSpec::Mpc(_) => LawKind::Mpc,
        }
    }

    /// ρ_v, for the laws with a velocity stage.
    pub fn funnel_v(&self) -> Option<&FunnelParams> {
        match self {
            LawSpec::TwoStage { funnel_v } => Some(funnel_v),
            LawSpec::Classic(ClassicSpec {
                velocity_stage: Some(s),
                ..
            }) => Some(&s.funnel_v),
            _ => None,
        }
    }

    /// Whether this is one of the paper's bounded laws (with feasibility conditions).
    pub fn is_paper_law(&self) -> bool {
        self.kind().is_paper_law()
    }
}

/// The bounded transformation Ψ, as named in a manifest: `sat-cubic`, `sat-sine`, `tanh`
/// (the default slope) or `tanh:K`, `zero-gauss`, `zero-rational`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum TransformSpec {
    /// `sat-cubic` (the default).
    #[default]
    SatCubic,
    /// `sat-sine`.
    SatSine,
    /// `tanh` (`None`: the default slope) or `tanh:K`.
    Tanh(Option<f64>),
    /// `zero-gauss`.
    ZeroGauss,
    /// `zero-rational`.
    ZeroRational,
}

/// A transform name that is none of the known ones.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown transform {0:?}; expected one of sat-cubic, sat-sine, tanh, tanh:K, zero-gauss, zero-rational")]
pub struct UnknownTransform(pub String);

impl FromStr for TransformSpec {
    type Err = UnknownTransform;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "sat-cubic" => Self::SatCubic,
            "sat-sine" => Self::SatSine,
            "tanh" => Self::Tanh(None),
            "zero-gauss" => Self::ZeroGauss,
            "zero-rational" => Self::ZeroRational,
            other => match other.strip_prefix("tanh:").map(str::parse) {
                Some(Ok(k)) => Self::Tanh(Some(k)),
                _ => return Err(UnknownTransform(s.to_string())),
            },
        })
    }
}

impl fmt::Display for TransformSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::SatCubic => f.write_str("sat-cubic"),
            Self::SatSine => f.write_str("sat-sine"),
            Self::Tanh(None) => f.write_str("tanh"),
            Self::Tanh(Some(k)) => write!(f, "tanh:{k}"),
            Self::ZeroGauss => f.write_str("zero-gauss"),
            Self::ZeroRational => f.write_str("zero-rational"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transform_names_round_trip() {
        for s in [
            "sat-cubic",
            "sat-sine",
            "tanh",
            "tanh:2.5",
            "zero-gauss",
            "zero-rational",
        ] {
            let t: TransformSpec = s.parse().unwrap();
            assert_eq!(t.to_string(), s);
        }
        assert!("tanh:x".parse::<TransformSpec>().is_err());
        assert!("bogus".parse::<TransformSpec>().is_err());
    }
}
