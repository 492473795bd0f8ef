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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A line through the points.
    Line,
    /// A dashed line.
    Dashed,
    /// Dots.
    Dots,
}

/// One named series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// How to draw it.
    pub mark: Mark,
    /// Palette index (−1: grey).
    pub color: i32,
}

impl Series {
    /// A line series.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: i32) -> Self {
        Self {
            name: name.into(),
            points,
            mark: Mark::Line,
            color,
        }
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

pub(crate) fn palette(i: i32) -> RGBColor {
    const P: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    if i < 0 {
        RGBColor(150, 150, 150)
    } else {
        P[i as usize % P.len()]
    }
}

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
        let h = ((xr.1 - xr.0).max(yr.1 - yr.0)) / 2.0;
        let aspect = chart.size.0 as f64 / chart.size.1 as f64;
        xr = (cx - h * aspect, cx + h * aspect);
        yr = (cy - h, cy + h);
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

fn draw_chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, chart: &Chart) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let ((x0, x1), (y0, y1)) = bounds(chart);
    let mut c = ChartBuilder::on(&root)
        .caption(&chart.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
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
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    let mut any_label = false;
    for s in &chart.series {
        let col = palette(s.color);
        // A non-finite point breaks a line: a gap in the data is drawn as a gap.
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                if let Some(seg) = segments.last_mut() {
                    seg.push((x, y));
                }
            } else if segments.last().is_some_and(|seg| !seg.is_empty()) {
                segments.push(Vec::new());
            }
        }
        let segments = segments.into_iter().filter(|seg| !seg.is_empty());
        for (i, pts) in segments.enumerate() {
            let anno = match s.mark {
                Mark::Line => c
                    .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                    .map_err(e)?,
                Mark::Dashed => c
                    .draw_series(DashedLineSeries::new(pts, 6, 4, col.stroke_width(1)))
                    .map_err(e)?,
                Mark::Dots => c
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, col.filled())))
                    .map_err(e)?,
            };
            // The legend names a series once, on its first segment.
            if i == 0 && !s.name.is_empty() {
                any_label = true;
                anno.label(&s.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
                });
            }
        }
    }
    if any_label {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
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

/// Draws onto a bitmap.
pub(crate) type PngDraw<'a> =
    &'a dyn for<'b> Fn(DrawingArea<BitMapBackend<'b>, Shift>) -> Result<(), String>;
/// Draws onto an SVG document.
pub(crate) type SvgDraw<'a> =
    &'a dyn for<'b> Fn(DrawingArea<SVGBackend<'b>, Shift>) -> Result<(), String>;

pub(crate) fn render_both(
    base: &Path,
    size: (u32, u32),
    draw_png: PngDraw,
    draw_svg: SvgDraw,
) -> Result<Vec<PathBuf>, PlotError> {
    register_font();
    let png = base.with_extension("png");
    let svg = base.with_extension("svg");
    let err = |path: &Path, message: String| PlotError {
        path: path.to_path_buf(),
        message,
    };
    let mut buf = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw_png(root).map_err(|m| err(&png, m))?;
    }
    let bytes = png_bytes(&buf, size.0, size.1).map_err(|m| err(&png, m))?;
    write_atomic(&png, &bytes).map_err(|e| err(&png, e.to_string()))?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw_svg(root).map_err(|m| err(&svg, m))?;
    }
    write_atomic(&svg, text.as_bytes()).map_err(|e| err(&svg, e.to_string()))?;
    Ok(vec![png, svg])
}

/// Draws `chart` to `base.png` and `base.svg`.
pub fn line_chart(base: &Path, chart: &Chart) -> Result<Vec<PathBuf>, PlotError> {
    render_both(base, chart.size, &|r| draw_chart(r, chart), &|r| {
        draw_chart(r, chart)
    })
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
    c.configure_mesh()
        .x_desc(&m.x_label)
        .y_desc(&m.y_label)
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
    for (i, col) in m.z.iter().enumerate() {
        let x = m.x[i];
        c.draw_series(
            col.iter()
                .enumerate()
                .filter(|(j, _)| *j < m.y.len())
                .map(|(j, v)| {
                    let y = m.y[j];
                    Rectangle::new(
                        [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                        viridis(level(*v)).filled(),
                    )
                }),
        )
        .map_err(e)?;
    }
    for s in &m.overlay {
        let col = palette(s.color);
        let anno = c
            .draw_series(DashedLineSeries::new(
                s.points.clone(),
                5,
                4,
                WHITE.mix(0.9).stroke_width(1),
            ))
            .map_err(e)?;
        anno.label(&s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(50)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, -m.range_db..0.0)
        .map_err(e)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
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

/// Draws a colour map to `base.png` and `base.svg`.
pub fn color_map(base: &Path, m: &ColorMap, size: (u32, u32)) -> Result<Vec<PathBuf>, PlotError> {
    render_both(base, size, &|r| draw_map(r, m), &|r| draw_map(r, m))
}

#[cfg(test)]
mod tick_tests {
    use super::*;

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
