//! `plots/*.png`: the paper's figures for one run, drawn with plotters and an embedded font
//! (DejaVu Sans), so they render on a machine with no fonts installed.
//!
//! - `trajectory.png`: robot centre and O_cam with the reference circle (Figs. 5 and 8);
//! - `errors.png`: e1, e2, e3 against time (Figs. 6 and 9-11), true and estimated;
//! - `wheels.png`: wheel speeds commanded and measured (Fig. 7);
//! - `v_over_w.png`: the ratio v / w (Fig. 12).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::log::LogRow;
use super::OutputError;

/// The embedded font used by every plot.
pub static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is embedded and known valid; a failure here would only lose the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// What the plots need of one control tick (see [`LogRow`] for units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotPoint {
    /// Simulated time, s.
    pub t: f64,
    /// Robot centre in {G}, m.
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// Tracking point O_cam in {G}, m.
    pub x_cam: f64,
    /// See `x_cam`.
    pub y_cam: f64,
    /// Estimated errors, m, m, rad.
    pub e: [f64; 3],
    /// True errors, m, m, rad.
    pub e_true: [f64; 3],
    /// SMC linear velocity, m/s.
    pub v: f64,
    /// SMC angular velocity, rad/s.
    pub w: f64,
    /// Commanded wheel speeds (right, left), rad/s.
    pub w_cmd: [f64; 2],
    /// Measured wheel speeds (right, left), rad/s.
    pub w_meas: [f64; 2],
}

impl From<&LogRow> for PlotPoint {
    fn from(r: &LogRow) -> Self {
        Self {
            t: r.t,
            x: r.x,
            y: r.y,
            x_cam: r.x_cam,
            y_cam: r.y_cam,
            e: r.e,
            e_true: r.e_true,
            v: r.v,
            w: r.w,
            w_cmd: r.w_cmd,
            w_meas: r.w_meas,
        }
    }
}

/// A run's rows thinned for plotting, in bounded memory: every row while the run has at
/// most [`Trace::DEFAULT_CAP`] of them (every shipped scenario: its plots show every row),
/// then every 2nd, 4th, ... row (the stride doubles each time the cap is reached), plus the
/// last row. A plot is at most a few thousand pixels wide, so no detail a plot can show is
/// lost, and a run of any duration holds at most the cap of points.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    kept: Vec<PlotPoint>,
    /// The last row, when it is not among `kept`.
    tail: Option<PlotPoint>,
    cap: usize,
    stride: u64,
    seen: u64,
    estimated: bool,
}

impl Default for Trace {
    fn default() -> Self {
        Self::with_cap(Self::DEFAULT_CAP)
    }
}

impl Trace {
    /// Points kept at most by [`Trace::default`] (about 5 MB; 9 minutes at 60 Hz before any
    /// thinning).
    pub const DEFAULT_CAP: usize = 1 << 15;

    /// An empty trace that keeps at most `cap` points (at least 2) before the last row.
    pub fn with_cap(cap: usize) -> Self {
        Self {
            kept: Vec::new(),
            tail: None,
            cap: cap.max(2),
            stride: 1,
            seen: 0,
            estimated: false,
        }
    }

    /// The trace of all `rows`.
    pub fn from_rows(rows: &[LogRow]) -> Self {
        let mut t = Self::default();
        for r in rows {
            t.push(r);
        }
        t
    }

    /// Adds the next row.
    pub fn push(&mut self, r: &LogRow) {
        self.estimated |= r.e != r.e_true;
        let p = PlotPoint::from(r);
        if self.seen.is_multiple_of(self.stride) {
            if self.kept.len() == self.cap {
                // Keep rows 0, 2 stride, 4 stride, ...: those at the doubled stride.
                let mut k = 0;
                self.kept.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride *= 2;
            }
            if self.seen.is_multiple_of(self.stride) {
                self.kept.push(p);
                self.tail = None;
            } else {
                self.tail = Some(p);
            }
        } else {
            self.tail = Some(p);
        }
        self.seen += 1;
    }

    /// The points to plot, in time order.
    pub fn iter(&self) -> impl Iterator<Item = &PlotPoint> + Clone {
        self.kept.iter().chain(self.tail.as_ref())
    }

    /// Number of points held (what a run keeps in memory for its plots).
    pub fn len(&self) -> usize {
        self.kept.len() + usize::from(self.tail.is_some())
    }

    /// Whether no row was added.
    pub fn is_empty(&self) -> bool {
        self.seen == 0
    }

