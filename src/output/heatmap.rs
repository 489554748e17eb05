//! Sweep heatmaps: success rate and mean settle time over two swept parameters.
//!
//! Numeric axes with more than 12 distinct values (random sweeps) are binned into 8 equal
//! bins; other axes use their distinct values in sorted order. Cells with no run are left
//! white, cells with runs but no settled run are grey in the settle-time map.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::OutputError;

/// One run as the heatmaps see it: its values on the two axes and how it went.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatmapRun {
    /// The run's value of the first (x) axis key, as text (a number or any other value).
    pub a: String,
    /// The run's value of the second (y) axis key, as text.
    pub b: String,
    /// Whether the run counts as a success.
    pub success: bool,
    /// The run's settle time, s (`None` if it never settled).
    pub settle_time: Option<f64>,
}

/// Discretises one axis: (labels, cell index of each row).
fn axis(values: &[&str]) -> (Vec<String>, Vec<usize>) {
    let nums: Option<Vec<f64>> = values.iter().map(|v| v.parse::<f64>().ok()).collect();
    let mut distinct: Vec<&str> = values.to_vec();
    distinct.sort();
    distinct.dedup();
    match nums {
        Some(n) if distinct.len() > 12 => {
            let lo = n.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = n.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let bins = 8usize;
            let w = ((hi - lo) / bins as f64).max(f64::MIN_POSITIVE);
            let idx = n
                .iter()
                .map(|x| (((x - lo) / w) as usize).min(bins - 1))
                .collect();
            let labels = (0..bins)
                .map(|b| format!("{:.3}", lo + (b as f64 + 0.5) * w))
                .collect();
            (labels, idx)
        }
        Some(n) => {
            let mut vals: Vec<f64> = n.clone();
            vals.sort_by(f64::total_cmp);
            vals.dedup();
            let idx = n
                .iter()
                .map(|x| vals.iter().position(|v| v == x).unwrap_or(0))
                .collect();
            (vals.iter().map(|v| format!("{v}")).collect(), idx)
        }
        None => {
            let idx = values
                .iter()
                .map(|v| distinct.iter().position(|d| d == v).unwrap_or(0))
                .collect();
            (distinct.iter().map(|s| s.to_string()).collect(), idx)
        }
    }
}

/// Writes `success_rate.png` and `settle_time.png` into `dir`: the runs binned over the axes
/// `name_a` (x) and `name_b` (y).
pub fn write_heatmaps(
    dir: &Path,
    rows: &[HeatmapRun],
    name_a: &str,
    name_b: &str,
) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
    let va: Vec<&str> = rows.iter().map(|r| r.a.as_str()).collect();
    let vb: Vec<&str> = rows.iter().map(|r| r.b.as_str()).collect();
    let (la, xa) = axis(&va);
    let (lb, xb) = axis(&vb);
    let mut count = vec![vec![0usize; lb.len()]; la.len()];
    let mut ok = vec![vec![0usize; lb.len()]; la.len()];
    let mut settle = vec![vec![(0.0f64, 0usize); lb.len()]; la.len()];
    for (k, r) in rows.iter().enumerate() {
        let (i, j) = (xa[k], xb[k]);
        count[i][j] += 1;
        if r.success {
            ok[i][j] += 1;
        }
        if let Some(t) = r.settle_time {
            settle[i][j].0 += t;
            settle[i][j].1 += 1;
        }
    }
    let rate: Vec<Vec<Option<f64>>> = (0..la.len())
        .map(|i| {
            (0..lb.len())
                .map(|j| (count[i][j] > 0).then(|| ok[i][j] as f64 / count[i][j] as f64))
                .collect()
        })
        .collect();
    let st: Vec<Vec<Option<f64>>> = (0..la.len())
        .map(|i| {
            (0..lb.len())
                .map(|j| match (count[i][j], settle[i][j]) {
                    (0, _) => None,
                    (_, (_, 0)) => Some(f64::NAN),
                    (_, (s, n)) => Some(s / n as f64),
                })
                .collect()
        })
        .collect();
    draw(
        &dir.join("success_rate.png"),
        "success rate",
        &rate,
        &la,
        &lb,
        name_a,
        name_b,
        Some((0.0, 1.0)),
    )?;
    draw(
        &dir.join("settle_time.png"),
        "mean settle time (s)",
        &st,
        &la,
        &lb,
        name_a,
        name_b,
        None,
    )
}

fn color(t: f64) -> RGBColor {
    // Dark blue (0) -> yellow (1).
    let t = t.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(40.0, 250.0), lerp(30.0, 220.0), lerp(120.0, 40.0))
}

