//! A run's plots, drawn from its recording (what `coordinator analyze --plots` draws too).

use std::path::{Path, PathBuf};

use crate::analyze::{analyze, Analysis, AnalyzeError};
use crate::plot::{plot_robot, PlotError};
use crate::record::RecordError;

/// Why the plots could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotsError {
    /// The recording did not read.
    #[error(transparent)]
    Read(#[from] RecordError),
    /// The recording is not one of this coordinator's.
    #[error(transparent)]
    Analyze(#[from] AnalyzeError),
    /// The plots' folder could not be made.
    #[error("creating {}", path.display())]
    Dir {
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Reads and analyses the recording `path` (a file or the run's folder, its split files
/// `run.1.mcap`, … after it as one run: [`crate::export::read_run`]), saying so when a file
/// was cut short.
pub fn load(path: &Path) -> Result<Analysis, PlotsError> {
    let (_, rec) = crate::export::read_run(path)?;
    if let Some(why) = &rec.truncated {
        eprintln!(
            "{why}: read up to its last complete chunk; `coordinator recover` makes it whole"
        );
    }
    Ok(analyze(&rec)?)
}

/// Draws every robot's plots of `file` into `dir`.
pub fn plots_of(file: &Path, dir: &Path) -> Result<Vec<PathBuf>, PlotsError> {
    let a = load(file)?;
    std::fs::create_dir_all(dir).map_err(|source| PlotsError::Dir {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for s in &a.series {
        out.extend(plot_robot(s, dir)?);
    }
    Ok(out)
}
