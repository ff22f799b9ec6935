//! The two figures: one robot's run ([`super::plot_robot`]) and the same robot in two runs
//! ([`super::plot_compare`]).

use super::*;

pub(super) struct RobotFigure<'a> {
    pub(super) s: &'a RobotSeries,
}

impl RobotFigure<'_> {
    pub(super) fn time_rows(&self) -> u32 {
        match (axis_count(self.s), two_stage(self.s)) {
            (0, _) => 0,
            (_, true) => 3 + u32::from(has_disturbance(self.s)),
            (_, false) => 2 + u32::from(has_disturbance(self.s)),
        }
    }
}

impl Figure for RobotFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let task = if has_task(self.s) { TASK_H } else { 0 };
        let body = (self.time_rows() * ROW_H + task).max(ROW_H);
        (FIG_W, TITLE_H + body)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let s = self.s;
        root.fill(&WHITE).map_err(de)?;
        let (header, body) = root.split_vertically(TITLE_H);
        header
            .titled(
                &format!("{} — {}", who(s), span_text(s)),
                (FONT_FAMILY, TITLE_PT),
            )
            .map_err(de)?;

        let n = axis_count(s);
        let rows = self.time_rows();
        if rows == 0 && !has_task(s) {
            return no_data(&body);
        }
        let (time_area, task_area) = if rows == 0 {
            (None, Some(body))
        } else if has_task(s) {
            let (a, b) = body.split_vertically(rows * ROW_H);
            (Some(a), Some(b))
        } else {
            (Some(body), None)
        };

        let x = time_range(&[&s.t]);
        if let Some(area) = time_area {
            let panels = area.split_evenly((rows as usize, n));
            for axis in 0..n {
                let column: Vec<_> = (0..rows as usize)
                    .filter_map(|r| panels.get(r * n + axis))
                    .collect();
                self.draw_axis(&column, axis, x)?;
            }
        }
        if let Some(area) = task_area {
            self.draw_task(area, x)?;
        }
        Ok(())
    }
}

impl RobotFigure<'_> {
    /// One axis's column of time panels, top to bottom: e_x in its funnel, e_v in its
    /// funnel (two-stage robots), u within its bound, the disturbance d against the declared
    /// ±d̄ (robots with a scripted disturbance).
    fn draw_axis<DB: DrawingBackend>(
        &self,
        column: &[&DrawingArea<DB, Shift>],
        axis: usize,
        x: (f64, f64),
    ) -> Result<(), String> {
        let (s, name) = (self.s, who(self.s));
        let mut row = 0;
        let panel = |r: usize| column.get(r).copied();
        if let Some(p) = panel(row) {
            funnel_panel(
                p,
                &format!("{name} — axis {axis}: e_x within ±ρ_x"),
                x,
                &axis_series(&s.t, &s.e_x, axis, |v| v),
                &axis_series(&s.t, &s.rho_x, axis, |v| v),
                &s.events,
                "e_x",
                "±ρ_x",
            )?;
        }
        row += 1;
        if two_stage(s) {
            if let Some(p) = panel(row) {
                funnel_panel(
                    p,
                    &format!("{name} — axis {axis}: e_v within ±ρ_v"),
                    x,
                    &axis_series(&s.t, &s.e_v, axis, |v| v),
                    &axis_series(&s.t, &s.rho_v, axis, |v| v),
                    &s.events,
                    "e_v",
                    "±ρ_v",
                )?;
            }
            row += 1;
        }
        if let Some(p) = panel(row) {
            bound_panel(
                p,
                &format!("{name} — axis {axis}: u within ±ū"),
                x,
                &axis_series(&s.t, &s.u, axis, |v| v),
                s.u_bar.get(axis).copied(),
                &s.events,
                ("u", "±ū"),
            )?;
        }
        row += 1;
        if has_disturbance(s) {
            if let Some(p) = panel(row) {
                bound_panel(
                    p,
                    &format!("{name} — axis {axis}: disturbance d against ±d̄ (declared)"),
                    x,
                    &axis_series(&s.t, &s.d, axis, |v| v),
                    s.d_bar.get(axis).copied(),
                    &s.events,
                    ("d", "±d̄"),
                )?;
            }
        }
        Ok(())
    }

    /// The task-space trajectory against its reference, and beside it the tracking error
    /// when there is a reference.
    fn draw_task<DB: DrawingBackend>(
        &self,
        area: DrawingArea<DB, Shift>,
        x: (f64, f64),
    ) -> Result<(), String> {
        let (s, name) = (self.s, who(self.s));
        let (left, right) = if has_task_ref(s) {
            let (l, r) = area.split_horizontally(TASK_W);
            (l, Some(r))
        } else {
            (area, None)
        };
        task_panel(
            &left,
            &format!("{name} — task space: trajectory vs reference"),
            &[("trajectory", &s.task, TRAJ)],
            &s.task_ref,
        )?;
        if let Some(right) = right {
            task_error_panel(
                &right,
                &format!("{name} — task-space tracking error"),
                x,
                &[("‖p − p_ref‖", &task_error_series(s), SIGNAL)],
                &s.events,
            )?;
        }
        Ok(())
    }
}