    /// Rows added.
    pub fn rows_seen(&self) -> u64 {
        self.seen
    }

    /// One point is kept every `stride` rows.
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// Whether any row's estimated errors differ from the true ones.
    pub fn estimated(&self) -> bool {
        self.estimated
    }
}

/// Draws a plot of `w` x `h` px with `draw` into memory and writes it to `path` as a PNG: the
/// bitmap is plotters', the encoder `image`'s (plotters' own file output would build a
/// second, older `image` and its PNG encoder).
pub(crate) fn draw_png(
    path: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), OutputError>,
) -> Result<(), OutputError> {
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    let image = image::RgbImage::from_raw(w, h, rgb)
        .ok_or_else(|| plot_err(path, "the plot's pixel buffer has the wrong size"))?;
    image
        .save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| plot_err(path, e))
}

/// The legend of the series labelled in `chart`, at its upper right (for the plot at `path`).
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    path: &Path,
) -> Result<(), OutputError> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| plot_err(path, e))
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError::Plot {
        path: path.display().to_string(),
        msg: e.to_string(),
    }
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// The reference circle as a closed polyline (1 degree steps), m.
fn circle_points(center: [f64; 2], radius: f64) -> Vec<(f64, f64)> {
    (0..=360)
        .map(|k| {
            let a = (k as f64).to_radians();
            (center[0] + radius * a.cos(), center[1] + radius * a.sin())
        })
        .collect()
}

/// Centre and side (m) of a square view holding the points and the circle (equal axes).
fn square_view(
    pts: impl Iterator<Item = [f64; 2]> + Clone,
    center: [f64; 2],
    radius: f64,
) -> (f64, f64, f64) {
    let axis = |k: usize| {
        range(
            pts.clone()
                .map(move |p| p[k])
                .chain([center[k] - radius, center[k] + radius]),
        )
    };
    let ((x0, x1), (y0, y1)) = (axis(0), axis(1));
    ((x0 + x1) / 2.0, (y0 + y1) / 2.0, (x1 - x0).max(y1 - y0))
}

/// Draws all four figures into `dir` (created if missing).
pub fn write_all(
    dir: &Path,
    rows: &Trace,
    center: [f64; 2],
    radius: f64,
    title: &str,
) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
    register_font();
    trajectory(&dir.join("trajectory.png"), rows, center, radius, title)?;
    errors(&dir.join("errors.png"), rows, title)?;
    wheels(&dir.join("wheels.png"), rows, title)?;
    v_over_w(&dir.join("v_over_w.png"), rows, title)?;
    Ok(())
}

/// Figs. 5/8: trajectories of the robot centre and O_cam, and the reference circle.
pub fn trajectory(
    path: &Path,
    rows: &Trace,
    center: [f64; 2],
    radius: f64,
    title: &str,
) -> Result<(), OutputError> {
    let pts = rows.iter().flat_map(|r| [[r.x, r.y], [r.x_cam, r.y_cam]]);
    let view = square_view(pts, center, radius);
    trajectory_chart(path, rows, title, view, |chart| {
        let circle = circle_points(center, radius);
        chart
            .draw_series(LineSeries::new(circle, BLACK.stroke_width(1)))
            .map_err(|e| plot_err(path, e))?
            .label("reference circle")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        Ok(())
    })
}

/// Where a trace point puts one of the paths of a trajectory plot (m).
type PointOf = fn(&PlotPoint) -> (f64, f64);

/// The x-y chart of a trajectory plot.
type XyChart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A white plot of `root` with `caption` (text, px) and x and y axes in m over the square view
/// `(cx, cy, span)` (m), its mesh drawn (for the plot at `path`).
fn xy_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    (caption, caption_px): (String, u32),
    (cx, cy, span): (f64, f64, f64),
    path: &Path,
) -> Result<XyChart<'a, 'b>, OutputError> {
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", caption_px))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(
            cx - 0.5 * span..cx + 0.5 * span,
            cy - 0.5 * span..cy + 0.5 * span,
        )
        .map_err(|e| plot_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()
        .map_err(|e| plot_err(path, e))?;
    Ok(chart)
}

