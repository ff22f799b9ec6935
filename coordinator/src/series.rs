//! One robot's recorded time series, as the summary collects them and the plots draw them.

/// One robot's recorded time series, ready to plot.
#[derive(Debug, Clone, Default)]
pub struct RobotSeries {
    pub robot: String,
    /// e.g. "scara2" or "omni"; used in titles.
    pub kind: String,
    pub t: Vec<f64>,
    /// e_x per tick, each of length n (axes).
    pub e_x: Vec<Vec<f64>>,
    pub rho_x: Vec<Vec<f64>>,
    /// e_v / rho_v per tick; inner vectors are EMPTY for single-stage (velocity-input) robots: then skip those panels.
    pub e_v: Vec<Vec<f64>>,
    pub rho_v: Vec<Vec<f64>>,
    /// the command u per tick (length n), and its bound ū (length n)
    pub u: Vec<Vec<f64>>,
    pub u_bar: Vec<f64>,
    /// the trajectory and its reference in task space (planar x-y, metres), one point per tick
    pub task: Vec<[f64; 2]>,
    pub task_ref: Vec<[f64; 2]>,
    /// event intervals to shade: (t_start, t_end, kind)
    pub events: Vec<(f64, f64, String)>,
    /// the plant's ground-truth disturbance d(t) per tick (length n), as its states report
    /// it; inner vectors are EMPTY for a robot without a scripted disturbance: then skip
    /// its panels
    pub d: Vec<Vec<f64>>,
    /// the declared bound d̄ per axis (`bounds.d_bar`)
    pub d_bar: Vec<f64>,
}
