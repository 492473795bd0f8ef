//! A parameter study's files: its table (`study.csv`, RFC 4180 through the `csv` crate, with
//! `#` comment lines above the header) and its figures of one quantity against the
//! parameters: a heat map over two parameters (cells on a grid, coloured points otherwise)
//! and a row of scatter panels, one per parameter, for more. The study layer shapes the
//! data; this module only draws and writes it, atomically.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{
    PlotError, axis_exponent, palette, render_both, tick_text, viridis, with_exponent,
};
use super::{ReportError, write_atomic};

/// Writes a table to `path`: `comments` as `# ` lines, then the header, then the rows.
pub fn write_table(
    path: &Path,
    comments: &[String],
    header: &[String],
    rows: &[Vec<String>],
) -> Result<(), ReportError> {
    let io = |e: std::io::Error| ReportError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let mut text = String::new();
    for c in comments {
        for line in c.lines() {
            text.push_str("# ");
            text.push_str(line);
            text.push('\n');
        }
    }
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    let csv_err = |e: csv::Error| io(std::io::Error::other(e.to_string()));
    w.write_record(header).map_err(csv_err)?;
    for r in rows {
        w.write_record(r).map_err(csv_err)?;
    }
    let body = w
        .into_inner()
        .map_err(|e| io(std::io::Error::other(e.to_string())))?;
    let mut bytes = text.into_bytes();
    bytes.extend(body);
    write_atomic(path, &bytes)
}

/// One quantity over two parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// x axis (first parameter) label.
    pub x_label: String,
    /// y axis (second parameter) label.
    pub y_label: String,
    /// Colour bar label, with unit.
    pub z_label: String,
    /// (x, y, value) per case; `None` where the case failed or has no value.
    pub points: Vec<(f64, f64, Option<f64>)>,
}

fn distinct(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut d: Vec<f64> = v.collect();
    d.sort_by(f64::total_cmp);
    d.dedup();
    d
}

fn z_range(points: &[(f64, f64, Option<f64>)]) -> (f64, f64) {
    let (lo, hi) = points
        .iter()
        .filter_map(|p| p.2)
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo <= 1e-300_f64.max(hi.abs() * 1e-12) {
        (
            lo - 0.5 * lo.abs().max(1e-300),
            hi + 0.5 * hi.abs().max(1e-300),
        )
    } else {
        (lo, hi)
    }
}

fn draw_heat<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, m: &HeatMap) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - 130);
    let xs = distinct(m.points.iter().map(|p| p.0));
    let ys = distinct(m.points.iter().map(|p| p.1));
    let grid = xs.len() * ys.len() == m.points.len() && xs.len() <= 60 && ys.len() <= 60;
    let (zlo, zhi) = z_range(&m.points);
    let level = |v: f64| ((v - zlo) / (zhi - zlo)).clamp(0.0, 1.0);
    let nz = axis_exponent(zlo, zhi);
    if grid {
        // Cells on the grid's own values: one column per x value, one row per y value.
        let at = |v: &[f64], x: f64| v.iter().position(|a| *a == x).unwrap_or(0) as f64;
        let (nx, ny) = (xs.len() as f64, ys.len() as f64);
        let mut c = ChartBuilder::on(&main)
            .caption(&m.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(-0.5..nx - 0.5, -0.5..ny - 0.5)
            .map_err(e)?;
        let ex = axis_exponent(xs[0], xs[xs.len() - 1]);
        let ey = axis_exponent(ys[0], ys[ys.len() - 1]);
        let fx = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < xs.len() {
                tick_text(xs[i as usize], ex)
            } else {
                String::new()
            }
        };
        let fy = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < ys.len() {
                tick_text(ys[i as usize], ey)
            } else {
                String::new()
            }
        };
        c.configure_mesh()
            .disable_mesh()
            .x_labels(xs.len().max(2) * 2 + 1)
            .y_labels(ys.len().max(2) * 2 + 1)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_desc(with_exponent(&m.x_label, ex))
            .y_desc(with_exponent(&m.y_label, ey))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(e)?;
        for &(x, y, v) in &m.points {
            let (i, j) = (at(&xs, x), at(&ys, y));
            let fill = match v {
                Some(v) if v.is_finite() => viridis(level(v)).filled(),
                _ => RGBColor(200, 200, 200).filled(),
            };
            c.draw_series(std::iter::once(Rectangle::new(
                [(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)],
                fill,
            )))
            .map_err(e)?;
            let text = match v {
                Some(v) if v.is_finite() => tick_text(v, nz),
                _ => "none".into(),
            };
            let ink = if v.is_some_and(|v| level(v) > 0.6) {
                BLACK
            } else {
                WHITE
            };
            if xs.len() <= 12 && ys.len() <= 12 {
                use plotters::style::text_anchor::{HPos, Pos, VPos};
                let style = ("sans-serif", 14)
                    .into_font()
                    .color(&ink)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                c.draw_series(std::iter::once(Text::new(text, (i, j), style)))
                    .map_err(e)?;
            }
        }
    } else {
        let (x0, x1) = pad(xs[0], xs[xs.len() - 1]);
        let (y0, y1) = pad(ys[0], ys[ys.len() - 1]);
        let mut c = ChartBuilder::on(&main)
            .caption(&m.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        let (ex, ey) = (axis_exponent(x0, x1), axis_exponent(y0, y1));
        let fx = move |v: &f64| tick_text(*v, ex);
        let fy = move |v: &f64| tick_text(*v, ey);
        c.configure_mesh()
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_desc(with_exponent(&m.x_label, ex))
            .y_desc(with_exponent(&m.y_label, ey))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        c.draw_series(m.points.iter().map(|&(x, y, v)| {
            let col = match v {
                Some(v) if v.is_finite() => viridis(level(v)),
                _ => RGBColor(170, 170, 170),
            };
            Circle::new((x, y), 6, col.filled())
        }))
        .map_err(e)?;
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(50)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(75)
        .build_cartesian_2d(0.0..1.0, zlo..zhi)
        .map_err(e)?;
    let fz = move |v: &f64| tick_text(*v, nz);
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&fz)
        .y_desc(with_exponent(&m.z_label, nz))
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    let steps = 64;
    cb.draw_series((0..steps).map(|k| {
        let a = zlo + (zhi - zlo) * k as f64 / steps as f64;
        let b = a + (zhi - zlo) / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis(k as f64 / (steps - 1) as f64).filled(),
        )
    }))
    .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

