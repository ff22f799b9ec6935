//! `coordinator export`: a recording written out plainly ([`coordinator::export`]); ticks
//! recorded more than once are named on stderr (and in `duplicates.json`).

use std::path::PathBuf;

use coordinator::record::duplicates::summary_line;

use crate::ExitCode;

/// `coordinator export` arguments.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The recording (run.mcap, or the run's folder); its split files run.1.mcap, … follow it.
    pub file: PathBuf,
    /// The folder to write (default: `<file stem>-export` beside the file).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn export_cmd(args: ExportArgs) -> anyhow::Result<ExitCode> {
    let out = args.out.clone().unwrap_or_else(|| {
        let file = if args.file.is_dir() {
            args.file.join("run.mcap")
        } else {
            args.file.clone()
        };
        let stem = file.file_stem().map(|s| s.to_string_lossy().to_string());
        file.with_file_name(format!("{}-export", stem.unwrap_or_else(|| "run".into())))
    });
    let report = coordinator::export::export(&args.file, &out)?;
    if let Some(why) = &report.truncated {
        eprintln!(
            "{why}: read up to its last complete chunk; `coordinator recover` makes it whole"
        );
    }
    if let Some(line) = summary_line(&report.duplicates) {
        eprintln!(
            "{}: {line}; every copy kept, listed in duplicates.json",
            args.file.display()
        );
    }
    println!("{}", report.line());
    Ok(ExitCode::Ok)
}
