//! Figures (PNG and SVG) with labelled axes, units and legends, drawn with plotters: line
//! charts (amplitude–frequency curves, time histories, spectra, Campbell diagrams, orbits) and
//! colour maps (cascades). Text uses the embedded DejaVu Sans, so figures look the same on a
//! machine without fonts. Files are written atomically.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use super::write_atomic;

/// A figure that could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    /// Target path.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

static FONT: Once = Once::new();

pub(crate) fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // Registration only fails on a malformed font, which the embedded one is not.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mark {
    /// A solid line through the points.
    Line,
    /// A dashed line.
    Dashed,
    /// A dotted line.
    Dotted,
    /// Dots.
    Dots,
    /// Rings around points (drawn over the lines: a warning about those points).
    Rings,
}

/// One named series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label (empty: not in the legend).
    pub name: String,
    /// Points (x, y); a non-finite point breaks the line.
    pub points: Vec<(f64, f64)>,
    /// How to draw it.
    pub mark: Mark,
    /// Palette index (−1: grey, −2: black).
    pub color: i32,
    /// Also write the name where the line leaves the frame (order and excitation lines).
    pub edge_label: bool,
}

impl Series {
    /// A solid line series.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: i32) -> Self {
        Self::styled(name, points, Mark::Line, color)
    }

    /// A series drawn with `mark`.
    pub fn styled(
        name: impl Into<String>,
        points: Vec<(f64, f64)>,
        mark: Mark,
        color: i32,
    ) -> Self {
        Self {
            name: name.into(),
            points,
            mark,
            color,
            edge_label: false,
        }
    }

    /// The same series, its name also written where it leaves the frame.
    pub fn labelled_at_edge(mut self) -> Self {
        self.edge_label = true;
        self
    }
}

/// A line chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// x axis label with unit.
    pub x_label: String,
    /// y axis label with unit.
    pub y_label: String,
    /// Series.
    pub series: Vec<Series>,
    /// Same scale on both axes (orbits).
    pub equal_aspect: bool,
    /// Optional fixed x range.
    pub x_range: Option<(f64, f64)>,
    /// Optional fixed y range.
    pub y_range: Option<(f64, f64)>,
    /// Pixel size.
    pub size: (u32, u32),
}

impl Chart {
    /// A chart with default size 900×560.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            equal_aspect: false,
            x_range: None,
            y_range: None,
            size: (900, 560),
        }
    }
}

/// The categorical palette: Okabe and Ito's eight colours, safe for the common forms of colour
/// blindness (blue, vermillion, bluish green, orange, reddish purple, sky blue, yellow-brown,
/// dark grey); −1 is light grey, −2 black.
pub(crate) fn palette(i: i32) -> RGBColor {
    const P: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(230, 159, 0),
        RGBColor(204, 121, 167),
        RGBColor(86, 180, 233),
        RGBColor(160, 140, 0),
        RGBColor(80, 80, 80),
    ];
    match i {
        -2 => RGBColor(0, 0, 0),
        i if i < 0 => RGBColor(150, 150, 150),
        i => P[i as usize % P.len()],
    }
}

/// Colours in the palette before one repeats.
pub const PALETTE_LEN: i32 = 8;

fn bounds(chart: &Chart) -> ((f64, f64), (f64, f64)) {
    let pts = chart.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a {
            0.04 * (b - a)
        } else {
            a.abs().max(1e-12) * 0.1
        };
        (a - d, b + d)
    };
    let (mut xr, mut yr) = (pad(x0, x1), pad(y0, y1));
    if let Some(r) = chart.x_range {
        xr = r;
    }
    if let Some(r) = chart.y_range {
        yr = r;
    }
    if chart.equal_aspect {
        let (cx, cy) = ((xr.0 + xr.1) / 2.0, (yr.0 + yr.1) / 2.0);
        // The plot's own width over height: the chart less its legend, axis labels, caption
        // and margins (as draw_chart lays them out).
        let lw = legend_width(chart) as f64;
        let caption = if chart.size.1 < 400 { 26.0 } else { 32.0 };
        let w =
            (chart.size.0 as f64 - lw - 80.0 - 12.0 - if lw > 0.0 { 8.0 } else { 28.0 }).max(10.0);
        let h = (chart.size.1 as f64 - caption - 48.0 - 24.0).max(10.0);
        let aspect = w / h;
        // Half the height shown: enough for the data across and up.
        let half = ((xr.1 - xr.0) / 2.0 / aspect).max((yr.1 - yr.0) / 2.0);
        xr = (cx - half * aspect, cx + half * aspect);
        yr = (cy - half, cy + half);
    }
    (xr, yr)
}