#[allow(clippy::too_many_arguments)]
fn draw(
    path: &Path,
    title: &str,
    cells: &[Vec<Option<f64>>],
    la: &[String],
    lb: &[String],
    name_a: &str,
    name_b: &str,
    range: Option<(f64, f64)>,
) -> Result<(), OutputError> {
    super::plots::register_font();
    let err = |e: &dyn std::fmt::Display| OutputError::Plot {
        path: path.display().to_string(),
        msg: e.to_string(),
    };
    let (lo, hi) = range.unwrap_or_else(|| {
        let vals = cells.iter().flatten().flatten().filter(|v| v.is_finite());
        let lo = vals.clone().fold(f64::INFINITY, |a, b| a.min(*b));
        let hi = vals.fold(f64::NEG_INFINITY, |a, b| a.max(*b));
        if lo.is_finite() {
            (lo, hi.max(lo + 1e-9))
        } else {
            (0.0, 1.0)
        }
    });
    super::plots::draw_png(path, (900, 700), |root| {
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (na, nb) = (la.len().max(1), lb.len().max(1));
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{title} over {name_a} x {name_b}"),
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((0..na - 1).into_segmented(), (0..nb - 1).into_segmented())
            .map_err(|e| err(&e))?;
        let la2 = la.to_vec();
        let lb2 = lb.to_vec();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(name_a)
            .y_desc(name_b)
            .x_labels(na)
            .y_labels(nb)
            .x_label_formatter(&move |x| match x {
                SegmentValue::CenterOf(i) => la2.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .y_label_formatter(&move |y| match y {
                SegmentValue::CenterOf(j) => lb2.get(*j).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .draw()
            .map_err(|e| err(&e))?;
        for (i, col) in cells.iter().enumerate() {
            for (j, c) in col.iter().enumerate() {
                let Some(v) = c else { continue };
                let fill = if v.is_finite() {
                    color((v - lo) / (hi - lo))
                } else {
                    RGBColor(170, 170, 170)
                };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [
                            (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                            (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                        ],
                        fill.filled(),
                    )))
                    .map_err(|e| err(&e))?;
                let label = if v.is_finite() {
                    format!("{v:.2}")
                } else {
                    "never".to_string()
                };
                let ink = if v.is_finite() && (v - lo) / (hi - lo) > 0.6 {
                    BLACK
                } else {
                    WHITE
                };
                chart
                    .draw_series(std::iter::once(Text::new(
                        label,
                        (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)),
                        ("sans-serif", 14)
                            .into_font()
                            .color(&ink)
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    )))
                    .map_err(|e| err(&e))?;
            }
        }
        Ok(())
    })
}

/// One line of a curve plot: a legend label and `(x label, y)` points in order.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveLine {
    /// Legend label.
    pub label: String,
    /// Points: the x value as text (a number places it on a numeric axis) and y in [0, 1].
    pub points: Vec<(String, f64)>,
}

/// Writes `dir/name`: success rate (0..1) against `x_name`, one line per [`CurveLine`], with
/// the 0.5 level dashed. Numeric x values are placed on a numeric axis; otherwise the points
/// are evenly spaced in order.
pub fn write_curves(
    dir: &Path,
    name: &str,
    lines: &[CurveLine],
    x_name: &str,
) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
    let path = dir.join(name);
    super::plots::register_font();
    let err = |e: &dyn std::fmt::Display| OutputError::Plot {
        path: path.display().to_string(),
        msg: e.to_string(),
    };
    let numeric: Option<Vec<Vec<f64>>> = lines
        .iter()
        .map(|l| {
            l.points
                .iter()
                .map(|(x, _)| x.parse::<f64>().ok())
                .collect()
        })
        .collect();
    let xs: Vec<Vec<f64>> = numeric.unwrap_or_else(|| {
        lines
            .iter()
            .map(|l| (0..l.points.len()).map(|i| i as f64).collect())
            .collect()
    });
    let all = xs.iter().flatten().copied();
    let lo = all.clone().fold(f64::INFINITY, f64::min);
    let hi = all.fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() {
        let pad = ((hi - lo) * 0.05).max(1e-9);
        (lo - pad, hi + pad)
    } else {
        (0.0, 1.0)
    };
    super::plots::draw_png(&path, (900, 600), |root| {
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(root)
            .caption(format!("success rate against {x_name}"), ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, -0.02f64..1.02f64)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_name)
            .y_desc("success rate")
            .draw()
            .map_err(|e| err(&e))?;
        chart
            .draw_series(DashedLineSeries::new(
                [(lo, 0.5), (hi, 0.5)],
                6,
                4,
                RGBColor(120, 120, 120).stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        for (k, (l, x)) in lines.iter().zip(&xs).enumerate() {
            let c = Palette99::pick(k).to_rgba();
            let pts: Vec<(f64, f64)> = x
                .iter()
                .copied()
                .zip(l.points.iter().map(|p| p.1))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(l.label.clone())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 4, c.filled())))
                .map_err(|e| err(&e))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        Ok(())
    })
}
