//! Drawing a [`Figure`] into a PNG and an SVG file.

use super::*;

/// A figure that can be drawn on any plotters backend.
pub(super) trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

pub(super) fn de<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Draws `fig` into `dir/<stem>.png` and `dir/<stem>.svg`.
pub(super) fn render<F: Figure>(
    dir: &Path,
    stem: &str,
    fig: &F,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    if !ensure_font() {
        return Err(PlotError::Font { path: png });
    }
    let size = fig.size();

    let drawn = {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        fig.draw(&root).and_then(|()| root.present().map_err(de))
    };
    if let Err(message) = drawn {
        // The backend may have saved a partial image on drop: do not leave it behind.
        let _ = std::fs::remove_file(&png);
        return Err(PlotError::Draw { path: png, message });
    }

    let mut text = String::new();
    let drawn = {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        fig.draw(&root).and_then(|()| root.present().map_err(de))
    };
    if let Err(message) = drawn {
        return Err(PlotError::Draw { path: svg, message });
    }
    std::fs::write(&svg, text).map_err(|source| PlotError::Write {
        path: svg.clone(),
        source,
    })?;
    Ok(vec![png, svg])
}

/// `robot` reduced to `[A-Za-z0-9_-]` (others become `_`), never empty, plus `suffix`.
pub(super) fn file_stem(robot: &str, suffix: &str) -> String {
    let mut stem: String = robot
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() {
        stem.push_str("robot");
    }
    stem.push_str(suffix);
    stem
}