/// The power of ten an axis over `lo..hi` is labelled in: 0 for magnitudes from 0.01 to
/// 10 000, else a multiple of 3 (engineering notation), written `×10ⁿ` in the axis label, so
/// that no tick reads `9600000.0`.
pub fn axis_exponent(lo: f64, hi: f64) -> i32 {
    let m = lo.abs().max(hi.abs());
    if !(m.is_finite() && m > 0.0) || (1e-2..1e4).contains(&m) {
        return 0;
    }
    (m.log10() / 3.0).floor() as i32 * 3
}

/// `×10ⁿ` for exponent `n` (empty for 0).
fn exponent_text(n: i32) -> String {
    if n == 0 {
        return String::new();
    }
    let sup = |c: char| match c {
        '-' => '⁻',
        '0' => '⁰',
        '1' => '¹',
        '2' => '²',
        '3' => '³',
        '4' => '⁴',
        '5' => '⁵',
        '6' => '⁶',
        '7' => '⁷',
        '8' => '⁸',
        _ => '⁹',
    };
    format!(" ×10{}", n.to_string().chars().map(sup).collect::<String>())
}

/// A tick label: `v / 10ⁿ` with at most three decimals, trailing zeros dropped (`700`,
/// `0.25`, `9.6`).
pub fn tick_text(v: f64, n: i32) -> String {
    let x = v / 10f64.powi(n);
    let s = format!("{x:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// An axis label with its power of ten: `secant stiffness ×10⁶, N·m/rad`.
pub fn with_exponent(label: &str, n: i32) -> String {
    if n == 0 {
        return label.to_string();
    }
    match label.rsplit_once(", ") {
        Some((what, unit)) => format!("{what}{}, {unit}", exponent_text(n)),
        None => format!("{label}{}", exponent_text(n)),
    }
}

/// The legend's entries: each distinct named series once, in order (name, colour, mark,
/// marker shape).
fn legend_entries(chart: &Chart) -> Vec<(String, i32, Mark, Option<usize>)> {
    let shapes = marker_shapes(chart);
    let mut out: Vec<(String, i32, Mark, Option<usize>)> = Vec::new();
    for (k, s) in chart.series.iter().enumerate() {
        if !s.name.is_empty() && !out.iter().any(|e| e.0 == s.name) {
            out.push((s.name.clone(), s.color, s.mark, shapes[k]));
        }
    }
    out
}

/// Which line series carry sparse markers, and which shape: every solid line of a chart with
/// two or more of them, so that a curve lying under another still shows.
fn marker_shapes(chart: &Chart) -> Vec<Option<usize>> {
    let dense = |s: &Series| s.mark == Mark::Line && !s.name.is_empty() && s.points.len() >= 16;
    let lines = chart.series.iter().filter(|s| dense(s)).count();
    let mut next = 0;
    let mut named: Vec<(String, usize)> = Vec::new();
    chart
        .series
        .iter()
        .map(|s| {
            if lines < 2 || !dense(s) {
                return None;
            }
            if let Some((_, k)) = named.iter().find(|(n, _)| *n == s.name) {
                return Some(*k);
            }
            named.push((s.name.clone(), next));
            next += 1;
            Some(next - 1)
        })
        .collect()
}

/// Width of the legend column, px: the longest name at 13 px (about 7.4 px a character) and
/// the line sample; 0 without a legend.
pub fn legend_width(chart: &Chart) -> u32 {
    let entries = legend_entries(chart);
    if entries.is_empty() {
        return 0;
    }
    let chars = entries
        .iter()
        .map(|e| e.0.chars().count())
        .max()
        .unwrap_or(0);
    (chars as f64 * 7.4 + 56.0)
        .ceil()
        .min(chart.size.0 as f64 * 0.4) as u32
}

/// What is wrong with a chart against the house's figure rules: two legend entries of the same
/// colour and line style, an axis label without a unit (`quantity, unit`), a legend that is
/// not beside the plot. Empty when it follows them.
pub fn problems(chart: &Chart) -> Vec<String> {
    let mut out = Vec::new();
    let entries = legend_entries(chart);
    for (i, a) in entries.iter().enumerate() {
        for b in &entries[i + 1..] {
            if palette(a.1) == palette(b.1) && a.2 == b.2 && a.3 == b.3 {
                out.push(format!(
                    "legend entries '{}' and '{}' share a colour and a style",
                    a.0, b.0
                ));
            }
        }
    }
    for (axis, label) in [("x", &chart.x_label), ("y", &chart.y_label)] {
        if !has_unit(label) {
            out.push(format!("the {axis} axis label '{label}' has no unit"));
        }
    }
    // The legend column starts where the chart's area ends: the plot, its labels and every
    // point drawn lie left of it.
    let w = legend_width(chart);
    if w > 0 && w >= chart.size.0 / 2 {
        out.push(format!(
            "the legend ({w} px) leaves too little room for the plot ({} px wide)",
            chart.size.0
        ));
    }
    out
}

/// Whether an axis label names a unit: `quantity, unit` with a unit after the last comma.
pub fn has_unit(label: &str) -> bool {
    label
        .rsplit_once(", ")
        .is_some_and(|(q, u)| !q.trim().is_empty() && !u.trim().is_empty())
}

/// Cuts the polyline `pts` to the rectangle `xr` × `yr` (Liang–Barsky per segment): the parts
/// inside, each a polyline; a non-finite point breaks the line.
pub fn clip_polyline(pts: &[(f64, f64)], xr: (f64, f64), yr: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    let inside = |p: (f64, f64)| p.0 >= xr.0 && p.0 <= xr.1 && p.1 >= yr.0 && p.1 <= yr.1;
    let finite = |p: (f64, f64)| p.0.is_finite() && p.1.is_finite();
    if pts.len() == 1 && finite(pts[0]) && inside(pts[0]) {
        return vec![vec![pts[0]]];
    }
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if !finite(a) || !finite(b) {
            open = false;
            continue;
        }
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        let mut keep = true;
        for (p, q) in [
            (-dx, a.0 - xr.0),
            (dx, xr.1 - a.0),
            (-dy, a.1 - yr.0),
            (dy, yr.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    keep = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !keep || t0 > t1 {
            open = false;
            continue;
        }
        let pa = (a.0 + t0 * dx, a.1 + t0 * dy);
        let pb = (a.0 + t1 * dx, a.1 + t1 * dy);
        if open && t0 == 0.0 {
            if let Some(l) = out.last_mut() {
                l.push(pb);
            }
        } else {
            out.push(vec![pa, pb]);
        }
        open = t1 == 1.0;
    }
    out
}

/// Marker positions along a series: about eight, offset by the shape's index so that markers
/// of curves lying on each other do not coincide.
fn marker_points(pts: &[(f64, f64)], shape: usize, shapes: usize) -> Vec<(f64, f64)> {
    let n = pts.len();
    if n == 0 {
        return Vec::new();
    }
    let per = 8.0;
    let step = n as f64 / per;
    let offset = step * (shape as f64 + 0.5) / shapes.max(1) as f64;
    (0..per as usize)
        .map(|j| ((offset + j as f64 * step) as usize).min(n - 1))
        .map(|i| pts[i])
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect()
}

/// Draws marker `shape` (circle, triangle, square, cross, …) at `p`, px size `r`.
fn marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: (i32, i32),
    shape: usize,
    col: RGBColor,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let r = 4;
    match shape % 5 {
        0 => area.draw(&Circle::new(p, r, col.filled())),
        1 => area.draw(&TriangleMarker::new(p, r + 1, col.filled())),
        2 => area.draw(&Rectangle::new(
            [(p.0 - r, p.1 - r), (p.0 + r, p.1 + r)],
            col.filled(),
        )),
        3 => area.draw(&Cross::new(p, r + 1, col.stroke_width(2))),
        _ => area.draw(&Circle::new(p, r, col.stroke_width(2))),
    }
    .map_err(e)
}

fn draw_chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, chart: &Chart) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let lw = legend_width(chart);
    let (area, legend) = root.split_horizontally(root.dim_in_pixel().0 - lw);
    let ((x0, x1), (y0, y1)) = bounds(chart);
    let small = chart.size.1 < 400;
    let mut c = ChartBuilder::on(&area)
        .caption(&chart.title, ("sans-serif", if small { 15 } else { 19 }))
        .margin(12)
        .margin_right(if lw > 0 { 8 } else { 28 })
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    let (nx, ny) = (axis_exponent(x0, x1), axis_exponent(y0, y1));
    let (x_desc, y_desc) = (
        with_exponent(&chart.x_label, nx),
        with_exponent(&chart.y_label, ny),
    );
    let fx = move |v: &f64| tick_text(*v, nx);
    let fy = move |v: &f64| tick_text(*v, ny);
    c.configure_mesh()
        .x_desc(&x_desc)
        .y_desc(&y_desc)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .y_labels((chart.size.1 as usize / 55).clamp(3, 10))
        .x_labels((chart.size.0 as usize / 90).clamp(3, 10))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(242, 242, 242))
        .draw()
        .map_err(e)?;
    let shapes = marker_shapes(chart);
    let n_shapes = shapes.iter().flatten().max().map_or(0, |m| m + 1);
    let plot = c.plotting_area().strip_coord_spec();
    let (ax, ay) = plot.get_base_pixel();
    let local = |p: (i32, i32)| (p.0 - ax, p.1 - ay);
    let mut edge_labels: Vec<(String, (f64, f64), RGBColor)> = Vec::new();
    for (k, s) in chart.series.iter().enumerate() {
        let col = palette(s.color);
        // Lines are cut at the frame (and at gaps); dots outside it are left out.
        let segments = if matches!(s.mark, Mark::Dots | Mark::Rings) {
            vec![
                s.points
                    .iter()
                    .copied()
                    .filter(|p| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1)
                    .collect::<Vec<_>>(),
            ]
        } else {
            clip_polyline(&s.points, (x0, x1), (y0, y1))
        };
        for pts in segments.into_iter().filter(|seg| !seg.is_empty()) {
            match s.mark {
                Mark::Line => {
                    c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                        .map_err(e)?;
                }
                Mark::Dashed => {
                    c.draw_series(DashedLineSeries::new(
                        pts.clone(),
                        7,
                        5,
                        col.stroke_width(2),
                    ))
                    .map_err(e)?;
                }
                Mark::Dotted => {
                    c.draw_series(DashedLineSeries::new(
                        pts.clone(),
                        2,
                        4,
                        col.stroke_width(2),
                    ))
                    .map_err(e)?;
                }
                Mark::Dots => {
                    c.draw_series(pts.iter().map(|p| Circle::new(*p, 4, col.filled())))
                        .map_err(e)?;
                }
                Mark::Rings => {
                    c.draw_series(pts.iter().map(|p| Circle::new(*p, 6, col.stroke_width(2))))
                        .map_err(e)?;
                }
            }
            if let Some(&last) = pts.last()
                && s.edge_label
            {
                edge_labels.retain(|l| l.0 != s.name);
                edge_labels.push((s.name.clone(), last, col));
            }
        }
        if let Some(shape) = shapes[k] {
            for p in marker_points(&s.points, shape, n_shapes) {
                if p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1 {
                    marker(&plot, local(c.backend_coord(&p)), shape, col)?;
                }
            }
        }
    }
    // An order line's name where it leaves the frame, inside the plot.
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    // Labels that would overlap one already placed move down a line.
    let mut placed: Vec<(i32, i32, i32, i32)> = Vec::new();
    let (w, _) = plot.dim_in_pixel();
    for (name, p, col) in &edge_labels {
        let (px, py) = local(c.backend_coord(p));
        let right = px > w as i32 * 3 / 4;
        let tw = (name.chars().count() as f64 * 7.0) as i32;
        let mut x = if right { px - 4 - tw } else { px + 4 };
        x = x.clamp(2, (w as i32 - tw - 2).max(2));
        let mut y = py + 3;
        while placed
            .iter()
            .any(|r| x < r.2 && x + tw > r.0 && y < r.3 && y + 15 > r.1)
        {
            y += 15;
        }
        placed.push((x, y, x + tw, y + 15));
        let style = ("sans-serif", 13)
            .into_font()
            .color(col)
            .pos(Pos::new(HPos::Left, VPos::Top));
        plot.draw(&Text::new(name.clone(), (x, y), style))
            .map_err(e)?;
    }
    draw_legend(&legend, chart)?;
    // No `present` here: a panel of small multiples is drawn into a part of one document,
    // which its caller presents once.
    Ok(())
}

