//! `coordinator check`: validation and the feasibility report.

use std::path::PathBuf;

use coordinator::feasibility::{fleet_feasibility, table};
use coordinator::fleet::Fleet;

use crate::ExitCode;

/// `coordinator check` arguments.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The fleet manifest (default: the embedded demo fleet).
    pub manifest: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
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
    let feasible = reports.iter().all(|r| r.report.feasible);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"valid": true, "fleet": fleet.name(), "feasible": feasible, "robots": reports})
            )?
        );
    } else {
        print!("{}", table(&reports));
    }
    Ok(if feasible {
        ExitCode::Ok
    } else {
        ExitCode::Infeasible
    })
}
