//! `coordinator check`: validation and the feasibility report.

use std::path::PathBuf;

use coordinator::feasibility::{fleet_feasibility, table};
use coordinator::fleet::Fleet;
use coordinator::joint_limits::{self, fleet_limit_flags};
use coordinator::model_bounds::{self, estimate_fleet};
use coordinator::rate_window::{self, windows, Probes, RateWindow};
use coordinator::sampled::{self, fleet_sampled, RaisedFloor};
use coordinator::session::launch::probe;
use coordinator::session::prepare::apply_overrides;
use coordinator::session::spawn::bin_dir;
use coordinator::start_funnel::{self, RobotStart};
use plant_sim::bounds::EstimateOptions;

use crate::ExitCode;

/// `coordinator check` arguments.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The fleet manifest (default: the embedded demo fleet).
    pub manifest: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also estimate m̲, m̲_i and V_M from each robot's plant model over its joint range and
    /// |v| <= v_bar, print them beside the declared values, and flag optimistic ones
    /// (exit 4 when some declared bound is more optimistic than the model allows).
    #[arg(long)]
    pub estimate_bounds: bool,
    /// Random samples per robot for --estimate-bounds (before local refinement).
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub samples: u64,
    /// For the sampled-data condition: ticks by which a command is applied late (0: the
    /// tick it answers; 1 halves the gain the loop tolerates).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=100))]
    pub late_ticks: u32,
    /// Report the fleet with every funnel floor raised to the q_min that keeps its sampled
    /// loop contractive for the run (what `run --sampled-floor` runs).
    #[arg(long)]
    pub sampled_floor: bool,
    /// Check the run with this duration (s) instead of the manifest's.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Check the run at this period dt (s) instead of the manifest's.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Warn about, instead of failing on (exit 3), a robot whose initial error is outside its
    /// funnel (|e(0)| ≥ ρ(0) on some axis and stage).
    #[arg(long)]
    pub allow_outside_funnel: bool,
    /// Probe this machine as `run`'s realtime preflight does (about a second per loop
    /// placement: tick wake-ups, Zenoh round trips through `zenoh-pingpong`) and print each
    /// robot's rate window with its lower end, the shortest period the machine holds.
    #[arg(long)]
    pub preflight: bool,
    /// With --preflight: where `zenoh-pingpong` is (default: next to this binary).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
}

/// The start report in the JSON document: every robot's e(0) and ρ(0) per axis and stage.
fn start_json(starts: &[RobotStart], allow: bool) -> serde_json::Value {
    serde_json::json!({
        "inside": start_funnel::all_inside(starts),
        "allow_outside_funnel": allow,
        "outside": start_funnel::outside_lines(starts),
        "robots": starts,
    })
}

pub fn check(args: CheckArgs) -> anyhow::Result<ExitCode> {
    let fleet = match &args.manifest {
        Some(p) => Fleet::load_file(p),
        None => Fleet::default_fleet(),
    };
    let mut fleet = match fleet {
        Ok(f) => f,
        Err(e) => {
            print_invalid(&e, args.json)?;
            return Ok(ExitCode::Invalid);
        }
    };
    if let Err(e) = apply_overrides(&mut fleet, None, args.duration, args.dt) {
        eprintln!("{e}");
        return Ok(ExitCode::Invalid);
    }
    let raised = if args.sampled_floor {
        fleet.raise_sampled_floors(args.late_ticks)
    } else {
        Vec::new()
    };
    let probes = if args.preflight {
        let dir = bin_dir(args.bin_dir.as_deref())?;
        let run = &fleet.manifest.run;
        let in_plant = fleet.robots.iter().any(|r| r.in_plant());
        let separate = fleet.robots.iter().any(|r| !r.in_plant());
        probe(&dir, run.dt, run.miss_budget, in_plant, separate)
    } else {
        Probes::default()
    };
    let r = Reports::of(&fleet, &args, raised, probes);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r.json(&fleet, &args)?)?);
    } else {
        print!("{}", r.text(args.allow_outside_funnel));
    }
    Ok(r.exit_code(args.allow_outside_funnel))
}

/// An invalid manifest's issues, as text on stderr or as JSON.
fn print_invalid(e: &protocol::manifest::ManifestError, json: bool) -> anyhow::Result<()> {
    if json {
        let issues: Vec<_> = e
            .issues
            .iter()
            .map(|i| serde_json::json!({"path": i.path, "message": i.message}))
            .collect();
        let doc = serde_json::json!({"valid": false, "source": e.source_name, "issues": issues});
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        eprint!("{e}");
    }
    Ok(())
}