/// The legend, in its own column right of the chart: a sample of each entry's line, dots or
/// marker, and its name.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let entries = legend_entries(chart);
    if entries.is_empty() {
        return Ok(());
    }
    let top = 48;
    let row = 20;
    for (i, (name, color, mark, shape)) in entries.iter().enumerate() {
        let col = palette(*color);
        let y = top + i as i32 * row;
        let (x0, x1) = (4, 30);
        match mark {
            Mark::Line => area.draw(&PathElement::new(
                vec![(x0, y), (x1, y)],
                col.stroke_width(2),
            )),
            Mark::Dashed => area
                .draw(&PathElement::new(
                    vec![(x0, y), (x0 + 10, y)],
                    col.stroke_width(2),
                ))
                .and_then(|_| {
                    area.draw(&PathElement::new(
                        vec![(x0 + 16, y), (x1, y)],
                        col.stroke_width(2),
                    ))
                }),
            Mark::Dotted => (0..5).try_for_each(|k| {
                area.draw(&PathElement::new(
                    vec![(x0 + 6 * k, y), (x0 + 6 * k + 2, y)],
                    col.stroke_width(2),
                ))
            }),
            Mark::Dots => area.draw(&Circle::new(((x0 + x1) / 2, y), 3, col.filled())),
            Mark::Rings => area.draw(&Circle::new(((x0 + x1) / 2, y), 6, col.stroke_width(2))),
        }
        .map_err(e)?;
        if let Some(s) = shape {
            marker(area, ((x0 + x1) / 2, y), *s, col)?;
        }
        use plotters::style::text_anchor::{HPos, Pos, VPos};
        let style = ("sans-serif", 13)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        area.draw(&Text::new(name.clone(), (x1 + 8, y), style))
            .map_err(e)?;
    }
    Ok(())
}

