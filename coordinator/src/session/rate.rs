//! Step 0, second part: the rate window. A realtime run whose nodes this coordinator spawns
//! first probes the machine ([`launch::preflight`]); with the sampled loops' dt_max each
//! robot's [window](crate::rate_window) is printed, and a period outside one is warned
//! about, or refused with `strict` (exit 3) before anything is served or spawned.

use super::launch;
use super::spawn::bin_dir;
use super::{RunError, RunExit, RunSession};
use crate::rate_window::{names, outside, table, windows, Probes};

impl RunSession {
    /// Prints the robots' rate windows; `Some(exit)` when `strict` refuses the period.
    pub(super) async fn rate_check(&self) -> Result<Option<RunExit>, RunError> {
        let probes = if launch::wants_preflight(&self.opts, &self.fleet) {
            let dir = bin_dir(self.opts.bin_dir.as_deref())?;
            launch::preflight(&self.fleet, &dir).await
        } else {
            Probes::default()
        };
        let dt = self.fleet.manifest.run.dt;
        let ws = windows(&self.fleet.robots, &self.sampled, &probes);
        eprint!("{}", table(&ws, dt));
        let out = outside(&ws, dt);
        if out.is_empty() {
            return Ok(None);
        }
        let robots = names(&out.iter().map(|w| w.robot.as_str()).collect::<Vec<_>>());
        if self.opts.strict {
            eprintln!(
                "--strict: refusing to start: dt = {:.2} ms is outside the rate window of {robots}",
                dt * 1e3
            );
            return Ok(Some(RunExit::Infeasible));
        }
        eprintln!(
            "warning: dt = {:.2} ms is outside the rate window of {robots}: their guarantee may not hold on this machine (--strict refuses)",
            dt * 1e3
        );
        Ok(None)
    }
}
