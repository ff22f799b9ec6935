//! Step 0, preparing: the fleet loaded with the command line's overrides, its feasibility
//! report printed, a strict run refused when a robot is infeasible, a start outside its
//! funnel refused (unless allowed), the output folder made.

use node_runtime::node::Shutdown;
use protocol::Mode;

use super::ending::RunExit;
use super::{RunError, RunOptions, RunSession};
use crate::feasibility::{fleet_feasibility, table as feasibility_table};
use crate::fleet::Fleet;

/// Applies the time mode and duration overrides to the fleet and every robot's config.
pub fn apply_overrides(
    fleet: &mut Fleet,
    mode: Option<Mode>,
    duration: Option<f64>,
) -> Result<(), RunError> {
    let mut run = fleet.run().clone();
    if let Some(m) = mode {
        run.mode = m;
    }
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(RunError::Failed(format!(
                "--duration {d}: must be finite and > 0"
            )));
        }
        run.duration = d;
    }
    fleet.set_run(run);
    Ok(())
}

impl RunSession {
    /// The session of a run, or the exit of a run refused before it starts (an invalid
    /// manifest, printed; an infeasible robot with `strict`; a start outside its funnel without
    /// `allow_outside_funnel`).
    pub fn prepare(
        opts: RunOptions,
        shutdown: Shutdown,
    ) -> Result<Result<RunSession, RunExit>, RunError> {
        let loaded = match &opts.manifest {
            Some(p) => Fleet::load_file(p),
            None => Fleet::default_fleet(),
        };
        let mut fleet = match loaded {
            Ok(f) => f,
            Err(e) => {
                eprintln!("{e}");
                return Ok(Err(RunExit::Invalid));
            }
        };
        apply_overrides(&mut fleet, opts.time_mode, opts.duration)?;
        let feas = fleet_feasibility(&fleet);
        eprint!("{}", feasibility_table(&feas));
        if opts.strict && feas.iter().any(|f| !f.report.feasible) {
            eprintln!("--strict: refusing to start with infeasible robots");
            return Ok(Err(RunExit::Infeasible));
        }
        if crate::start_funnel::refuse_start(&fleet, opts.allow_outside_funnel) {
            return Ok(Err(RunExit::Infeasible));
        }
        if let Some(dir) = &opts.out {
            std::fs::create_dir_all(dir)
                .map_err(RunError::io(format!("creating {}", dir.display())))?;
        }
        Ok(Ok(RunSession::new(opts, fleet, feas, shutdown)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_reach_every_robots_config() {
        let mut fleet = Fleet::default_fleet().expect("demo fleet");
        apply_overrides(&mut fleet, Some(Mode::Realtime), Some(2.5)).expect("valid");
        assert_eq!(fleet.manifest.run.mode, Mode::Realtime);
        assert_eq!(fleet.manifest.run.duration, 2.5);
        for r in &fleet.robots {
            assert_eq!(
                (r.run.mode, r.run.duration),
                (Mode::Realtime, 2.5),
                "{}",
                r.id
            );
        }
    }

    #[test]
    fn a_duration_must_be_finite_and_positive() {
        let mut fleet = Fleet::default_fleet().expect("demo fleet");
        let before = fleet.manifest.run.duration;
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = apply_overrides(&mut fleet, None, Some(bad)).expect_err("refused");
            assert_eq!(
                e.to_string(),
                format!("--duration {bad}: must be finite and > 0")
            );
        }
        assert_eq!(fleet.manifest.run.duration, before);
    }
}
