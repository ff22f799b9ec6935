//! `coordinator check`: validation and the feasibility report.

use std::path::PathBuf;

use coordinator::feasibility::{fleet_feasibility, table};
use coordinator::fleet::Fleet;
use coordinator::joint_limits::{self, fleet_limit_flags};
use coordinator::model_bounds::{self, estimate_fleet};
use plant_sim::bounds::EstimateOptions;

use crate::ExitCode;

/// `coordinator check` arguments.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The fleet manifest (default: the embedded demo fleet).
    pub manifest: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also estimate m̲, m̲_i and V_M from each robot's plant model over its joint range and
    /// |v| <= v_bar, print them beside the declared values, and flag optimistic ones
    /// (exit 4 when some declared bound is more optimistic than the model allows).
    #[arg(long)]
    pub estimate_bounds: bool,
    /// Random samples per robot for --estimate-bounds (before local refinement).
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub samples: u64,
}

pub fn check(args: CheckArgs) -> anyhow::Result<ExitCode> {
    let fleet = match &args.manifest {
        Some(p) => Fleet::load_file(p),
        None => Fleet::default_fleet(),
    };
    let fleet = match fleet {
        Ok(f) => f,
        Err(e) => {
            if args.json {
                let issues: Vec<_> = e
                    .issues
                    .iter()
                    .map(|i| serde_json::json!({"path": i.path, "message": i.message}))
                    .collect();
                println!(
                    "{}",
                    serde_json::to_string_pretty(
                        &serde_json::json!({"valid": false, "source": e.source_name, "issues": issues})
                    )?
                );
            } else {
                eprint!("{e}");
            }
            return Ok(ExitCode::Invalid);
        }
    };
    let reports = fleet_feasibility(&fleet);
    let limit_flags = fleet_limit_flags(&fleet.robots);
    let feasible = reports.iter().all(|r| r.report.feasible)
        && !limit_flags.iter().any(|f| f.breaks_feasibility());
    let estimates = args.estimate_bounds.then(|| {
        estimate_fleet(
            &fleet.robots,
            EstimateOptions {
                samples: args.samples as usize,
                ..EstimateOptions::default()
            },
        )
    });
    let optimistic = estimates
        .as_ref()
        .is_some_and(|(b, _)| b.iter().any(|r| !r.optimistic.is_empty()));
    if args.json {
        let mut doc = serde_json::json!({"valid": true, "fleet": fleet.name(), "feasible": feasible, "robots": reports, "joint_limits": limit_flags});
        if let Some((b, skipped)) = &estimates {
            doc["estimated_bounds"] =
                serde_json::json!({"optimistic": optimistic, "robots": b, "skipped": skipped});
        }
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print!("{}", table(&reports));
        print!("{}", joint_limits::table(&limit_flags));
        if let Some((b, skipped)) = &estimates {
            println!();
            print!("{}", model_bounds::table(b, skipped));
        }
    }
    Ok(if !feasible {
        ExitCode::Infeasible
    } else if optimistic {
        ExitCode::Optimistic
    } else {
        ExitCode::Ok
    })
}
