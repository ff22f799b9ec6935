//! Unit tests of the plots: files written, glyphs rendered, data prepared.

use super::*;

/// A fresh directory under the system temp dir, removed on drop (unless
/// `PPC_PLOT_KEEP` is set, for looking at the output).
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let dir =
            std::env::temp_dir().join(format!("ppc-plot-{name}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("PPC_PLOT_KEEP").is_some() {
            eprintln!("keeping plot output in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// n axes, `ticks` ticks at 1 kHz: sinusoidal errors inside a decaying funnel, one event.
fn synthetic(robot: &str, ticks: usize, two_stage: bool, phase: f64) -> RobotSeries {
    let n = 2;
    let dt = 0.001;
    let mut s = RobotSeries {
        robot: robot.into(),
        kind: if two_stage { "scara2" } else { "omni" }.into(),
        u_bar: vec![4.0, 3.0],
        events: vec![(1.5, 2.0, "disturbance".into())],
        ..Default::default()
    };
    for k in 0..ticks {
        let t = k as f64 * dt;
        let rho: Vec<f64> = (0..n)
            .map(|i| (1.0 - 0.05) * (-1.5 * t).exp() + 0.05 + 0.02 * i as f64)
            .collect();
        let e: Vec<f64> = (0..n)
            .map(|i| 0.8 * rho[i] * (6.0 * t + phase + i as f64).sin())
            .collect();
        let u: Vec<f64> = (0..n)
            .map(|i| (3.5 * (-t).exp() * (9.0 * t + i as f64).cos()).clamp(-4.0, 4.0))
            .collect();
        s.t.push(t);
        s.e_x.push(e.clone());
        s.rho_x.push(rho.clone());
        if two_stage {
            s.e_v.push(e.iter().map(|v| 2.0 * v).collect());
            s.rho_v.push(rho.iter().map(|v| 3.0 * v).collect());
        } else {
            s.e_v.push(Vec::new());
            s.rho_v.push(Vec::new());
        }
        s.u.push(u);
        let r = [0.3 + 0.1 * (0.5 * t).cos(), 0.1 * (0.5 * t).sin()];
        s.task_ref.push(r);
        s.task
            .push([r[0] + 0.5 * e[0] * 0.05, r[1] + 0.5 * e[1] * 0.05]);
    }
    s
}

/// (width, height) from the PNG's IHDR chunk, after checking the signature.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 24, "PNG too short: {} bytes", bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR", "first chunk is not IHDR");
    let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
    let h = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    (w, h)
}

fn check_pair(paths: &[PathBuf], stem: &str, size: (u32, u32), texts: &[&str]) {
    assert_eq!(paths.len(), 2, "{paths:?}");
    assert_eq!(
        paths[0].file_name().unwrap(),
        format!("{stem}.png").as_str()
    );
    assert_eq!(
        paths[1].file_name().unwrap(),
        format!("{stem}.svg").as_str()
    );
    let png = std::fs::read(&paths[0]).unwrap();
    assert!(
        png.len() > 20_000,
        "PNG suspiciously small: {} bytes",
        png.len()
    );
    assert_eq!(png_size(&png), size);
    let svg = std::fs::read_to_string(&paths[1]).unwrap();
    assert!(svg.contains("<svg"), "no <svg> element");
    assert!(svg.trim_end().ends_with("</svg>"), "SVG not closed");
    for t in texts {
        assert!(svg.contains(t), "SVG lacks the text {t:?}");
    }
}

#[test]
fn plot_robot_two_stage_writes_png_and_svg() {
    let dir = TempDir::new("two-stage");
    let s = synthetic("scara-1", 5000, true, 0.0);
    let paths = plot_robot(&s, &dir.0).unwrap();
    check_pair(
        &paths,
        "scara-1",
        (FIG_W, TITLE_H + 3 * ROW_H + TASK_H),
        &[
            "scara-1 (scara2)",
            "axis 1: e_v within ±ρ_v",
            "axis 0: u within ±ū",
            "events: disturbance",
            "task space",
            "t (s)",
        ],
    );
}

#[test]
fn plot_robot_single_stage_omits_velocity_row() {
    let dir = TempDir::new("single-stage");
    let s = synthetic("omni-2", 5000, false, 0.3);
    let paths = plot_robot(&s, &dir.0).unwrap();
    check_pair(
        &paths,
        "omni-2",
        (FIG_W, TITLE_H + 2 * ROW_H + TASK_H),
        &["omni-2 (omni)", "axis 1: e_x within ±ρ_x"],
    );
    let svg = std::fs::read_to_string(&paths[1]).unwrap();
    assert!(
        !svg.contains("e_v within"),
        "velocity panel drawn for a single-stage robot"
    );
}

/// With a recorded disturbance the figure gains a row per axis: d(t) against the declared
/// ±d̄ (here a 1.5 sinusoid with a 4.0 step beyond d̄ = 2 on axis 0 and a 0.5 one on axis 1).
#[test]
fn plot_robot_draws_the_disturbance_against_its_bound() {
    let dir = TempDir::new("disturbance");
    let mut s = synthetic("scara-d", 5000, true, 0.0);
    s.d_bar = vec![2.0, 0.5];
    s.d =
        s.t.iter()
            .map(|&t| {
                let jerk = if (2.0..2.2).contains(&t) { 4.0 } else { 0.0 };
                vec![1.5 * t.sin() + jerk, 0.5 * t.cos()]
            })
            .collect();
    let paths = plot_robot(&s, &dir.0).unwrap();
    check_pair(
        &paths,
        "scara-d",
        (FIG_W, TITLE_H + 4 * ROW_H + TASK_H),
        &[
            "axis 0: disturbance d against ±d̄ (declared)",
            "axis 1: disturbance d against ±d̄ (declared)",
            "±d̄",
        ],
    );
    // the panel's series is the recorded d, its bound the declared d̄
    let d0 = axis_series(&s.t, &s.d, 0, |v| v);
    assert_eq!(d0.len(), s.t.len());
    assert_eq!(d0[2100], (s.t[2100], 1.5 * s.t[2100].sin() + 4.0));
    let single = synthetic("omni-d", 5000, false, 0.0);
    let with_d = RobotSeries {
        d: vec![vec![0.001, -0.001]; 5000],
        d_bar: vec![0.005, 0.005],
        ..single.clone()
    };
    let paths = plot_robot(&with_d, &dir.0).unwrap();
    check_pair(
        &paths,
        "omni-d",
        (FIG_W, TITLE_H + 3 * ROW_H + TASK_H),
        &["disturbance d"],
    );
    // no disturbance recorded (empty rows): no panel
    let without = RobotSeries {
        robot: "omni-q".into(),
        d: vec![Vec::new(); 5000],
        ..single
    };
    let paths = plot_robot(&without, &dir.0).unwrap();
    let svg = std::fs::read_to_string(&paths[1]).unwrap();
    assert!(
        !svg.contains("disturbance d"),
        "disturbance panel without data"
    );
}

#[test]
fn plot_compare_writes_both_runs() {
    let dir = TempDir::new("compare");
    let a = synthetic("scara-1", 5000, true, 0.0);
    let mut b = synthetic("scara-1", 4000, true, 1.0);
    b.e_x.iter_mut().flatten().for_each(|v| *v *= 1.2);
    let paths = plot_compare(&a, &b, "baseline", "tuned", &dir.0).unwrap();
    check_pair(
        &paths,
        "scara-1-compare",
        (FIG_W, TITLE_H + CMP_ROW_H + TASK_H),
        &[
            "baseline vs tuned",
            "axis 1: |e_x|/ρ_x",
            "tuned",
            "reference",
        ],
    );
}

#[test]
fn non_finite_values_do_not_break_plotting() {
    let dir = TempDir::new("nan");
    let mut s = synthetic("scara-9", 3000, true, 0.0);
    for k in (0..3000).step_by(7) {
        s.e_x[k][0] = f64::NAN;
        s.rho_x[k][1] = f64::INFINITY;
        s.u[k][1] = f64::NEG_INFINITY;
        s.e_v[k][0] = f64::NAN;
        s.task[k] = [f64::NAN, 0.0];
    }
    s.t[10] = f64::NAN;
    s.u_bar[0] = f64::INFINITY;
    s.events.push((f64::NAN, 1.0, "bad".into()));
    s.events.push((2.5, 2.5, "instant".into()));
    // Ragged rows and a whole axis of NaN.
    s.e_x[20].truncate(1);
    s.rho_v.iter_mut().for_each(|r| r[1] = f64::NAN);
    let paths = plot_robot(&s, &dir.0).unwrap();
    check_pair(
        &paths,
        "scara-9",
        (FIG_W, TITLE_H + 3 * ROW_H + TASK_H),
        &["scara-9"],
    );
    let mut all_nan = s.clone();
    all_nan.robot = "all-nan".into();
    all_nan.e_x.iter_mut().flatten().for_each(|v| *v = f64::NAN);
    all_nan.t.iter_mut().for_each(|v| *v = f64::NAN);
    plot_robot(&all_nan, &dir.0).unwrap();
    plot_compare(&s, &all_nan, "a", "b", &dir.0).unwrap();
}

#[test]
fn empty_series_and_odd_names_still_plot() {
    let dir = TempDir::new("empty");
    let s = RobotSeries {
        robot: "../we ird/".into(),
        ..Default::default()
    };
    let paths = plot_robot(&s, &dir.0).unwrap();
    assert_eq!(paths[0], dir.0.join("___we_ird_.png"));
    assert!(paths.iter().all(|p| p.exists()));
    let paths = plot_compare(&s, &s, "a", "b", &dir.0).unwrap();
    assert!(paths.iter().all(|p| p.exists()));
}

#[test]
fn unwritable_directory_is_reported_with_its_path() {
    let dir = TempDir::new("unwritable");
    let file = dir.0.join("regular-file");
    std::fs::write(&file, b"not a directory").unwrap();
    let target = file.join("plots");
    let s = synthetic("scara-1", 100, true, 0.0);
    let err = plot_robot(&s, &target).unwrap_err();
    assert!(matches!(err, PlotError::CreateDir { .. }), "{err:?}");
    assert!(
        err.to_string().contains(&target.display().to_string()),
        "error does not name the path: {err}"
    );
    let err = plot_compare(&s, &s, "a", "b", &target).unwrap_err();
    assert!(err.to_string().contains(&target.display().to_string()));
}

#[test]
fn downsampling_bounds_points_and_keeps_spikes() {
    let mut pts: Vec<(f64, f64)> = (0..100_000)
        .map(|k| (k as f64 * 1e-3, (k as f64 * 1e-3).sin()))
        .collect();
    pts[77_777].1 = 50.0;
    pts[12_345].1 = -40.0;
    let segs = downsample(&pts, MAX_POINTS);
    let total: usize = segs.iter().map(Vec::len).sum();
    assert!(total <= MAX_POINTS, "{total} points");
    assert_eq!(segs.len(), 1);
    let ys: Vec<f64> = segs[0].iter().map(|p| p.1).collect();
    assert!(ys.contains(&50.0) && ys.contains(&-40.0), "spike lost");
    assert!(
        segs[0].windows(2).all(|w| w[0].0 <= w[1].0),
        "time order lost"
    );

    // Short series: untouched, and each non-finite sample breaks the line.
    let short = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)];
    assert_eq!(
        downsample(&short, MAX_POINTS),
        vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
    );
    assert!(downsample(&[], MAX_POINTS).is_empty());
}