fn pad(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span <= 0.0 {
        let d = lo.abs().max(1e-12) * 0.1;
        (lo - d, hi + d)
    } else {
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

/// Draws `m` to `base.png` and `base.svg` (in a debug build, an axis or colour bar without a
/// unit is an error, as for every figure).
pub fn heat_map(base: &Path, m: &HeatMap) -> Result<Vec<PathBuf>, PlotError> {
    let missing: Vec<&String> = [&m.x_label, &m.y_label, &m.z_label]
        .into_iter()
        .filter(|l| !super::plot::has_unit(l))
        .collect();
    if cfg!(debug_assertions) && !missing.is_empty() {
        return Err(PlotError {
            path: base.with_extension("png"),
            message: format!("the figure breaks the figure rules: no unit in {missing:?}"),
        });
    }
    render_both(base, (900, 640), &|r| draw_heat(r, m))
}

/// One quantity against each of several parameters: a row of scatter panels.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterRow {
    /// Title.
    pub title: String,
    /// The quantity's label, with unit (every panel's y axis).
    pub y_label: String,
    /// Per parameter: its label and the (value, quantity) of each case that has one.
    pub panels: Vec<(String, Vec<(f64, f64)>)>,
}

fn draw_row<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, m: &ScatterRow) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(&m.title, ("sans-serif", 18)).map_err(e)?;
    let n = m.panels.len().max(1);
    let areas = root.split_evenly((1, n));
    let all_y: Vec<f64> = m
        .panels
        .iter()
        .flat_map(|p| p.1.iter().map(|q| q.1))
        .collect();
    let (ylo, yhi) = pad(
        all_y.iter().copied().fold(f64::INFINITY, f64::min),
        all_y.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (ylo, yhi) = if ylo.is_finite() {
        (ylo, yhi)
    } else {
        (0.0, 1.0)
    };
    let ey = axis_exponent(ylo, yhi);
    for (k, (area, (label, pts))) in areas.iter().zip(&m.panels).enumerate() {
        let (x0, x1) = pad(
            pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min),
            pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max),
        );
        let (x0, x1) = if x0.is_finite() { (x0, x1) } else { (0.0, 1.0) };
        let ex = axis_exponent(x0, x1);
        let mut c = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(if k == 0 { 80 } else { 50 })
            .build_cartesian_2d(x0..x1, ylo..yhi)
            .map_err(e)?;
        let fx = move |v: &f64| tick_text(*v, ex);
        let fy = move |v: &f64| tick_text(*v, ey);
        let y_desc = if k == 0 {
            with_exponent(&m.y_label, ey)
        } else {
            String::new()
        };
        c.configure_mesh()
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_labels(4)
            .x_desc(with_exponent(label, ex))
            .y_desc(y_desc)
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        let col = palette(0);
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled())))
            .map_err(e)?;
    }
    // No `present`: a row may be part of a scatter matrix, presented once by its caller.
    Ok(())
}

/// Draws `m` to `base.png` and `base.svg`.
pub fn scatter_row(base: &Path, m: &ScatterRow) -> Result<Vec<PathBuf>, PlotError> {
    let w = (320 * m.panels.len().max(1) as u32 + 60).clamp(700, 2400);
    render_both(base, (w, 420), &|r| {
        draw_row(r.clone(), m)?;
        r.present().map_err(|e| e.to_string())
    })
}

/// Every quantity against every parameter, one row of panels per quantity (the rows of a
/// scatter matrix): `rows` as for [`scatter_row`], under one `title`.
pub fn scatter_matrix(
    base: &Path,
    title: &str,
    rows: &[ScatterRow],
) -> Result<Vec<PathBuf>, PlotError> {
    let cols = rows
        .iter()
        .map(|r| r.panels.len())
        .max()
        .unwrap_or(1)
        .max(1) as u32;
    let n = rows.len().max(1) as u32;
    let w = (300 * cols + 60).clamp(700, 2400);
    let h = (300 * n + 40).min(9000);
    render_both(base, (w, h), &|root| {
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let body = root.titled(title, ("sans-serif", 19)).map_err(e)?;
        for (area, row) in body
            .split_evenly((rows.len().max(1), 1))
            .into_iter()
            .zip(rows)
        {
            draw_row(area, row)?;
        }
        root.present().map_err(e)
    })
}