/// Encodes an RGB buffer as PNG bytes.
pub fn png_bytes(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgb, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

/// Draws onto an SVG document.
pub(crate) type SvgDraw<'a> =
    &'a dyn for<'b> Fn(DrawingArea<SVGBackend<'b>, Shift>) -> Result<(), String>;

/// The fonts the PNG rasteriser knows: the embedded DejaVu Sans, as every generic family.
fn font_db() -> std::sync::Arc<resvg::usvg::fontdb::Database> {
    static DB: std::sync::OnceLock<std::sync::Arc<resvg::usvg::fontdb::Database>> =
        std::sync::OnceLock::new();
    DB.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(include_bytes!("../../assets/fonts/DejaVuSans.ttf").to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        db.set_serif_family("DejaVu Sans");
        std::sync::Arc::new(db)
    })
    .clone()
}

/// The SVG document `svg` rasterised (resvg: antialiased lines and text) as PNG bytes.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, String> {
    let opt = resvg::usvg::Options {
        fontdb: font_db(),
        font_family: "DejaVu Sans".into(),
        ..Default::default()
    };
    let tree = resvg::usvg::Tree::from_str(svg, &opt).map_err(|e| e.to_string())?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| format!("cannot make a {}x{} image", size.width(), size.height()))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    let rgba = pixmap.take();
    let rgb: Vec<u8> = rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    png_bytes(&rgb, size.width(), size.height())
}