#[test]
fn long_runs_are_downsampled_for_drawing() {
    let dir = TempDir::new("long");
    let s = synthetic("scara-long", 100_000, true, 0.0);
    let started = std::time::Instant::now();
    let paths = plot_robot(&s, &dir.0).unwrap();
    let elapsed = started.elapsed();
    check_pair(
        &paths,
        "scara-long",
        (FIG_W, TITLE_H + 3 * ROW_H + TASK_H),
        &["scara-long (scara2)", "100000 ticks"],
    );
    // Every drawn line is capped at MAX_POINTS points, so the SVG stays about the size of
    // the 5000-tick one instead of growing 20-fold.
    let svg = std::fs::metadata(&paths[1]).unwrap().len();
    assert!(svg < 3_000_000, "SVG is {svg} bytes: not downsampled?");
    eprintln!("100k ticks plotted in {elapsed:?}, SVG {svg} bytes");
}

#[test]
fn embedded_font_rasterizes_text() {
    assert!(ensure_font());
    let (w, h) = (240u32, 60u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let style = TextStyle::from((FONT_FAMILY, 32).into_font()).color(&BLACK);
        root.draw_text("e_x ±ρ", &style, (10, 10)).unwrap();
        root.present().unwrap();
    }
    let dark = buf
        .chunks(3)
        .filter(|px| px.iter().all(|&c| c < 100))
        .count();
    assert!(dark > 150, "only {dark} dark pixels: glyphs not rendered");
}

#[test]
fn file_stems_are_sanitized() {
    assert_eq!(file_stem("scara-1_a", ""), "scara-1_a");
    assert_eq!(file_stem("a/b c.d", "-compare"), "a_b_c_d-compare");
    assert_eq!(file_stem("", ""), "robot");
}