/// A trajectory plot: the track drawn by `track`, then the robot centre and O_cam over it,
/// in the square view `(cx, cy, span)` (m).
fn trajectory_chart(
    path: &Path,
    rows: &Trace,
    title: &str,
    (cx, cy, span): (f64, f64, f64),
    track: impl FnOnce(&mut XyChart<'_, '_>) -> Result<(), OutputError>,
) -> Result<(), OutputError> {
    register_font();
    draw_png(path, (800, 800), |root| {
        let caption = (format!("{title}: trajectory"), 24);
        let mut chart = xy_chart(root, caption, (cx, cy, span), path)?;
        track(&mut chart)?;
        // The robot centre, then O_cam.
        let paths: [(&str, RGBColor, PointOf); 2] = [
            ("robot centre", BLUE, |r| (r.x, r.y)),
            ("tracking point O_cam", RED, |r| (r.x_cam, r.y_cam)),
        ];
        for (label, colour, at) in paths {
            chart
                .draw_series(LineSeries::new(rows.iter().map(at), colour.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        if let Some(r) = rows.iter().next() {
            chart
                .draw_series(std::iter::once(Circle::new((r.x, r.y), 5, BLUE.filled())))
                .map_err(|e| plot_err(path, e))?;
        }
        legend(&mut chart, path)
    })
}

/// As [`write_all`] for a `path` track: the trajectory figure draws the painted path
/// (`lines`: one polyline per subpath, m in {G}) instead of a circle.
pub fn write_all_for_path(
    dir: &Path,
    rows: &Trace,
    lines: &[Vec<(f64, f64)>],
    title: &str,
) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
    register_font();
    trajectory_on_path(&dir.join("trajectory.png"), rows, lines, title)?;
    errors(&dir.join("errors.png"), rows, title)?;
    wheels(&dir.join("wheels.png"), rows, title)?;
    v_over_w(&dir.join("v_over_w.png"), rows, title)?;
    Ok(())
}

/// The trajectory of the robot centre and O_cam over the painted path (`lines`, one
/// polyline per subpath, m in {G}).
pub fn trajectory_on_path(
    path: &Path,
    rows: &Trace,
    lines: &[Vec<(f64, f64)>],
    title: &str,
) -> Result<(), OutputError> {
    let pts = rows
        .iter()
        .flat_map(|r| [[r.x, r.y], [r.x_cam, r.y_cam]])
        .chain(lines.iter().flatten().map(|&(x, y)| [x, y]));
    let axis = |k: usize| range(pts.clone().map(move |p| p[k]));
    let ((x0, x1), (y0, y1)) = (axis(0), axis(1));
    let view = ((x0 + x1) / 2.0, (y0 + y1) / 2.0, (x1 - x0).max(y1 - y0));
    trajectory_chart(path, rows, title, view, |chart| {
        for (k, line) in lines.iter().enumerate() {
            let s = chart
                .draw_series(LineSeries::new(line.iter().copied(), BLACK.stroke_width(1)))
                .map_err(|e| plot_err(path, e))?;
            if k == 0 {
                s.label("painted path")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
            }
        }
        Ok(())
    })
}

/// One named, coloured series of (t, value) points.
type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// Draws several time series in one chart.
fn time_chart(
    path: &Path,
    caption: &str,
    y_desc: &str,
    series: &[Series<'_>],
) -> Result<(), OutputError> {
    register_font();
    draw_png(path, (1000, 500), |root| {
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let (t0, t1) = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.0)));
        let (y0, y1) = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.1)));
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(t0.max(0.0)..t1, y0..y1)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(y_desc)
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (name, color, pts) in series {
            let c = *color;
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        legend(&mut chart, path)
    })
}

const DARK_GREEN: RGBColor = RGBColor(0, 140, 0);
const LIGHT_RED: RGBColor = RGBColor(240, 150, 150);
const LIGHT_BLUE: RGBColor = RGBColor(150, 150, 240);
const LIGHT_GREEN: RGBColor = RGBColor(150, 220, 150);

/// Figs. 6/9-11: tracking errors against time (true, and the estimate the SMC used).
pub fn errors(path: &Path, rows: &Trace, title: &str) -> Result<(), OutputError> {
    let s = |k: usize, est: bool| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|r| (r.t, if est { r.e[k] } else { r.e_true[k] }))
            .collect()
    };
    let estimated = rows.estimated();
    let mut series = vec![
        ("e1 (m)", RED, s(0, false)),
        ("e2 (m)", BLUE, s(1, false)),
        ("e3 (rad)", DARK_GREEN, s(2, false)),
    ];
    if estimated {
        series.insert(0, ("e1 estimated", LIGHT_RED, s(0, true)));
        series.insert(1, ("e2 estimated", LIGHT_BLUE, s(1, true)));
        series.insert(2, ("e3 estimated", LIGHT_GREEN, s(2, true)));
    }
    time_chart(path, &format!("{title}: tracking errors"), "error", &series)
}

