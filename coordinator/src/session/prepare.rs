//! Step 0, preparing: the fleet loaded with the command line's overrides, its feasibility
//! report printed, a strict run refused when a robot is infeasible, a start outside its
//! funnel refused (unless allowed), the output folder made.

use node_runtime::node::Shutdown;
use protocol::Mode;

use super::ending::RunExit;
use super::{RunError, RunOptions, RunSession};
use crate::feasibility::{fleet_feasibility, table as feasibility_table};
use crate::fleet::Fleet;
use crate::sampled::{fleet_sampled, table as sampled_table};

/// Applies the time mode, duration and period overrides to the fleet and every robot's
/// config (nothing is applied when one is refused).
pub fn apply_overrides(
    fleet: &mut Fleet,
    mode: Option<Mode>,
    duration: Option<f64>,
    dt: Option<f64>,
) -> Result<(), RunError> {
    let mut run = fleet.run().clone();
    if let Some(m) = mode {
        run.mode = m;
    }
    for (flag, v) in [("--duration", duration), ("--dt", dt)] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(RunError::Failed(format!(
                "{flag} {v}: must be finite and > 0"
            )));
        }
    }
    run.duration = duration.unwrap_or(run.duration);
    run.dt = dt.unwrap_or(run.dt);
    if run.dt > run.duration {
        return Err(RunError::Failed(format!(
            "--dt {}: longer than the run's duration {} s",
            run.dt, run.duration
        )));
    }
    if run.mode == Mode::Realtime && run.dt < 1e-4 {
        return Err(RunError::Failed(format!(
            "--dt {}: below the 100 µs realtime mode can tick",
            run.dt
        )));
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
        apply_overrides(&mut fleet, opts.time_mode, opts.duration, opts.dt)?;
        if opts.sampled_floor {
            for r in fleet.raise_sampled_floors(0) {
                eprintln!("--sampled-floor: {r}");
            }
        }
        let feas = fleet_feasibility(&fleet);
        eprint!("{}", feasibility_table(&feas));
        let sampled = fleet_sampled(&fleet.robots, 0);
        eprint!("{}", sampled_table(&sampled));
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
        Ok(Ok(RunSession::new(opts, fleet, feas, sampled, shutdown)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_reach_every_robots_config() {
        let mut fleet = Fleet::default_fleet().expect("demo fleet");
        apply_overrides(&mut fleet, Some(Mode::Realtime), Some(2.5), None).expect("valid");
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
            let e = apply_overrides(&mut fleet, None, Some(bad), None).expect_err("refused");
            assert_eq!(
                e.to_string(),
                format!("--duration {bad}: must be finite and > 0")
            );
            let e = apply_overrides(&mut fleet, None, None, Some(bad)).expect_err("refused");
            assert_eq!(e.to_string(), format!("--dt {bad}: must be finite and > 0"));
        }
        assert_eq!(fleet.manifest.run.duration, before);
        let dt = fleet.manifest.run.dt;
        let e = apply_overrides(&mut fleet, None, Some(0.5), Some(1.0)).expect_err("refused");
        assert_eq!(
            e.to_string(),
            "--dt 1: longer than the run's duration 0.5 s"
        );
        assert_eq!(
            (fleet.manifest.run.duration, fleet.manifest.run.dt),
            (before, dt)
        );
        apply_overrides(&mut fleet, Some(Mode::Lockstep), None, Some(1e-4)).expect("valid");
        assert!(fleet.robots.iter().all(|r| r.run.dt == 1e-4));
    }
}
