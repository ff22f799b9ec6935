//! `coordinator check`: validation and the feasibility report.

use std::path::PathBuf;

use coordinator::feasibility::{fleet_feasibility, table};
use coordinator::fleet::Fleet;
use coordinator::joint_limits::{self, fleet_limit_flags};
use coordinator::model_bounds::{self, estimate_fleet};
use coordinator::sampled::{self, fleet_sampled, RaisedFloor};
use coordinator::session::prepare::apply_overrides;
use coordinator::start_funnel::{self, RobotStart};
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
    /// For the sampled-data condition: ticks by which a command is applied late (0: the
    /// tick it answers; 1 halves the gain the loop tolerates).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=100))]
    pub late_ticks: u32,
    /// Report the fleet with every funnel floor raised to the q_min that keeps its sampled
    /// loop contractive for the run (what `run --sampled-floor` runs).
    #[arg(long)]
    pub sampled_floor: bool,
    /// Check the run with this duration (s) instead of the manifest's.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Check the run at this period dt (s) instead of the manifest's.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Warn about, instead of failing on (exit 3), a robot whose initial error is outside its
    /// funnel (|e(0)| ≥ ρ(0) on some axis and stage).
    #[arg(long)]
    pub allow_outside_funnel: bool,
}

/// The start report in the JSON document: every robot's e(0) and ρ(0) per axis and stage.
fn start_json(starts: &[RobotStart], allow: bool) -> serde_json::Value {
    serde_json::json!({
        "inside": start_funnel::all_inside(starts),
        "allow_outside_funnel": allow,
        "outside": start_funnel::outside_lines(starts),
        "robots": starts,
    })
}

pub fn check(args: CheckArgs) -> anyhow::Result<ExitCode> {
    let fleet = match &args.manifest {
        Some(p) => Fleet::load_file(p),
        None => Fleet::default_fleet(),
    };
    let mut fleet = match fleet {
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
    if let Err(e) = apply_overrides(&mut fleet, None, args.duration, args.dt) {
        eprintln!("{e}");
        return Ok(ExitCode::Invalid);
    }
    let raised = if args.sampled_floor {
        fleet.raise_sampled_floors(args.late_ticks)
    } else {
        Vec::new()
    };
    let reports = fleet_feasibility(&fleet);
    let sampled = fleet_sampled(&fleet.robots, args.late_ticks);
    let sampled_holds = sampled.iter().all(|r| r.report.holds);
    let starts = start_funnel::fleet_start(&fleet);
    let start_refused = !start_funnel::all_inside(&starts) && !args.allow_outside_funnel;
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
        let mut doc = serde_json::json!({"valid": true, "fleet": fleet.name(), "feasible": feasible, "robots": reports,
            "sampled": {"holds": sampled_holds, "robots": sampled, "raised": raised_json(&raised)}});
        doc["start"] = start_json(&starts, args.allow_outside_funnel);
        doc["joint_limits"] = serde_json::to_value(&limit_flags)?;
        if let Some((b, skipped)) = &estimates {
            doc["estimated_bounds"] =
                serde_json::json!({"optimistic": optimistic, "robots": b, "skipped": skipped});
        }
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print!("{}", table(&reports));
        println!();
        print!("{}", raised_lines(&raised));
        print!("{}", sampled::table(&sampled));
        println!();
        print!("{}", start_funnel::table(&starts));
        if let Some(l) = start_funnel::verdict_line(&starts, args.allow_outside_funnel) {
            println!("{l}");
        }
        print!("{}", joint_limits::table(&limit_flags));
        if let Some((b, skipped)) = &estimates {
            println!();
            print!("{}", model_bounds::table(b, skipped));
        }
    }
    Ok(if !feasible || start_refused {
        ExitCode::Infeasible
    } else if !sampled_holds {
        ExitCode::SampledLimit
    } else if optimistic {
        ExitCode::Optimistic
    } else {
        ExitCode::Ok
    })
}

fn raised_json(raised: &[RaisedFloor]) -> serde_json::Value {
    raised
        .iter()
        .map(
            |r| serde_json::json!({"robot": r.robot, "field": r.field, "from": r.from, "to": r.to}),
        )
        .collect()
}

fn raised_lines(raised: &[RaisedFloor]) -> String {
    raised.iter().map(|r| format!("{r}\n")).collect()
}
