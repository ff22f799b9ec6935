//! The velocity loop's discrete gain along each two-stage robot's reference (docs/models.md,
//! "Motor inertia"): `cargo run --release -p ppc-coordinator --example discrete_gain -- FILE`.
//!
//! Linearised at e_v = 0, the two-stage law's Stage II τ = −τ̄ Ψ(e_v/ρ_v) sampled at period dt
//! gives e_v(k+1) ≈ (I − dt M⁻¹ D) e_v(k) with D = diag(τ̄_i sup|Ψ'| / ρ_v,i): the sampled loop
//! is contractive only while the spectral radius of dt M⁻¹ D stays below 2. With equal τ̄ and
//! ρ_v on every axis that radius is dt λ_max(M⁻¹) τ̄ sup|Ψ'| / ρ_v. This prints, over the
//! reference x_ref(t) on [0, duration] (M at the reference: the funnels keep the arm near it),
//! the largest λ_max(M⁻¹) and the largest radius at ρ_v = q_v (the funnel's floor, where the
//! gain is largest). A line per robot: `robot lambda_max_minv=… gain_at_q_v=…`. Both are
//! `plant_sim::input_gain` over the reference, as `coordinator check`'s sampled-data table
//! uses it over the reference's tube (docs/sampled.md).

use anyhow::{bail, Context};
use coordinator::fleet::Fleet;
use plant_sim::PlantModel;
use protocol::manifest::LawSpec;
use protocol::RobotConfig;

/// Reference samples per robot.
const SAMPLES: usize = 4000;

fn main() -> anyhow::Result<()> {
    let Some(path) = std::env::args().nth(1) else {
        bail!("usage: discrete_gain MANIFEST");
    };
    let fleet =
        Fleet::load_file(std::path::Path::new(&path)).map_err(|e| anyhow::anyhow!("{e}"))?;
    for cfg in &fleet.robots {
        match robot_gain(cfg) {
            Ok((lambda, gain)) => println!(
                "{} lambda_max_minv={lambda:.3} gain_at_q_v={gain:.3} dt={}",
                cfg.id, cfg.run.dt
            ),
            Err(e) => println!("{} skipped: {e:#}", cfg.id),
        }
    }
    Ok(())
}

/// (max λ_max(M⁻¹), max spectral radius of dt M⁻¹ D at ρ_v = q_v) over the reference.
fn robot_gain(cfg: &RobotConfig) -> anyhow::Result<(f64, f64)> {
    let LawSpec::TwoStage { funnel_v } = &cfg.law else {
        bail!("not a two-stage law");
    };
    let PlantModel::El(model) =
        plant_sim::build::model_for(cfg).map_err(|e| anyhow::anyhow!("{e}"))?
    else {
        bail!("not an Euler–Lagrange plant");
    };
    let reference = controller::reference::reference_for(cfg)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .context("no parametric reference")?;
    let tau_bar = cfg.tau_bar.clone().context("no tau_bar")?;
    let sup = controller::transform::BoundedTransform::from_spec(cfg.transform)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .sup_dpsi();
    let n = cfg.dof();
    let (mut x, mut v) = (vec![0.0; n], vec![0.0; n]);
    let configs: Vec<Vec<f64>> = (0..=SAMPLES)
        .map(|k| {
            reference.eval(cfg.run.duration * k as f64 / SAMPLES as f64, &mut x, &mut v);
            x.clone()
        })
        .collect();
    let over_reference = |weights: &[f64]| {
        let qs = configs.iter().map(Vec::as_slice);
        plant_sim::input_gain::max_input_gain(model.as_ref(), qs, weights)
            .context("M(q) is singular on the reference")
    };
    // λ_max(M⁻¹) is the input gain with unit weights; the radius of M⁻¹D is the input gain
    // with the weights D = τ̄ sup|Ψ'| / q_v
    let lambda = over_reference(&vec![1.0; n])?;
    let d: Vec<f64> = (0..n).map(|i| tau_bar[i] * sup / funnel_v.q[i]).collect();
    let radius = over_reference(&d)?;
    Ok((lambda, cfg.run.dt * radius))
}
