//! `coordinator soak-report`: a soak folder's figures ([`coordinator::soak`]).

use std::path::PathBuf;

use anyhow::Context;
use coordinator::soak::{soak_report, SoakOptions};

use crate::ExitCode;

/// `coordinator soak-report` arguments.
#[derive(Debug, clap::Args)]
pub struct SoakReportArgs {
    /// The soak's output folder (fleet.toml, faults.jsonl, rss.tsv, run-1/, run-2/).
    pub out_dir: PathBuf,
    /// Also write the figures as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Slack (s) on both sides of each fault window that explains missing states.
    #[arg(long, default_value_t = 0.5)]
    pub slack: f64,
}

pub fn soak_report_cmd(args: SoakReportArgs) -> anyhow::Result<ExitCode> {
    let report = soak_report(
        &args.out_dir,
        &SoakOptions {
            slack_s: args.slack,
        },
    )?;
    print!("{}", report.markdown());
    if let Some(path) = &args.json {
        let bytes = serde_json::to_vec_pretty(&report)?;
        std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    if report.passed {
        return Ok(ExitCode::Ok);
    }
    eprintln!("soak consistency check failed:");
    for r in &report.reasons {
        eprintln!("  {r}");
    }
    Ok(ExitCode::Failed)
}
