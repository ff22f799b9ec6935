//! The in-process closed-loop simulator: the same law and plant code the nodes run, stepped
//! in lockstep in one thread.
//!
//! Tick k at t_k = k·dt: the plant's state (x_k, v_k) is measured, the law computes u_k
//! from x_ref(t_k), the actuator clamps u_k and the plant integrates over [t_k, t_{k+1}]
//! with u_k held. This is exactly the order of the fleet's lockstep mode.

use controller::reference::Trajectory;
use controller::{Law, Measurement};
use plant_sim::{Plant, PlantError};

/// One row of a closed-loop trace, at tick time t.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRow {
    /// Run time (s).
    pub t: f64,
    /// Configuration.
    pub x: Vec<f64>,
    /// Velocity.
    pub v: Vec<f64>,
    /// Reference x_ref(t).
    pub x_ref: Vec<f64>,
    /// Reference velocity ẋ_ref(t).
    pub v_ref: Vec<f64>,
    /// e_x.
    pub e_x: Vec<f64>,
    /// ρ_x(t).
    pub rho_x: Vec<f64>,
    /// e_v (empty for single-stage laws).
    pub e_v: Vec<f64>,
    /// ρ_v(t) (empty for single-stage laws).
    pub rho_v: Vec<f64>,
    /// v_r.
    pub v_r: Vec<f64>,
    /// The law's command.
    pub u: Vec<f64>,
    /// What the law asked for before its own output limit (= u for most laws).
    pub u_demand: Vec<f64>,
    /// The input the actuator applied over [t, t + dt).
    pub u_applied: Vec<f64>,
    /// Ground-truth disturbance d(t).
    pub d: Vec<f64>,
    /// Whether the law reported a fault this tick.
    pub fault: bool,
}

/// A closed-loop time series plus the command bound, with the usual summary figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// One row per tick.
    pub rows: Vec<TraceRow>,
    /// The law's command bound ū.
    pub u_bar: Vec<f64>,
    /// Mean wall time of one law step in this run (s).
    pub law_step_s: f64,
}

/// Worst |a_i|/|b_i| over rows and axes, from a pair of row accessors.
fn worst_ratio(
    rows: &[TraceRow],
    num: impl Fn(&TraceRow) -> &[f64],
    den: impl Fn(&TraceRow) -> &[f64],
) -> f64 {
    rows.iter()
        .flat_map(|r| num(r).iter().zip(den(r)).map(|(a, b)| a.abs() / b.abs()))
        .fold(0.0, f64::max)
}

impl Trace {
    /// max over t and axes of |e_x|/ρ_x (< 1 means inside the position funnel throughout).
    pub fn worst_ex_ratio(&self) -> f64 {
        worst_ratio(&self.rows, |r| &r.e_x, |r| &r.rho_x)
    }

    /// max over t and axes of |e_v|/ρ_v (0 for single-stage laws).
    pub fn worst_ev_ratio(&self) -> f64 {
        worst_ratio(&self.rows, |r| &r.e_v, |r| &r.rho_v)
    }

    /// max over t and axes of |u|/ū (the law's command against its bound).
    pub fn worst_u_ratio(&self) -> f64 {
        self.rows
            .iter()
            .flat_map(|r| r.u.iter().zip(&self.u_bar).map(|(u, b)| u.abs() / b))
            .fold(0.0, f64::max)
    }

    /// RMS of e_x per axis over the rows with t ≥ `from`.
    pub fn rms_error(&self, from: f64) -> Vec<f64> {
        let rows: Vec<_> = self.rows.iter().filter(|r| r.t >= from).collect();
        let n = rows.first().map(|r| r.e_x.len()).unwrap_or(0);
        (0..n)
            .map(|i| {
                (rows.iter().map(|r| r.e_x[i] * r.e_x[i]).sum::<f64>() / rows.len().max(1) as f64)
                    .sqrt()
            })
            .collect()
    }

    /// Rows within [t0, t1).
    pub fn window(&self, t0: f64, t1: f64) -> impl Iterator<Item = &TraceRow> {
        self.rows.iter().filter(move |r| r.t >= t0 && r.t < t1)
    }
}

/// Runs `ticks` control periods of `law` on `plant` tracking `reference`.
pub fn simulate(
    law: &mut Law,
    plant: &mut Plant,
    reference: &dyn Trajectory,
    ticks: u64,
) -> Result<Trace, PlantError> {
    let n = law.dim();
    let mut x_ref = vec![0.0; n];
    let mut v_ref = vec![0.0; n];
    let mut rows = Vec::with_capacity(ticks as usize);
    let mut law_time = std::time::Duration::ZERO;
    for _ in 0..ticks {
        let t = plant.t();
        reference.eval(t, &mut x_ref, &mut v_ref);
        let started = std::time::Instant::now();
        let out = law.step(
            t,
            &Measurement {
                x: plant.x().as_slice(),
                v: plant.v().as_slice(),
            },
            &x_ref,
        );
        law_time += started.elapsed();
        let mut row = TraceRow {
            t,
            x: plant.x().as_slice().to_vec(),
            v: plant.v().as_slice().to_vec(),
            x_ref: x_ref.clone(),
            v_ref: v_ref.clone(),
            e_x: out.e_x.as_slice().to_vec(),
            rho_x: out.rho_x.as_slice().to_vec(),
            e_v: out.e_v.as_slice().to_vec(),
            rho_v: out.rho_v.as_slice().to_vec(),
            v_r: out.v_r.as_slice().to_vec(),
            u: out.u.as_slice().to_vec(),
            u_demand: out.u_demand.as_slice().to_vec(),
            u_applied: Vec::new(),
            d: plant.disturbance_now().to_vec(),
            fault: out.fault.is_some(),
        };
        plant.step(&row.u)?;
        row.u_applied = plant.actuator().applied().to_vec();
        rows.push(row);
    }
    Ok(Trace {
        rows,
        u_bar: law.u_bar().to_vec(),
        law_step_s: law_time.as_secs_f64() / ticks.max(1) as f64,
    })
}

/// Why a config could not be simulated in process.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The law could not be built.
    #[error("law: {0}")]
    Law(#[from] controller::ParamError),
    /// The reference could not be built (or is streamed).
    #[error("reference: {0}")]
    Reference(String),
    /// The plant failed.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
}

/// Simulates one robot's resolved config in process for `cfg.run.ticks()` periods — the
/// trajectory a lockstep fleet run of the same manifest must reproduce.
pub fn simulate_config(cfg: &protocol::RobotConfig) -> Result<Trace, SimError> {
    let mut law = controller::build::law_for(cfg)?;
    let reference = controller::reference::reference_for(cfg)
        .map_err(|e| SimError::Reference(e.to_string()))?
        .ok_or_else(|| {
            SimError::Reference("a streamed reference cannot be simulated in process".into())
        })?;
    let mut plant =
        plant_sim::build::plant_for(cfg).map_err(|e| SimError::Reference(e.to_string()))?;
    Ok(simulate(
        &mut law,
        &mut plant,
        reference.as_ref(),
        cfg.run.ticks(),
    )?)
}