/// Draws a figure once, as SVG, writes it to `base.svg`, and rasterises that same document
/// to `base.png`: one drawing, two files that show the same thing.
pub(crate) fn render_both(
    base: &Path,
    size: (u32, u32),
    draw: SvgDraw,
) -> Result<Vec<PathBuf>, PlotError> {
    register_font();
    let png = base.with_extension("png");
    let svg = base.with_extension("svg");
    let err = |path: &Path, message: String| PlotError {
        path: path.to_path_buf(),
        message,
    };
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw(root).map_err(|m| err(&svg, m))?;
    }
    let bytes = svg_to_png(&text).map_err(|m| err(&png, m))?;
    write_atomic(&png, &bytes).map_err(|e| err(&png, e.to_string()))?;
    write_atomic(&svg, text.as_bytes()).map_err(|e| err(&svg, e.to_string()))?;
    Ok(vec![png, svg])
}

/// Draws `chart` to `base.png` and `base.svg`. In a debug build (the tests) a chart that breaks
/// the figure rules ([`problems`]) is an error, so every figure a test writes is checked.
pub fn line_chart(base: &Path, chart: &Chart) -> Result<Vec<PathBuf>, PlotError> {
    let wrong = problems(chart);
    if cfg!(debug_assertions) && !wrong.is_empty() {
        return Err(PlotError {
            path: base.with_extension("png"),
            message: format!("the figure breaks the figure rules: {}", wrong.join("; ")),
        });
    }
    render_both(base, chart.size, &|r| {
        draw_chart(r.clone(), chart)?;
        r.present().map_err(|e| e.to_string())
    })
}

/// Draws `charts` as small multiples, `grid` = (rows, columns) of panels under one `title`,
/// to `base.png` and `base.svg` (`size` px in all): one panel per curve where more than a few
/// would share an axis and hide each other. The figure rules hold for every panel.
pub fn small_multiples(
    base: &Path,
    title: &str,
    charts: &[Chart],
    grid: (usize, usize),
    size: (u32, u32),
) -> Result<Vec<PathBuf>, PlotError> {
    let wrong: Vec<String> = charts.iter().flat_map(problems).collect();
    if cfg!(debug_assertions) && !wrong.is_empty() {
        return Err(PlotError {
            path: base.with_extension("png"),
            message: format!("the figure breaks the figure rules: {}", wrong.join("; ")),
        });
    }
    render_both(base, size, &|r| draw_multiples(r, title, charts, grid))
}

