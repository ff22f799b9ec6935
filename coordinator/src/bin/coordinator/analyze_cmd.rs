//! `coordinator analyze` and `coordinator recover`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use coordinator::analyze::Analysis;
use coordinator::record::duplicates::summary_line;
use coordinator::record::recover;
use coordinator::summary::table;

use crate::ExitCode;

/// `coordinator analyze` arguments.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// The recording (run.mcap, or the run's folder); its split files run.1.mcap, … follow it.
    pub file: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the plots (PNG and SVG) into this folder.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// A second recording to compare with, side by side.
    #[arg(long)]
    pub compare: Option<PathBuf>,
}

/// `coordinator recover` arguments.
#[derive(Debug, clap::Args)]
pub struct RecoverArgs {
    /// The recording left by a killed recorder.
    pub file: PathBuf,
    /// Where to write the whole file (default: rewrite FILE in place).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

fn load(path: &Path) -> anyhow::Result<Analysis> {
    Ok(coordinator::session::plots::load(path)?)
}

/// The warning line on stderr when `file` holds ticks more than once (counted once).
fn warn_duplicates(file: &Path, a: &Analysis) {
    if let Some(line) = summary_line(&a.duplicates) {
        eprintln!("{}: {line}; each counted once", file.display());
    }
}

pub fn analyze_cmd(args: AnalyzeArgs) -> anyhow::Result<ExitCode> {
    let a = load(&args.file)?;
    let b = match &args.compare {
        Some(p) => Some(load(p)?),
        None => None,
    };
    warn_duplicates(&args.file, &a);
    if let (Some(b), Some(p)) = (&b, &args.compare) {
        warn_duplicates(p, b);
    }
    if args.json {
        let one = |a: &Analysis| serde_json::json!({"fleet": a.fleet, "run_id": a.run_id, "robots": a.robots, "events": a.events, "truncated": a.truncated, "undecodable": a.undecodable, "duplicates": a.duplicates});
        let j = match &b {
            Some(b) => serde_json::json!({"a": one(&a), "b": one(b)}),
            None => one(&a),
        };
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!(
            "{} (fleet {}, run {})",
            args.file.display(),
            a.fleet,
            a.run_id.map(|r| r.to_string()).unwrap_or_default()
        );
        print!("{}", table(&a.robots));
        print!("{}", coordinator::summary::q_level::table(&a.robots));
        if let (Some(b), Some(p)) = (&b, &args.compare) {
            println!(
                "\n{} (fleet {}, run {})",
                p.display(),
                b.fleet,
                b.run_id.map(|r| r.to_string()).unwrap_or_default()
            );
            print!("{}", table(&b.robots));
            println!(
                "\n{:<12} {:>14} {:>14} {:>14} {:>14}",
                "robot", "max|e|/rx A", "max|e|/rx B", "max|u|/u A", "max|u|/u B"
            );
            for ra in &a.robots {
                if let Some(rb) = b.robots.iter().find(|r| r.robot == ra.robot) {
                    println!(
                        "{:<12} {:>14.4} {:>14.4} {:>14.4} {:>14.4}",
                        ra.robot,
                        ra.worst_ex_ratio,
                        rb.worst_ex_ratio,
                        ra.worst_u_ratio,
                        rb.worst_u_ratio
                    );
                }
            }
        }
    }
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut n = 0;
        for s in &a.series {
            n += coordinator::plot::plot_robot(s, dir)?.len();
            if let Some(b) = &b {
                if let Some(sb) = b.series.iter().find(|x| x.robot == s.robot) {
                    n += coordinator::plot::plot_compare(s, sb, "A", "B", dir)?.len();
                }
            }
        }
        eprintln!("wrote {n} plot file(s) into {}", dir.display());
    }
    Ok(ExitCode::Ok)
}

pub fn recover_cmd(args: RecoverArgs) -> anyhow::Result<ExitCode> {
    let (dst, in_place) = match &args.output {
        Some(o) => (o.clone(), false),
        None => (args.file.with_extension("mcap.recovering"), true),
    };
    let n = recover(&args.file, &dst)?;
    if in_place {
        std::fs::rename(&dst, &args.file)
            .with_context(|| format!("replacing {}", args.file.display()))?;
    }
    eprintln!(
        "recovered {n} message(s) into {}",
        if in_place {
            args.file.display()
        } else {
            dst.display()
        }
    );
    Ok(ExitCode::Ok)
}