/// Fig. 7: wheel speeds, commanded and measured.
pub fn wheels(path: &Path, rows: &Trace, title: &str) -> Result<(), OutputError> {
    let s = |f: &dyn Fn(&PlotPoint) -> f64| rows.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
    let series = vec![
        ("right commanded", RED, s(&|r| r.w_cmd[0])),
        ("left commanded", BLUE, s(&|r| r.w_cmd[1])),
        ("right measured", LIGHT_RED, s(&|r| r.w_meas[0])),
        ("left measured", LIGHT_BLUE, s(&|r| r.w_meas[1])),
    ];
    time_chart(
        path,
        &format!("{title}: wheel velocities"),
        "wheel speed (rad/s)",
        &series,
    )
}

/// Fig. 12: ratio of the SMC's linear and angular velocity. Points with |w| < 1e-3 rad/s
/// are left out (the ratio is unbounded there).
pub fn v_over_w(path: &Path, rows: &Trace, title: &str) -> Result<(), OutputError> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.w.abs() > 1e-3)
        .map(|r| (r.t, r.v / r.w))
        .collect();
    time_chart(
        path,
        &format!("{title}: v / w"),
        "v / w (m)",
        &[("v / w", BLUE, pts)],
    )
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 90, 200),
    RGBColor(220, 50, 30),
    RGBColor(120, 120, 120),
    RGBColor(0, 160, 220),
    RGBColor(240, 150, 0),
];

/// The error budget overlay of `compare`: robot-centre trajectories of several runs of one
/// scenario (`compare_trajectory.png`) and their true e2 and e3 against time
/// (`compare_errors.png`).
pub fn compare(
    dir: &Path,
    runs: &[(String, Trace)],
    center: [f64; 2],
    radius: f64,
    title: &str,
) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
    register_font();
    let path = dir.join("compare_trajectory.png");
    draw_png(&path, (800, 800), |root| {
        let pts = runs.iter().flat_map(|r| r.1.iter().map(|r| [r.x, r.y]));
        let caption = (format!("{title}: trajectories by fidelity"), 22);
        let mut chart = xy_chart(root, caption, square_view(pts, center, radius), &path)?;
        let circle = circle_points(center, radius);
        chart
            .draw_series(LineSeries::new(
                circle,
                RGBColor(200, 200, 200).stroke_width(4),
            ))
            .map_err(|e| plot_err(&path, e))?;
        for (k, (name, rows)) in runs.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|r| (r.x, r.y)),
                    c.stroke_width(2),
                ))
                .map_err(|e| plot_err(&path, e))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        legend(&mut chart, &path)
    })?;
    let series: Vec<Series<'_>> = runs
        .iter()
        .enumerate()
        .map(|(k, (name, rows))| {
            (
                name.as_str(),
                PALETTE[k % PALETTE.len()],
                rows.iter().map(|r| (r.t, r.e_true[1])).collect(),
            )
        })
        .collect();
    time_chart(
        &dir.join("compare_errors.png"),
        &format!("{title}: true e2 (m) by fidelity"),
        "e2_true (m)",
        &series,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64) -> LogRow {
        LogRow {
            x: t,
            ..crate::output::log::test_row(t)
        }
    }

    #[test]
    fn a_trace_keeps_every_row_up_to_its_cap_then_thins() {
        let mut t = Trace::with_cap(8);
        for k in 0..8 {
            t.push(&row(k as f64));
        }
        let ts: Vec<f64> = t.iter().map(|p| p.t).collect();
        assert_eq!(ts, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        assert!(!t.estimated());
        for k in 8..=20 {
            t.push(&row(k as f64));
        }
        // Stride 4 after two halvings: rows 0, 4, 8, 12, 16, 20.
        let ts: Vec<f64> = t.iter().map(|p| p.t).collect();
        assert_eq!(ts, [0.0, 4.0, 8.0, 12.0, 16.0, 20.0]);
        assert_eq!(t.stride(), 4);
        t.push(&row(21.0));
        // The last row is always there.
        assert_eq!(t.iter().last().unwrap().t, 21.0);
        assert_eq!(t.len(), 7);
        assert_eq!(t.rows_seen(), 22);
        let mut r = row(22.0);
        r.e[0] = 0.1;
        t.push(&r);
        assert!(t.estimated());
        // However long the run, at most the cap plus the last row.
        for k in 23..100_000 {
            t.push(&row(k as f64));
            assert!(t.len() <= 9);
        }
    }
}