fn draw_multiples<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    charts: &[Chart],
    grid: (usize, usize),
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let body = root.titled(title, ("sans-serif", 19)).map_err(e)?;
    let areas = body.split_evenly((grid.0.max(1), grid.1.max(1)));
    for (area, chart) in areas.into_iter().zip(charts) {
        draw_chart(area, chart)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// A colour map: `z[i][j]` at (`x[i]`, `y[j]`), drawn in dB relative to the largest value over
/// `range_db` decades of dB.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorMap {
    /// Title.
    pub title: String,
    /// x axis label with unit.
    pub x_label: String,
    /// y axis label with unit.
    pub y_label: String,
    /// Colour bar label.
    pub z_label: String,
    /// Column coordinates (ascending).
    pub x: Vec<f64>,
    /// Row coordinates (ascending).
    pub y: Vec<f64>,
    /// Values, one column per x.
    pub z: Vec<Vec<f64>>,
    /// Dynamic range shown, dB.
    pub range_db: f64,
    /// Overlay lines (e.g. 1× and 2× lines on a cascade).
    pub overlay: Vec<Series>,
}

pub(crate) fn viridis(t: f64) -> RGBColor {
    // Five-point approximation of matplotlib's viridis.
    const C: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (C[i], C[i + 1]);
    RGBColor(
        (a.0 + f * (b.0 - a.0)) as u8,
        (a.1 + f * (b.1 - a.1)) as u8,
        (a.2 + f * (b.2 - a.2)) as u8,
    )
}

fn draw_map<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, m: &ColorMap) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - 110);
    let (x0, x1) = (*m.x.first().unwrap_or(&0.0), *m.x.last().unwrap_or(&1.0));
    let (y0, y1) = (*m.y.first().unwrap_or(&0.0), *m.y.last().unwrap_or(&1.0));
    let dx = if m.x.len() > 1 {
        (x1 - x0) / (m.x.len() - 1) as f64
    } else {
        1.0
    };
    let dy = if m.y.len() > 1 {
        (y1 - y0) / (m.y.len() - 1) as f64
    } else {
        1.0
    };
    let mut c = ChartBuilder::on(&main)
        .caption(&m.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0 - dx / 2.0..x1 + dx / 2.0, y0..y1)
        .map_err(e)?;
    let (nx, ny) = (axis_exponent(x0, x1), axis_exponent(y0, y1));
    let fx = move |v: &f64| tick_text(*v, nx);
    let fy = move |v: &f64| tick_text(*v, ny);
    c.configure_mesh()
        .x_desc(with_exponent(&m.x_label, nx))
        .y_desc(with_exponent(&m.y_label, ny))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .disable_mesh()
        .draw()
        .map_err(e)?;
    let zmax =
        m.z.iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max)
            .max(1e-300);
    let level = |v: f64| {
        ((20.0 * (v.max(1e-300) / zmax).log10() + m.range_db) / m.range_db).clamp(0.0, 1.0)
    };
    // Each column is one rectangle in the floor colour (most cells of a cascade lie 80 dB
    // below its peak) with the cells above the floor on top, neighbours of the same colour
    // merged: the same picture as a rectangle per cell, in about a tenth of the elements
    // (the paper's sweep: 256 000 cells, 17 000 rectangles), so the SVG stays small and
    // its rasterisation fast. A column without cells (a failed speed) stays blank.
    let floor = viridis(0.0);
    for (i, col) in m.z.iter().enumerate() {
        let x = m.x[i];
        let n = col.len().min(m.y.len());
        if n == 0 {
            continue;
        }
        let cell = |j0: usize, j1: usize, colour: RGBColor| {
            Rectangle::new(
                [
                    (x - dx / 2.0, m.y[j0] - dy / 2.0),
                    (x + dx / 2.0, m.y[j1] + dy / 2.0),
                ],
                colour.filled(),
            )
        };
        let colours: Vec<RGBColor> = col[..n].iter().map(|v| viridis(level(*v))).collect();
        let mut rects = vec![cell(0, n - 1, floor)];
        let mut j = 0;
        for run in colours.chunk_by(|a, b| a == b) {
            if run[0] != floor {
                rects.push(cell(j, j + run.len() - 1, run[0]));
            }
            j += run.len();
        }
        c.draw_series(rects).map_err(e)?;
    }
    // Order lines: white, 1× dashed and 2× dotted, each named where it leaves the frame.
    let plot = c.plotting_area().strip_coord_spec();
    let (ax, ay) = plot.get_base_pixel();
    let (pw, _) = plot.dim_in_pixel();
    let mut placed: Vec<(i32, i32)> = Vec::new();
    for s in &m.overlay {
        let ink = WHITE.mix(0.9);
        for seg in clip_polyline(&s.points, (x0 - dx / 2.0, x1 + dx / 2.0), (y0, y1)) {
            match s.mark {
                Mark::Dotted => c
                    .draw_series(DashedLineSeries::new(
                        seg.clone(),
                        2,
                        4,
                        ink.stroke_width(2),
                    ))
                    .map_err(e)?,
                _ => c
                    .draw_series(DashedLineSeries::new(
                        seg.clone(),
                        6,
                        4,
                        ink.stroke_width(1),
                    ))
                    .map_err(e)?,
            };
            if let Some(last) = seg.last() {
                use plotters::style::text_anchor::{HPos, Pos, VPos};
                let (px, py) = c.backend_coord(last);
                let (px, mut py) = (px - ax, py - ay);
                while placed
                    .iter()
                    .any(|(x, y)| (x - px).abs() < 60 && (y - py).abs() < 14)
                {
                    py += 14;
                }
                placed.push((px, py));
                let right = px > pw as i32 * 3 / 4;
                let style = ("sans-serif", 13).into_font().color(&WHITE).pos(Pos::new(
                    if right { HPos::Right } else { HPos::Left },
                    VPos::Bottom,
                ));
                plot.draw(&Text::new(
                    s.name.clone(),
                    (px + if right { -4 } else { 4 }, py - 2),
                    style,
                ))
                .map_err(e)?;
            }
        }
    }
    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(50)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, -m.range_db..0.0)
        .map_err(e)?;
    let fz = |v: &f64| tick_text(*v, 0);
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&fz)
        .y_desc(&m.z_label)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    let steps = 64;
    cb.draw_series((0..steps).map(|k| {
        let a = -m.range_db + m.range_db * k as f64 / steps as f64;
        let b = a + m.range_db / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis(k as f64 / (steps - 1) as f64).filled(),
        )
    }))
    .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// What is wrong with a colour map against the figure rules: an axis or the colour bar
