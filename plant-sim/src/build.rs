//! The plant of a robot's resolved configuration.

use protocol::{PlantParams, RobotConfig};

use crate::{ModelError, OmniKinematic, Plant, PlantModel, Scara2};

/// The model of `cfg`'s plant.
pub fn model_for(cfg: &RobotConfig) -> Result<PlantModel, ModelError> {
    Ok(match &cfg.plant {
        PlantParams::Scara2(p) => PlantModel::El(Box::new(
            Scara2::new(p.clone()).map_err(|e| e.within("scara"))?,
        )),
        PlantParams::Omni(p) => PlantModel::Velocity(Box::new(
            OmniKinematic::new(p.clone()).map_err(|e| e.within("omni"))?,
        )),
    })
}

/// A plant at t = 0 in `cfg`'s initial state (x0 must be resolved; v0 defaults to 0).
pub fn plant_for(cfg: &RobotConfig) -> Result<Plant, ModelError> {
    let n = cfg.dof();
    let x0 = cfg
        .x0
        .clone()
        .ok_or_else(|| ModelError::new("x0", f64::NAN, "initial configuration not resolved"))?;
    let v0 = cfg.v0.clone().unwrap_or_else(|| vec![0.0; n]);
    Plant::new(
        model_for(cfg)?,
        &x0,
        &v0,
        cfg.run.dt,
        cfg.run.substeps,
        cfg.disturbance.clone(),
    )
}