pub(super) struct CompareFigure<'a> {
    pub(super) a: &'a RobotSeries,
    pub(super) b: &'a RobotSeries,
    pub(super) label_a: &'a str,
    pub(super) label_b: &'a str,
}

impl CompareFigure<'_> {
    pub(super) fn axes(&self) -> usize {
        axis_count(self.a).max(axis_count(self.b))
    }

    pub(super) fn has_task(&self) -> bool {
        has_task(self.a) || has_task(self.b)
    }
}

impl Figure for CompareFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = if self.axes() > 0 { CMP_ROW_H } else { 0 };
        let task = if self.has_task() { TASK_H } else { 0 };
        (FIG_W, TITLE_H + (rows + task).max(ROW_H))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (a, b) = (self.a, self.b);
        root.fill(&WHITE).map_err(de)?;
        let (header, body) = root.split_vertically(TITLE_H);
        let mut title = who(a);
        if b.robot != a.robot {
            title = format!("{title} / {}", who(b));
        }
        header
            .titled(
                &format!("{title} — {} vs {}", self.label_a, self.label_b),
                (FONT_FAMILY, TITLE_PT),
            )
            .map_err(de)?;

        let n = self.axes();
        if n == 0 && !self.has_task() {
            return no_data(&body);
        }
        let (axes_area, task_area) = match (n > 0, self.has_task()) {
            (true, true) => {
                let (x, y) = body.split_vertically(CMP_ROW_H);
                (Some(x), Some(y))
            }
            (true, false) => (Some(body), None),
            (false, _) => (None, Some(body)),
        };

        let x = time_range(&[&a.t, &b.t]);
        let name = &a.robot;
        if let Some(area) = axes_area {
            let panels = area.split_evenly((1, n));
            for (axis, p) in panels.iter().enumerate() {
                let ra = ratio_series(&a.t, &a.e_x, &a.rho_x, axis);
                let rb = ratio_series(&b.t, &b.e_x, &b.rho_x, axis);
                ratio_panel(
                    p,
                    &format!("{name} — axis {axis}: |e_x|/ρ_x"),
                    x,
                    &[(self.label_a, &ra, RUN_A), (self.label_b, &rb, RUN_B)],
                )?;
            }
        }

        if let Some(area) = task_area {
            let reference = if has_task_ref(a) {
                &a.task_ref
            } else {
                &b.task_ref
            };
            let with_err = has_task_ref(a) || has_task_ref(b);
            let (left, right) = if with_err {
                let (l, r) = area.split_horizontally(TASK_W);
                (l, Some(r))
            } else {
                (area, None)
            };
            task_panel(
                &left,
                &format!("{name} — task space: trajectories vs reference"),
                &[
                    (self.label_a, &a.task, RUN_A),
                    (self.label_b, &b.task, RUN_B),
                ],
                reference,
            )?;
            if let Some(right) = right {
                let (ea, eb) = (task_error_series(a), task_error_series(b));
                task_error_panel(
                    &right,
                    &format!("{name} — task-space tracking error"),
                    x,
                    &[(self.label_a, &ea, RUN_A), (self.label_b, &eb, RUN_B)],
                    &[],
                )?;
            }
        }
        Ok(())
    }
}