/// without a unit, two overlay lines of the same name and style.
pub fn map_problems(m: &ColorMap) -> Vec<String> {
    let mut out = Vec::new();
    for (axis, label) in [("x", &m.x_label), ("y", &m.y_label), ("colour", &m.z_label)] {
        if !has_unit(label) {
            out.push(format!("the {axis} axis label '{label}' has no unit"));
        }
    }
    for (i, a) in m.overlay.iter().enumerate() {
        if m.overlay[i + 1..]
            .iter()
            .any(|b| b.name == a.name && b.mark == a.mark)
        {
            out.push(format!("two overlay lines named '{}'", a.name));
        }
    }
    out
}

/// Draws a colour map to `base.png` and `base.svg` (in a debug build, one that breaks the
/// figure rules is an error, as for [`line_chart`]).
pub fn color_map(base: &Path, m: &ColorMap, size: (u32, u32)) -> Result<Vec<PathBuf>, PlotError> {
    let wrong = map_problems(m);
    if cfg!(debug_assertions) && !wrong.is_empty() {
        return Err(PlotError {
            path: base.with_extension("png"),
            message: format!("the figure breaks the figure rules: {}", wrong.join("; ")),
        });
    }
    render_both(base, size, &|r| draw_map(r, m))
}

#[cfg(test)]
mod tick_tests {
    use super::*;

    /// The rules catch what they are for: two entries alike, an axis without a unit.
    #[test]
    fn the_figure_rules_catch_a_shared_style_and_a_missing_unit() {
        let mut c = Chart::new("t", "time, s", "x, µm");
        c.series
            .push(Series::line("a", vec![(0.0, 0.0), (1.0, 1.0)], 0));
        c.series.push(Series::styled(
            "b",
            vec![(0.0, 1.0), (1.0, 0.0)],
            Mark::Dashed,
            0,
        ));
        assert!(problems(&c).is_empty(), "{:?}", problems(&c));
        c.series
            .push(Series::line("c", vec![(0.0, 2.0), (1.0, 2.0)], PALETTE_LEN));
        let p = problems(&c);
        assert!(p.iter().any(|m| m.contains("'a' and 'c'")), "{p:?}");
        let c = Chart::new("t", "time", "x, µm");
        assert!(problems(&c).iter().any(|m| m.contains("no unit")));
        assert!(!has_unit("amplitude"));
        assert!(has_unit("frequency, Hz"));
    }

