//! The run's Foxglove view ([`crate::foxglove`]): started with the run when it is served
//! (`--foxglove`) or recorded (`--out`: the 3D channels), fed by the pump, finished before
//! the recorder so its last messages are in the file.

use super::{RunError, RunOptions};
use crate::fleet::Fleet;
use crate::foxglove::{Viz, VizOptions};
use crate::record::Recorder;

/// The view of this run, if it is served or recorded.
pub fn start_viz(
    opts: &RunOptions,
    fleet: &Fleet,
    recorder: Option<&Recorder>,
) -> Result<Option<Viz>, RunError> {
    if opts.foxglove_hz.is_nan() || opts.foxglove_hz <= 0.0 {
        if opts.foxglove.is_some() {
            return Err(RunError::Failed(format!(
                "--foxglove-hz {}: must be > 0 to serve Foxglove",
                opts.foxglove_hz
            )));
        }
        return Ok(None); // --foxglove-hz 0: no view, not even the recording's 3D channels
    }
    if opts.foxglove.is_none() && recorder.is_none() {
        return Ok(None);
    }
    let vopts = VizOptions {
        addr: opts.foxglove.clone(),
        hz: opts.foxglove_hz,
    };
    let viz = Viz::start(fleet, &vopts, recorder.map(Recorder::input))?;
    if let Some(addr) = viz.addr {
        eprintln!(
            "foxglove: serving ws://{addr} (subprotocol foxglove.sdk.v1), {} Hz per robot",
            opts.foxglove_hz
        );
    }
    Ok(Some(viz))
}

/// Ends the view (blocking until its queue is drained), saying what it dropped.
pub async fn finish_viz(viz: Option<Viz>) {
    let Some(viz) = viz else {
        return;
    };
    let totals = tokio::task::spawn_blocking(move || viz.finish())
        .await
        .unwrap_or_default();
    if totals.dropped > 0 {
        eprintln!(
            "WARNING foxglove: the view's queue dropped {} pump turn(s) of messages",
            totals.dropped
        );
    }
}