/// Everything `check` reports on a valid fleet.
struct Reports {
    feasibility: Vec<coordinator::feasibility::RobotFeasibility>,
    sampled: Vec<sampled::RobotSampled>,
    raised: Vec<RaisedFloor>,
    starts: Vec<RobotStart>,
    limit_flags: Vec<coordinator::joint_limits::LimitFlag>,
    /// The preflight's probes (empty without --preflight) and each robot's rate window.
    probes: Probes,
    rate: Vec<RateWindow>,
    dt: f64,
    budget: f64,
    estimates: Option<(Vec<model_bounds::RobotBounds>, Vec<model_bounds::Skipped>)>,
}

impl Reports {
    fn of(fleet: &Fleet, args: &CheckArgs, raised: Vec<RaisedFloor>, probes: Probes) -> Self {
        let estimates = args.estimate_bounds.then(|| {
            let opts = EstimateOptions {
                samples: args.samples as usize,
                ..EstimateOptions::default()
            };
            estimate_fleet(&fleet.robots, opts)
        });
        let sampled = fleet_sampled(&fleet.robots, args.late_ticks);
        Reports {
            feasibility: fleet_feasibility(fleet),
            rate: windows(&fleet.robots, &sampled, &probes),
            sampled,
            raised,
            starts: start_funnel::fleet_start(fleet),
            limit_flags: fleet_limit_flags(&fleet.robots),
            probes,
            dt: fleet.manifest.run.dt,
            budget: fleet.manifest.run.miss_budget,
            estimates,
        }
    }

    fn feasible(&self) -> bool {
        self.feasibility.iter().all(|r| r.report.feasible)
            && !self.limit_flags.iter().any(|f| f.breaks_feasibility())
    }

    fn sampled_holds(&self) -> bool {
        self.sampled.iter().all(|r| r.report.holds)
    }

    fn optimistic(&self) -> bool {
        let est = self.estimates.as_ref();
        est.is_some_and(|(b, _)| b.iter().any(|r| !r.optimistic.is_empty()))
    }

    fn exit_code(&self, allow_outside: bool) -> ExitCode {
        let start_refused = !start_funnel::all_inside(&self.starts) && !allow_outside;
        if !self.feasible() || start_refused {
            ExitCode::Infeasible
        } else if !self.sampled_holds() {
            ExitCode::SampledLimit
        } else if self.optimistic() {
            ExitCode::Optimistic
        } else {
            ExitCode::Ok
        }
    }

    fn json(&self, fleet: &Fleet, args: &CheckArgs) -> anyhow::Result<serde_json::Value> {
        let mut doc = serde_json::json!({"valid": true, "fleet": fleet.name(),
            "feasible": self.feasible(), "robots": self.feasibility,
            "sampled": {"holds": self.sampled_holds(), "robots": self.sampled,
                        "raised": raised_json(&self.raised)}});
        doc["start"] = start_json(&self.starts, args.allow_outside_funnel);
        doc["joint_limits"] = serde_json::to_value(&self.limit_flags)?;
        let fits: Vec<_> = self.rate.iter().map(|w| w.fit(self.dt)).collect();
        doc["rate_window"] = serde_json::json!({"dt": self.dt, "robots": self.rate, "fit": fits,
            "preflight": [&self.probes.tick, &self.probes.zenoh]});
        if let Some((b, skipped)) = &self.estimates {
            doc["estimated_bounds"] = serde_json::json!({"optimistic": self.optimistic(),
                "robots": b, "skipped": skipped});
        }
        Ok(doc)
    }

    fn text(&self, allow_outside: bool) -> String {
        let mut s = table(&self.feasibility);
        s.push('\n');
        s += &raised_lines(&self.raised);
        s += &sampled::table(&self.sampled);
        s.push('\n');
        for p in self.probes.tick.iter().chain(&self.probes.zenoh) {
            s += &format!("{}\n", p.line(self.dt, self.budget));
        }
        s += &rate_window::table(&self.rate, self.dt);
        s.push('\n');
        s += &start_funnel::table(&self.starts);
        if let Some(l) = start_funnel::verdict_line(&self.starts, allow_outside) {
            s += &format!("{l}\n");
        }
        s += &joint_limits::table(&self.limit_flags);
        if let Some((b, skipped)) = &self.estimates {
            s.push('\n');
            s += &model_bounds::table(b, skipped);
        }
        s
    }
}

fn raised_json(raised: &[RaisedFloor]) -> serde_json::Value {
    raised
        .iter()
        .map(
            |r| serde_json::json!({"robot": r.robot, "field": r.field, "from": r.from, "to": r.to}),
        )
        .collect()
}

fn raised_lines(raised: &[RaisedFloor]) -> String {
    raised.iter().map(|r| format!("{r}\n")).collect()
}
