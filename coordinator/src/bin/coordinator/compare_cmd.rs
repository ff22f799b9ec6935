//! `coordinator compare`: the paper's comparison table on the omni robot and the SCARA.

use std::path::PathBuf;

use coordinator::compare::{compare_fleet, markdown, CompareRow};
use coordinator::fleet::Fleet;
use coordinator::plot::{plot_laws, LawCurves};
use coordinator::sim::Trace;

use crate::ExitCode;

const CASES: [(&str, &str, &str); 4] = [
    (
        "omni",
        "nominal",
        include_str!("../../../../deploy/fleets/compare-omni-nominal.toml"),
    ),
    (
        "omni",
        "disturbed",
        include_str!("../../../../deploy/fleets/compare-omni-disturbed.toml"),
    ),
    (
        "scara",
        "nominal",
        include_str!("../../../../deploy/fleets/compare-scara-nominal.toml"),
    ),
    (
        "scara",
        "disturbed",
        include_str!("../../../../deploy/fleets/compare-scara-disturbed.toml"),
    ),
];

/// `coordinator compare` arguments.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Which robot's comparison: the omni robot (the paper's table), the SCARA, or both.
    #[arg(long, value_parser = ["omni", "scara", "all"], default_value = "all")]
    pub robot: String,
    /// Print JSON instead of Markdown.
    #[arg(long)]
    pub json: bool,
    /// Write one PNG per case (trajectories and ‖u‖ of every law) into this directory.
    #[arg(long)]
    pub plots: Option<PathBuf>,
}

fn curves(results: &[(CompareRow, Trace)]) -> (Vec<(f64, f64)>, Vec<LawCurves>) {
    let pick = |x: &[f64]| (x[0], x[1]);
    let reference = results
        .first()
        .map(|(_, tr)| tr.rows.iter().map(|r| pick(&r.x_ref)).collect())
        .unwrap_or_default();
    let laws = results
        .iter()
        .map(|(row, tr)| LawCurves {
            name: row.robot.clone(),
            path: tr.rows.iter().map(|r| pick(&r.x)).collect(),
            u_norm: tr
                .rows
                .iter()
                .map(|r| (r.t, r.u_demand.iter().map(|u| u * u).sum::<f64>().sqrt()))
                .collect(),
        })
        .collect();
    (reference, laws)
}

pub fn compare_cmd(args: CompareArgs) -> anyhow::Result<ExitCode> {
    let mut doc = serde_json::Map::new();
    let mut text = String::new();
    for robot in ["omni", "scara"] {
        if args.robot != "all" && args.robot != robot {
            continue;
        }
        let mut by_case: Vec<Vec<CompareRow>> = Vec::new();
        for (r, case, manifest) in CASES.iter().filter(|c| c.0 == robot) {
            let fleet = Fleet::load_str(&format!("compare-{r}-{case}"), manifest)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let results = compare_fleet(&fleet)?;
            if let Some(dir) = &args.plots {
                let (reference, laws) = curves(&results);
                let ub = results.first().map(|(r, _)| r.u_bar_norm).unwrap_or(1.0);
                let file = dir.join(format!("compare-{r}-{case}.png"));
                plot_laws(
                    &file,
                    &format!("{r} {case}: bounded PPC vs classic PPC, PID, MPC"),
                    &reference,
                    &laws,
                    ub,
                )?;
                eprintln!("wrote {}", file.display());
            }
            by_case.push(results.into_iter().map(|(row, _)| row).collect());
        }
        let (nominal, disturbed) = (&by_case[0], &by_case[1]);
        doc.insert(
            robot.into(),
            serde_json::json!({"nominal": nominal, "disturbed": disturbed}),
        );
        let title = if robot == "omni" {
            "Kinematic omni robot (the paper's table beside ours)"
        } else {
            "SCARA arm (no paper numbers: the paper's table is for the mobile robot)"
        };
        text.push_str(&markdown(title, nominal, disturbed, robot == "omni"));
        text.push('\n');
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print!("{text}");
    }
    Ok(ExitCode::Ok)
}
