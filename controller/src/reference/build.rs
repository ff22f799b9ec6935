//! The reference trajectory of a robot's resolved configuration.

use protocol::manifest::ResolvedReference;
use protocol::RobotConfig;

use super::{IkError, PlanarPose, ScaraIk, Trajectory};

/// Why a robot's reference cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// The IK map refused the path.
    #[error(transparent)]
    Ik(#[from] IkError),
    /// A joint-space reference of the wrong dimension or with non-finite values.
    #[error("joint reference must have {expected} finite axes")]
    BadJoint {
        /// The robot's dimension.
        expected: usize,
    },
    /// A non-finite parameter.
    #[error("reference has a non-finite parameter")]
    NonFinite,
}

/// The parametric reference of `cfg`, or `None` for a streamed one (its samples come over
/// Zenoh).
pub fn reference_for(cfg: &RobotConfig) -> Result<Option<Box<dyn Trajectory>>, ReferenceError> {
    let n = cfg.dof();
    Ok(Some(match &cfg.reference {
        ResolvedReference::ScaraIk {
            path,
            l1,
            l2,
            elbow,
        } => Box::new(ScaraIk::new(path.clone(), *l1, *l2, *elbow)?),
        ResolvedReference::PlanarPose {
            path,
            heading,
            heading_rate,
        } => {
            if !path.is_finite() || !heading.is_finite() || !heading_rate.is_finite() {
                return Err(ReferenceError::NonFinite);
            }
            Box::new(PlanarPose {
                path: path.clone(),
                heading: *heading,
                heading_rate: *heading_rate,
            })
        }
        ResolvedReference::Joint(j) => {
            let j = j
                .clone()
                .checked()
                .ok_or(ReferenceError::BadJoint { expected: n })?;
            if j.dim() != n {
                return Err(ReferenceError::BadJoint { expected: n });
            }
            Box::new(j)
        }
        ResolvedReference::Streamed { .. } => return Ok(None),
    }))
}
