//! `coordinator compare`: the paper's comparison table (RMS error, max‖u‖, mean computation
//! time per step) reproduced on our plants — the bounded law, classic PPC, PID and MPC on
//! identical plants, references and disturbances, simulated in one process so the step
//! times are comparable — with the paper's numbers beside ours.

use std::fmt::Write as _;

use serde::Serialize;

use crate::fleet::Fleet;
use crate::sim::{simulate_config, SimError, Trace};

/// The paper's mobile-robot table (Intel i9-10900): (RMS error, max‖u‖, time per step in s)
/// for the nominal and the disturbed case, by law.
pub const PAPER_OMNI: [(&str, [f64; 3], [f64; 3]); 4] = [
    ("ppc-bounded", [0.018, 1.407, 0.013], [0.036, 1.142, 0.015]),
    ("ppc-classic", [0.019, 1.136, 0.012], [0.074, 5.511, 0.011]),
    ("pid", [0.052, 1.047, 0.011], [0.497, 2.408, 0.010]),
    ("mpc", [0.098, 1.032, 1.146], [1.907, 0.953, 1.092]),
];

/// One law's figures in one case.
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    /// Robot id (= the law's name in the comparison manifests).
    pub robot: String,
    /// The law.
    pub law: String,
    /// RMS of the position error norm over the run (x–y for a mobile robot, the joints for
    /// an arm).
    pub rms_error: f64,
    /// max over the run of ‖u‖ the law demanded (before its own output limit).
    pub max_u_demand: f64,
    /// max over the run of ‖u‖ sent.
    pub max_u_sent: f64,
    /// ‖ū‖ of the robot's declared command bound.
    pub u_bar_norm: f64,
    /// Worst |u_i|/ū_i of the demanded command.
    pub worst_u_ratio: f64,
    /// Worst |e_x|/ρ_x.
    pub worst_ex_ratio: f64,
    /// Ticks at which the demand exceeded ū on some axis.
    pub ticks_over_bound: u64,
    /// Mean wall time of one law step (s), all laws in the same process.
    pub step_time_s: f64,
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The figures of one trace.
pub fn row_of(robot: &str, law: &str, tr: &Trace, pos_axes: usize) -> CompareRow {
    let n = tr.rows.len().max(1) as f64;
    let rms = (tr
        .rows
        .iter()
        .map(|r| r.e_x[..pos_axes].iter().map(|e| e * e).sum::<f64>())
        .sum::<f64>()
        / n)
        .sqrt();
    let over = |r: &crate::sim::TraceRow| {
        r.u_demand
            .iter()
            .zip(&tr.u_bar)
            .map(|(u, b)| u.abs() / b)
            .fold(0.0, f64::max)
    };
    CompareRow {
        robot: robot.into(),
        law: law.into(),
        rms_error: rms,
        max_u_demand: tr
            .rows
            .iter()
            .map(|r| norm(&r.u_demand))
            .fold(0.0, f64::max),
        max_u_sent: tr.rows.iter().map(|r| norm(&r.u)).fold(0.0, f64::max),
        u_bar_norm: norm(&tr.u_bar),
        worst_u_ratio: tr.rows.iter().map(over).fold(0.0, f64::max),
        worst_ex_ratio: tr.worst_ex_ratio(),
        ticks_over_bound: tr.rows.iter().filter(|r| over(r) > 1.0).count() as u64,
        step_time_s: tr.law_step_s,
    }
}

/// Simulates every robot of `fleet` in process and returns its row and trace.
pub fn compare_fleet(fleet: &Fleet) -> Result<Vec<(CompareRow, Trace)>, SimError> {
    fleet
        .robots
        .iter()
        .map(|cfg| {
            let tr = simulate_config(cfg)?;
            let pos = match cfg.plant {
                protocol::PlantParams::Omni(_) | protocol::PlantParams::OmniDynamic(_) => 2,
                _ => cfg.dof(),
            };
            let law = format!("{:?}", cfg.law.kind()).to_lowercase();
            Ok((row_of(&cfg.id, &law, &tr, pos), tr))
        })
        .collect()
}

fn paper(robot: &str, disturbed: bool) -> Option<[f64; 3]> {
    PAPER_OMNI
        .iter()
        .find(|(l, _, _)| *l == robot)
        .map(|(_, n, d)| if disturbed { *d } else { *n })
}

/// One case of a comparison: its label in the table, its rows, and whether the paper's
/// disturbed column (rather than its nominal one) stands beside it.
#[derive(Debug, Clone, Copy)]
pub struct CompareCase<'a> {
    /// The case's label (`nominal`, `disturbed, beyond v̄`, …).
    pub label: &'a str,
    /// Its rows, one per law.
    pub rows: &'a [CompareRow],
    /// The paper's disturbed column goes beside it (else its nominal one).
    pub paper_disturbed: bool,
}

/// The Markdown table of the cases, with the paper's mobile-robot numbers beside ours when
/// `with_paper`.
pub fn markdown(title: &str, cases: &[CompareCase<'_>], with_paper: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "### {title}\n");
    let _ = writeln!(
        s,
        "| law | case | RMS error{p} | max‖u‖ demanded{p} | ‖ū‖ | worst \\|u_i\\|/ū_i | ticks over ū | worst \\|e_x\\|/ρ_x | time per step{p} |",
        p = if with_paper { " (ours / paper)" } else { "" }
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for c in cases {
        let (case, dist) = (c.label, c.paper_disturbed);
        for r in c.rows {
            let p = if with_paper {
                paper(&r.robot, dist)
            } else {
                None
            };
            let pair = |ours: String, theirs: Option<f64>, unit: &str| match theirs {
                Some(v) => format!("{ours} / {v}{unit}"),
                None => ours,
            };
            let _ = writeln!(
                s,
                "| {} | {case} | {} | {} | {:.3} | {:.2} | {} | {:.3} | {} |",
                r.robot,
                pair(format!("{:.4}", r.rms_error), p.map(|p| p[0]), ""),
                pair(format!("{:.3}", r.max_u_demand), p.map(|p| p[1]), ""),
                r.u_bar_norm,
                r.worst_u_ratio,
                r.ticks_over_bound,
                r.worst_ex_ratio,
                pair(
                    format!("{:.2} µs", r.step_time_s * 1e6),
                    p.map(|p| p[2]),
                    " s"
                ),
            );
        }
    }
    s
}
