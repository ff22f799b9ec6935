//! The plant of a robot's resolved configuration.

use protocol::manifest::PerAxis;
use protocol::{PandaArm, PlantParams, RobotConfig};

use crate::chain::{chain_from_urdf, SerialChain};
use crate::{ModelError, OmniDynamic, OmniKinematic, Plant, PlantModel, Scara2};

/// The model of `cfg`'s plant.
pub fn model_for(cfg: &RobotConfig) -> Result<PlantModel, ModelError> {
    Ok(match &cfg.plant {
        PlantParams::Scara2(p) => PlantModel::El(Box::new(
            Scara2::new(p.clone()).map_err(|e| e.within("scara"))?,
        )),
        PlantParams::Omni(p) => PlantModel::Velocity(Box::new(
            OmniKinematic::new(p.clone()).map_err(|e| e.within("omni"))?,
        )),
        PlantParams::Panda(p) => {
            if !(p.viscous.is_finite() && p.viscous >= 0.0) {
                return Err(ModelError::new(
                    "panda.viscous",
                    p.viscous,
                    "must be finite and >= 0",
                ));
            }
            let limits = match p.arm {
                PandaArm::Fer => &crate::chain::FER_LIMITS,
                PandaArm::Fr3LimitsOnFerDynamics => &crate::chain::FR3_LIMITS,
            };
            let mut arm = crate::chain::panda_with_limits(p.friction, p.viscous, limits)
                .map_err(|e| ModelError::new("panda", f64::NAN, e.to_string()))?;
            with_armature(&mut arm, &p.armature, "panda.armature", "the Panda")?;
            arm.set_gravity_compensation(p.gravity_compensated);
            PlantModel::El(Box::new(arm))
        }
        PlantParams::OmniDynamic(p) => PlantModel::El(Box::new(
            OmniDynamic::new(p.clone()).map_err(|e| e.within("omni_dynamic"))?,
        )),
        PlantParams::Urdf(u) => {
            let mut arm = chain_from_urdf(&u.xml, nalgebra::Vector3::from(u.gravity))
                .map_err(|e| ModelError::new("urdf.path", f64::NAN, format!("{}: {e}", u.path)))?;
            if arm.links().len() != u.dof {
                return Err(ModelError::new(
                    "urdf.dof",
                    u.dof as f64,
                    format!("{} has {} movable joints", u.path, arm.links().len()),
                ));
            }
            with_armature(&mut arm, &u.armature, "urdf.armature", &u.path)?;
            arm.set_gravity_compensation(u.gravity_compensated);
            PlantModel::El(Box::new(arm))
        }
    })
}

/// Sets a chain's motor inertia from the manifest's `armature` (one value, or one per
/// joint); errors name `field` and the arm (`what`).
fn with_armature(
    arm: &mut SerialChain,
    armature: &PerAxis,
    field: &str,
    what: &str,
) -> Result<(), ModelError> {
    let n = arm.links().len();
    let a = armature.resolve(n).ok_or_else(|| {
        ModelError::new(
            field,
            armature.len() as f64,
            format!("values given; {what} has {n} joints (give one value or {n})"),
        )
    })?;
    if let Some(i) = a.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(ModelError::new(
            format!("{field}[{i}]"),
            a[i],
            "motor inertia (kg·m²) must be finite and >= 0",
        ));
    }
    arm.set_armature(&a)
        .map_err(|e| ModelError::new(field, f64::NAN, e.to_string()))
}

/// A plant at t = 0 in `cfg`'s initial state (x0 must be resolved; v0 defaults to 0).
pub fn plant_for(cfg: &RobotConfig) -> Result<Plant, ModelError> {
    let n = cfg.dof();
    let x0 = cfg
        .x0
        .clone()
        .ok_or_else(|| ModelError::new("x0", f64::NAN, "initial configuration not resolved"))?;
    let v0 = cfg.v0.clone().unwrap_or_else(|| vec![0.0; n]);
    let mut plant = Plant::new(
        model_for(cfg)?,
        &x0,
        &v0,
        cfg.run.dt,
        cfg.run.substeps,
        cfg.disturbance.clone(),
    )?;
    // joint ranges are reported, never clipped
    let range = match plant.model() {
        PlantModel::El(m) => m.q_range().map(|(lo, hi)| (lo.to_vec(), hi.to_vec())),
        PlantModel::Velocity(_) => None,
    };
    if let Some((lo, hi)) = range {
        plant.set_joint_range(lo, hi);
    }
    if let PlantParams::Panda(p) = &cfg.plant {
        if let Some(pl) = &p.payload {
            plant.schedule_payload(pl.at, pl.link, pl.mass, pl.com);
        }
    }
    Ok(plant)
}
