//! `coordinator compare`: the paper's comparison table on the omni robot and the SCARA.

use std::path::PathBuf;

use coordinator::compare::{compare_fleet, markdown, CompareCase, CompareRow};
use coordinator::fleet::Fleet;
use coordinator::plot::{plot_laws, LawCurves};
use coordinator::sim::Trace;

use crate::ExitCode;

/// One comparison case: robot, JSON key and file stem, the table's label, whether the
/// paper's disturbed column goes beside it, the manifest.
struct Case {
    robot: &'static str,
    key: &'static str,
    label: &'static str,
    paper_disturbed: bool,
    manifest: &'static str,
}

/// The cases in table order. The omni robot has two disturbed cases: a push beyond v̄ (no
/// law bounded by v̄ can reject it; outside what the feasibility report allows) and one
/// whose d̄ is within the d̄_max `coordinator check` reports for the bounded law.
const CASES: [Case; 5] = [
    Case {
        robot: "omni",
        key: "nominal",
        label: "nominal",
        paper_disturbed: false,
        manifest: include_str!("../../../../deploy/fleets/compare-omni-nominal.toml"),
    },
    Case {
        robot: "omni",
        key: "disturbed-feasible",
        label: "disturbed within d̄_max",
        paper_disturbed: true,
        manifest: include_str!("../../../../deploy/fleets/compare-omni-disturbed-feasible.toml"),
    },
    Case {
        robot: "omni",
        key: "disturbed",
        label: "disturbed beyond v̄",
        paper_disturbed: true,
        manifest: include_str!("../../../../deploy/fleets/compare-omni-disturbed.toml"),
    },
    Case {
        robot: "scara",
        key: "nominal",
        label: "nominal",
        paper_disturbed: false,
        manifest: include_str!("../../../../deploy/fleets/compare-scara-nominal.toml"),
    },
    Case {
        robot: "scara",
        key: "disturbed",
        label: "disturbed beyond d̄",
        paper_disturbed: true,
        manifest: include_str!("../../../../deploy/fleets/compare-scara-disturbed.toml"),
    },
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

/// Simulates one case; with `plots`, writes `compare-<robot>-<key>.png` there.
fn run_case(case: &Case, plots: Option<&std::path::Path>) -> anyhow::Result<Vec<CompareRow>> {
    let (r, key) = (case.robot, case.key);
    let fleet = Fleet::load_str(&format!("compare-{r}-{key}"), case.manifest)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let results = compare_fleet(&fleet)?;
    if let Some(dir) = plots {
        let (reference, laws) = curves(&results);
        let ub = results.first().map(|(r, _)| r.u_bar_norm).unwrap_or(1.0);
        let file = dir.join(format!("compare-{r}-{key}.png"));
        plot_laws(
            &file,
            &format!("{r} {}: bounded PPC vs classic PPC, PID, MPC", case.label),
            &reference,
            &laws,
            ub,
        )?;
        eprintln!("wrote {}", file.display());
    }
    Ok(results.into_iter().map(|(row, _)| row).collect())
}

pub fn compare_cmd(args: CompareArgs) -> anyhow::Result<ExitCode> {
    let mut doc = serde_json::Map::new();
    let mut text = String::new();
    for robot in ["omni", "scara"] {
        if args.robot != "all" && args.robot != robot {
            continue;
        }
        let mut by_case: Vec<(&Case, Vec<CompareRow>)> = Vec::new();
        let mut json = serde_json::Map::new();
        for case in CASES.iter().filter(|c| c.robot == robot) {
            let rows = run_case(case, args.plots.as_deref())?;
            json.insert(case.key.into(), serde_json::to_value(&rows)?);
            by_case.push((case, rows));
        }
        doc.insert(robot.into(), serde_json::Value::Object(json));
        let cases: Vec<CompareCase<'_>> = by_case
            .iter()
            .map(|(c, rows)| CompareCase {
                label: c.label,
                rows,
                paper_disturbed: c.paper_disturbed,
            })
            .collect();
        let title = if robot == "omni" {
            "Kinematic omni robot (the paper's table beside ours)"
        } else {
            "SCARA arm (no paper numbers: the paper's table is for the mobile robot)"
        };
        text.push_str(&markdown(title, &cases, robot == "omni"));
        text.push('\n');
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print!("{text}");
    }
    Ok(ExitCode::Ok)
}