    /// Clipping keeps the parts inside, cut exactly at the frame, and breaks at gaps.
    #[test]
    fn a_polyline_is_cut_at_the_frame() {
        let pts = [(0.0, 0.0), (2.0, 2.0), (4.0, 0.0)];
        let parts = clip_polyline(&pts, (0.0, 4.0), (0.0, 1.0));
        assert_eq!(
            parts,
            vec![vec![(0.0, 0.0), (1.0, 1.0)], vec![(3.0, 1.0), (4.0, 0.0)]]
        );
        let parts = clip_polyline(
            &[(0.0, 0.5), (f64::NAN, 0.0), (1.0, 0.5), (2.0, 0.5)],
            (0.0, 4.0),
            (0.0, 1.0),
        );
        assert_eq!(parts, vec![vec![(1.0, 0.5), (2.0, 0.5)]]);
        assert!(clip_polyline(&[(5.0, 5.0), (6.0, 6.0)], (0.0, 1.0), (0.0, 1.0)).is_empty());
    }

    #[test]
    fn ticks_are_short_and_the_power_of_ten_goes_to_the_axis_label() {
        assert_eq!(axis_exponent(8.0e6, 9.7e6), 6);
        assert_eq!(tick_text(9.6e6, 6), "9.6");
        assert_eq!(axis_exponent(0.0, 700.0), 0);
        assert_eq!(tick_text(700.0, 0), "700");
        assert_eq!(tick_text(0.25, 0), "0.25");
        assert_eq!(tick_text(-0.0001, 0), "0");
        assert_eq!(axis_exponent(0.0, 3e-5), -6);
        assert_eq!(tick_text(2.5e-5, -6), "25");
        assert_eq!(
            with_exponent("secant bending stiffness, N·m/rad", 6),
            "secant bending stiffness ×10⁶, N·m/rad"
        );
    }

    /// A colour map draws a column's floor as one rectangle and merges neighbours of one
    /// colour: a 120 × 300 map with one bright run of 11 cells is 119 floor rectangles (the
    /// empty column stays blank) and one bright one, besides the colour bar's steps.
    #[test]
    fn a_colour_map_merges_its_floor_and_runs_of_one_colour() {
        let dir = std::env::temp_dir().join(format!("rotorscope-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (nx, ny) = (120, 300);
        let mut z = vec![vec![1e-12; ny]; nx];
        for v in &mut z[7][100..111] {
            *v = 1.0;
        }
        z[50].clear();
        let map = ColorMap {
            title: "merge".into(),
            x_label: "speed, rpm".into(),
            y_label: "frequency, Hz".into(),
            z_label: "amplitude, dB".into(),
            x: (0..nx).map(|i| 1000.0 + 10.0 * i as f64).collect(),
            y: (0..ny).map(|j| j as f64).collect(),
            z,
            range_db: 80.0,
            overlay: Vec::new(),
        };
        color_map(&dir.join("map"), &map, (800, 500)).unwrap();
        let svg = std::fs::read_to_string(dir.join("map.svg"))
            .unwrap()
            .to_lowercase();
        let fills = |hex: &str| svg.matches(&format!("fill=\"{hex}\"")).count();
        let (floor, top) = (viridis(0.0), viridis(1.0));
        let hex = |c: RGBColor| format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2);
        // The colour bar has one step of each end colour.
        assert_eq!(fills(&hex(floor)), 119 + 1, "floor rectangles");
        assert_eq!(fills(&hex(top)), 1 + 1, "bright rectangles");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A figure of values near 9.6e6 (a joint's stiffness): every tick label in the SVG is at
    /// most 6 characters and the axis says ×10⁶.
    #[test]
    fn a_stiffness_figure_has_no_long_tick_labels() {
        let dir = std::env::temp_dir().join(format!("rotorscope-ticks-{}", std::process::id()));
        let mut chart = Chart::new("ticks", "time, s", "secant bending stiffness, N·m/rad");
        chart.series.push(Series::line(
            "k",
            (0..50)
                .map(|i| (i as f64 * 0.01, 8.73e6 - 1e4 * i as f64))
                .collect(),
            0,
        ));
        let written = line_chart(&dir.join("k"), &chart).unwrap();
        let svg = std::fs::read_to_string(
            written
                .iter()
                .find(|p| p.extension().is_some_and(|e| e == "svg"))
                .unwrap(),
        )
        .unwrap();
        assert!(svg.contains("×10⁶"), "no ×10⁶ in the axis label");
        let texts: Vec<&str> = svg
            .split("</text>")
            .filter_map(|t| t.rsplit('>').next())
            .map(str::trim)
            .filter(|t| {
                !t.is_empty()
                    && t.chars()
                        .all(|c| c.is_ascii_digit() || c == '.' || c == '-')
            })
            .collect();
        assert!(!texts.is_empty());
        for t in texts {
            assert!(t.len() <= 6, "tick label {t:?}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
