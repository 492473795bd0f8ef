//! The 2D parts of a frame: where the 3D view and the panels go ([`Layout`]), their
//! geometry in pixels (orbit trails, once-per-revolution markers, the spectrum, grids, the
//! scale bar) and their text, painted with egui.

use egui::{Align2, Color32, FontId, Painter, Pos2};
use glam::Mat4;

use super::mesh::Mesh2;
use super::{Camera, Rect, Style, project};
use crate::scene::{
    Banner, BodePanel, CampbellPanel, Drawing, OrbitPanel, SpectrumPanel, format_count, nice_ceil,
};

/// Where the parts of a frame go, px.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The 3D view.
    pub view3d: Rect,
    /// One square panel per orbit.
    pub orbits: Vec<Rect>,
    /// The spectrum.
    pub spectrum: Rect,
    /// The Campbell panel, right of the 3D view, when the drawing has one.
    pub campbell: Option<Rect>,
    /// The Bode strip, right of the 3D view (under the Campbell panel), when the drawing has
    /// one.
    pub bode: Option<Rect>,
    /// Pixels per egui point: text and panel margins scale with it.
    pub scale: f32,
}

/// Share of the width the Campbell panel takes beside the 3D view.
const CAMPBELL_WIDTH: f32 = 0.30;

impl Layout {
    /// The 3D view on top (the Campbell panel at its right when `campbell`), the orbit panels
    /// and the spectrum in a strip below, inside `area`.
    pub fn new(area: Rect, n_orbits: usize, campbell: bool, bode: bool, scale: f32) -> Self {
        let strip = (area.h * 0.42).min(area.w * 0.26).max(0.0);
        let top = area.h - strip;
        let n = n_orbits.max(1) as f32;
        let side = strip.min(area.w * 0.62 / n);
        let orbits = (0..n_orbits)
            .map(|i| Rect::new(area.x + i as f32 * side, area.y + top, side, strip))
            .collect();
        let used = side * n_orbits as f32;
        let cw = if campbell || bode {
            (CAMPBELL_WIDTH * area.w).floor()
        } else {
            0.0
        };
        let x = area.x + area.w - cw;
        // Both: the Campbell panel on top, the Bode strip under it.
        let split = if campbell && bode {
            (0.55 * top).floor()
        } else if campbell {
            top
        } else {
            0.0
        };
        Self {
            view3d: Rect::new(area.x, area.y, area.w - cw, top),
            orbits,
            spectrum: Rect::new(area.x + used, area.y + top, area.w - used, strip),
            campbell: campbell.then(|| Rect::new(x, area.y, cw, split)),
            bode: bode.then(|| Rect::new(x, area.y + split, cw, top - split)),
            scale,
        }
    }

    /// The layout for `drawing` in `area`.
    pub fn for_drawing(area: Rect, drawing: &Drawing, scale: f32) -> Self {
        Self::new(
            area,
            drawing.orbits.len(),
            drawing.campbell.is_some(),
            drawing.bode.is_some(),
            scale,
        )
    }
}

const BORDER: [f32; 4] = [0.09, 0.10, 0.13, 1.0];
const GRID: [f32; 4] = [0.07, 0.08, 0.10, 1.0];
const AXIS: [f32; 4] = [0.16, 0.17, 0.21, 1.0];

fn lighten(c: [f32; 4], k: f32) -> [f32; 4] {
    [
        c[0] + (1.0 - c[0]) * k,
        c[1] + (1.0 - c[1]) * k,
        c[2] + (1.0 - c[2]) * k,
        c[3],
    ]
}

fn with_alpha(c: [f32; 4], a: f32) -> [f32; 4] {
    [c[0], c[1], c[2], a]
}

/// The square plot area of an orbit panel and its half side, px.
fn orbit_plot(r: Rect, k: f32) -> ([f32; 2], f32) {
    let (left, right, top, bottom) = (40.0 * k, 10.0 * k, 24.0 * k, 22.0 * k);
    let side = (r.w - left - right).min(r.h - top - bottom).max(4.0);
    let cx = r.x + left + 0.5 * (r.w - left - right);
    let cy = r.y + top + 0.5 * (r.h - top - bottom);
    ([cx, cy], 0.5 * side)
}

/// The spectrum's plot area `[x0, y0, x1, y1]`, px.
fn spectrum_plot(r: Rect, k: f32) -> [f32; 4] {
    [
        r.x + 54.0 * k,
        r.y + 50.0 * k,
        r.x + r.w - 12.0 * k,
        r.y + r.h - 28.0 * k,
    ]
}

/// The spectrum's amplitude axis: `log10` of its bottom and top, µm.
fn spectrum_decades(s: &SpectrumPanel) -> (f32, f32) {
    let peak = s
        .freq_hz
        .iter()
        .zip(&s.amplitude_um)
        .filter(|(f, _)| **f >= s.f_range_hz[0] && **f <= s.f_range_hz[1])
        .map(|(_, a)| *a)
        .fold(0.0f32, f32::max);
    let top = if peak > 0.0 {
        (nice_ceil(peak as f64 * 1.2) as f32).log10()
    } else {
        1.0
    };
    (top - 4.0, top)
}

/// A frequency-axis step with about six labelled ticks.
fn freq_step(range: f32) -> f32 {
    nice_ceil((range / 6.0).max(1e-3) as f64) as f32
}

fn marker_color(label: &str) -> [f32; 4] {
    if label.starts_with("BP") {
        [0.45, 0.75, 0.45, 0.9]
    } else if label.contains('+') || label.contains('−') {
        [0.70, 0.45, 0.85, 0.9]
    } else if label.contains("fL") || label.ends_with("fLP") {
        [0.35, 0.55, 1.0, 0.9]
    } else {
        [1.0, 0.60, 0.25, 0.9]
    }
}

fn orbit_geometry(m: &mut Mesh2, live: &mut Mesh2, p: &OrbitPanel, r: Rect, k: f32) {
    m.frame(r.corners(), 1.0, BORDER);
    let ([cx, cy], half) = orbit_plot(r, k);
    let plot = [cx - half, cy - half, cx + half, cy + half];
    m.frame(plot, 1.0, AXIS);
    for k in [-0.5f32, 0.5] {
        m.rect(
            [cx + k * half - 0.5, plot[1], cx + k * half + 0.5, plot[3]],
            GRID,
        );
        m.rect(
            [plot[0], cy + k * half - 0.5, plot[2], cy + k * half + 0.5],
            GRID,
        );
    }
    m.rect([cx - 0.5, plot[1], cx + 0.5, plot[3]], AXIS);
    m.rect([plot[0], cy - 0.5, plot[2], cy + 0.5], AXIS);
    let s = half / p.half_range.max(1e-9);
    let to_px = |q: [f32; 2]| {
        [
            (cx + q[0] * s).clamp(plot[0], plot[2]),
            (cy - q[1] * s).clamp(plot[1], plot[3]),
        ]
    };
    let m = live;
    let base = lighten(p.color, 0.35);
    let n = p.points.len();
    for i in 1..n {
        let a0 = (i - 1) as f32 / n as f32;
        let a1 = i as f32 / n as f32;
        m.line(
            to_px(p.points[i - 1]),
            to_px(p.points[i]),
            1.8,
            with_alpha(base, a0 * a0),
            with_alpha(base, a1 * a1),
        );
    }
    let nm = p.markers.len();
    for (i, q) in p.markers.iter().enumerate() {
        let last = i + 1 == nm;
        let a = 0.35 + 0.65 * (i + 1) as f32 / nm as f32;
        m.dot(to_px(*q), if last { 4.0 } else { 2.6 }, [1.0, 1.0, 1.0, a]);
    }
    if let Some(q) = p.points.last() {
        m.dot(to_px(*q), 3.2, lighten(p.color, 0.6));
    }
}

fn spectrum_geometry(m: &mut Mesh2, live: &mut Mesh2, s: &SpectrumPanel, r: Rect, k: f32) {
    m.frame(r.corners(), 1.0, BORDER);
    let [x0, y0, x1, y1] = spectrum_plot(r, k);
    if x1 - x0 < 10.0 || y1 - y0 < 10.0 {
        return;
    }
    m.frame([x0, y0, x1, y1], 1.0, AXIS);
    let [f0, f1] = s.f_range_hz;
    let fx = |f: f32| x0 + (f - f0) / (f1 - f0).max(1e-9) * (x1 - x0);
    let (lo, hi) = spectrum_decades(s);
    let ay = |a: f32| {
        let l = a.max(1e-30).log10().clamp(lo, hi);
        y1 - (l - lo) / (hi - lo) * (y1 - y0)
    };
    for d in 1..4 {
        let y = y1 - d as f32 / 4.0 * (y1 - y0);
        m.rect([x0, y - 0.5, x1, y + 0.5], GRID);
    }
    let step = freq_step(f1 - f0);
    let mut f = (f0 / step).ceil() * step;
    while f <= f1 {
        let x = fx(f);
        m.rect([x - 0.5, y0, x + 0.5, y1], GRID);
        f += step;
    }
    if !s.waterfall.is_empty() {
        // The waterfall moves, and its colour scale and excitation lines go over it.
        let m = live;
        waterfall_geometry(m, s, [x0, y0, x1, y1], (lo, hi));
        // Its colour scale, in the amplitude axis's place: low at the bottom, high at the top.
        let (bx0, bx1) = (r.x + 10.0 * k, r.x + 18.0 * k);
        let steps = 48;
        for i in 0..steps {
            let t0 = i as f32 / steps as f32;
            let t1 = (i + 1) as f32 / steps as f32;
            let (ya, yb) = (y1 - t1 * (y1 - y0), y1 - t0 * (y1 - y0));
            m.rect([bx0, ya, bx1, yb], heat(0.5 * (t0 + t1)));
        }
        m.frame([bx0, y0, bx1, y1], 1.0, AXIS);
        for mk in &s.markers {
            m.dashed_vline(fx(mk.freq_hz), y0, y1, 1.0, marker_color(&mk.label));
        }
        return;
    }
    for mk in &s.markers {
        m.dashed_vline(fx(mk.freq_hz), y0, y1, 1.0, marker_color(&mk.label));
    }
    let m = live;
    let line = [0.45, 0.90, 0.95, 1.0];
    let mut prev: Option<[f32; 2]> = None;
    for (f, a) in s.freq_hz.iter().zip(&s.amplitude_um) {
        if *f < f0 || *f > f1 {
            prev = None;
            continue;
        }
        let p = [fx(*f), ay(*a)];
        if let Some(q) = prev {
            m.line(q, p, 1.5, line, line);
        }
        prev = Some(p);
    }
}

/// Columns a waterfall row is drawn with, at most.
const WATERFALL_COLUMNS: usize = 160;

/// A colour for `t` in 0..1: dark blue, cyan, yellow, white (linear RGB).
fn heat(t: f32) -> [f32; 4] {
    let stops = [
        [0.004, 0.006, 0.03],
        [0.0, 0.25, 0.55],
        [0.1, 0.75, 0.7],
        [0.95, 0.85, 0.1],
        [1.0, 1.0, 1.0],
    ];
    let x = t.clamp(0.0, 1.0) * (stops.len() - 1) as f32;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f32;
    let c = |k: usize| stops[i][k] + f * (stops[i + 1][k] - stops[i][k]);
    [c(0), c(1), c(2), 1.0]
}

/// The waterfall: past spectra as rows (the newest at the bottom), colour = log amplitude.
fn waterfall_geometry(m: &mut Mesh2, s: &SpectrumPanel, plot: [f32; 4], (lo, hi): (f32, f32)) {
    let [x0, y0, x1, y1] = plot;
    let [f0, f1] = s.f_range_hz;
    let bins: Vec<usize> = (0..s.freq_hz.len())
        .filter(|&i| s.freq_hz[i] >= f0 && s.freq_hz[i] <= f1)
        .collect();
    if bins.is_empty() {
        return;
    }
    let per = bins.len().div_ceil(WATERFALL_COLUMNS).max(1);
    let n_rows = s.waterfall.len();
    let rh = (y1 - y0) / crate::scene::WATERFALL_ROWS as f32;
    for (r, row) in s.waterfall.iter().enumerate() {
        let yb = y1 - (n_rows - 1 - r) as f32 * rh;
        for chunk in bins.chunks(per) {
            let a = chunk
                .iter()
                .map(|&i| row.amplitude_um[i])
                .fold(0.0f32, f32::max);
            let t = (a.max(1e-30).log10() - lo) / (hi - lo);
            let xa = x0 + (s.freq_hz[chunk[0]] - f0) / (f1 - f0).max(1e-9) * (x1 - x0);
            let last = chunk[chunk.len() - 1];
            let next = s.freq_hz.get(last + 1).copied().unwrap_or(s.freq_hz[last]);
            let xb = x0 + (next.min(f1) - f0) / (f1 - f0).max(1e-9) * (x1 - x0);
            m.rect([xa, yb - rh, xb.max(xa + 0.5), yb], heat(t));
        }
    }
}

/// The multiples of `step` in `range` (its end included within `slack`): a panel's grid lines
/// and tick labels.
fn ticks(range: [f32; 2], step: f32, slack: f32) -> impl Iterator<Item = f32> {
    let first = (range[0] / step).ceil();
    (0..)
        .map(move |k| (first + k as f32) * step)
        .take_while(move |v| *v <= range[1] + slack)
}

/// The Campbell panel's plot area `[x0, y0, x1, y1]`, px.
fn campbell_plot(r: Rect, k: f32) -> [f32; 4] {
    [
        r.x + 44.0 * k,
        r.y + 26.0 * k,
        r.x + r.w - 14.0 * k,
        r.y + r.h - 30.0 * k,
    ]
}

/// Maps `(rpm, Hz)` into the Campbell plot `p`.
fn campbell_px(c: &CampbellPanel, p: [f32; 4], q: [f32; 2]) -> [f32; 2] {
    let [x0, y0, x1, y1] = p;
    let ([r0, r1], [h0, h1]) = (c.rpm_range, c.hz_range);
    [
        x0 + (q[0] - r0) / (r1 - r0).max(1e-9) * (x1 - x0),
        y1 - (q[1] - h0) / (h1 - h0).max(1e-9) * (y1 - y0),
    ]
}

/// The part of segment `a`–`b` (rpm, Hz) below `top` Hz, if any.
fn below(a: [f32; 2], b: [f32; 2], top: f32) -> Option<([f32; 2], [f32; 2])> {
    match (a[1] <= top, b[1] <= top) {
        (true, true) => Some((a, b)),
        (false, false) => None,
        (ina, _) => {
            let t = (top - a[1]) / (b[1] - a[1]);
            let m = [a[0] + t * (b[0] - a[0]), top];
            Some(if ina { (a, m) } else { (m, b) })
        }
    }
}

/// Colour of an excitation line: its rotor's (LP blue, HP orange, ...), green for ball pass.
fn line_color(rotor: Option<usize>) -> [f32; 4] {
    match rotor {
        Some(0) => [0.35, 0.55, 1.0, 0.95],
        Some(1) => [1.0, 0.60, 0.25, 0.95],
        Some(_) => [0.70, 0.45, 0.85, 0.95],
        None => [0.45, 0.75, 0.45, 0.9],
    }
}

/// Amber of an excited critical speed and of the crossing banner.
const CRITICAL: [f32; 4] = [1.0, 0.78, 0.25, 1.0];
/// The current speed's line.
const NOW: [f32; 4] = [1.0, 0.35, 0.35, 0.95];

fn campbell_geometry(m: &mut Mesh2, c: &CampbellPanel, r: Rect, k: f32) {
    m.frame(r.corners(), 1.0, BORDER);
    let p = campbell_plot(r, k);
    let [x0, y0, x1, y1] = p;
    if x1 - x0 < 20.0 || y1 - y0 < 20.0 {
        return;
    }
    m.frame(p, 1.0, AXIS);
    let (rs, hs) = campbell_steps(c);
    for v in ticks(c.rpm_range, rs, 0.0) {
        let x = campbell_px(c, p, [v, 0.0])[0];
        m.rect([x - 0.5, y0, x + 0.5, y1], GRID);
    }
    for v in ticks(c.hz_range, hs, 0.0) {
        let y = campbell_px(c, p, [0.0, v])[1];
        m.rect([x0, y - 0.5, x1, y + 0.5], GRID);
    }
    let top = c.hz_range[1];
    let mode = [0.80, 0.82, 0.86, 0.95];
    for b in &c.branches {
        for i in 1..b.points.len() {
            let Some((a, e)) = below(b.points[i - 1], b.points[i], top) else {
                continue;
            };
            let (a, e) = (campbell_px(c, p, a), campbell_px(c, p, e));
            if b.backward[i - 1] && b.backward[i] {
                m.dashed_line(a, e, 1.4, mode);
            } else {
                m.line(a, e, 1.6, mode, mode);
            }
        }
    }
    for l in &c.lines {
        let color = line_color(l.rotor);
        let (a, e) = (campbell_px(c, p, [0.0, 0.0]), campbell_px(c, p, l.to));
        if l.synchronous {
            m.line(a, e, 1.4, color, color);
        } else {
            m.dashed_line(a, e, 1.0, color);
        }
    }
    let xn = campbell_px(c, p, [c.current_rpm, 0.0])[0];
    if xn >= x0 && xn <= x1 {
        m.dashed_vline(xn, y0, y1, 1.5, NOW);
    }
    for x in &c.criticals {
        let q = campbell_px(c, p, [x.rpm, x.hz]);
        if x.active {
            m.dot(q, 7.5, [1.0, 1.0, 1.0, 0.9]);
        }
        if x.excited {
            m.dot(q, 4.5, CRITICAL);
        } else {
            m.dot(q, 2.5, [0.55, 0.57, 0.62, 1.0]);
        }
    }
    for q in &c.current_points {
        if q[1] <= top {
            m.dot(campbell_px(c, p, *q), 3.0, NOW);
        }
    }
}

/// Grid steps of the Campbell panel: rpm and Hz, about five each.
fn campbell_steps(c: &CampbellPanel) -> (f32, f32) {
    let step = |range: f32| nice_ceil((range / 5.0).max(1e-3) as f64) as f32;
    (
        step(c.rpm_range[1] - c.rpm_range[0]),
        step(c.hz_range[1] - c.hz_range[0]),
    )
}

/// Builds the 2D geometry of a frame: tessellates the panels into `still` (what stays the same from frame to frame at a constant
/// speed: panel frames, grids, axes, excitation lines, the Campbell diagram) and `live` (orbit
/// trails, the spectrum's line, the waterfall, the Bode strip, the scale bar). Within a panel
/// the still parts come first, as they are drawn; the panels and the 3D view do not overlap,
/// so drawing all of `still`, then all of `live` gives the picture drawing each panel in turn
/// would, and `still` alone may be drawn earlier, under the 3D view ([`super::backdrop`]).
pub(super) fn build(
    still: &mut Mesh2,
    live: &mut Mesh2,
    d: &Drawing,
    layout: &Layout,
    view_proj: Mat4,
) {
    if let (Some(c), Some(r)) = (&d.campbell, layout.campbell) {
        campbell_geometry(still, c, r, layout.scale);
    }
    if let (Some(b), Some(r)) = (&d.bode, layout.bode) {
        bode_geometry(live, b, r, layout.scale);
    }
    for (p, r) in d.orbits.iter().zip(&layout.orbits) {
        orbit_geometry(still, live, p, *r, layout.scale);
    }
    if layout.spectrum.w > 20.0 {
        spectrum_geometry(still, live, &d.spectrum, layout.spectrum, layout.scale);
    }
    let m = live;
    if let Some(bar) = &d.scale_bar
        && let (Some(a), Some(b)) = (
            project(view_proj, layout.view3d, bar.from),
            project(view_proj, layout.view3d, bar.to),
        )
        && layout.view3d.contains(a)
        && layout.view3d.contains(b)
    {
        let c = [0.85, 0.85, 0.85, 1.0];
        m.line(a, b, 2.0, c, c);
        m.line([a[0] - 5.0, a[1]], [a[0] + 5.0, a[1]], 2.0, c, c);
        m.line([b[0] - 5.0, b[1]], [b[0] + 5.0, b[1]], 2.0, c, c);
    }
}

/// The picture's clear colour ([`super::BACKGROUND`], linear RGB), under a text that must
/// cover a line.
const PANEL_BACKGROUND: [f32; 4] = [
    super::BACKGROUND[0] as f32,
    super::BACKGROUND[1] as f32,
    super::BACKGROUND[2] as f32,
    1.0,
];

fn srgb(c: [f32; 4]) -> Color32 {
    let enc = |x: f32| {
        let x = x.clamp(0.0, 1.0);
        let v = if x <= 0.003_130_8 {
            12.92 * x
        } else {
            1.055 * x.powf(1.0 / 2.4) - 0.055
        };
        (v * 255.0).round() as u8
    };
    Color32::from_rgba_unmultiplied(enc(c[0]), enc(c[1]), enc(c[2]), (c[3] * 255.0) as u8)
}

const TEXT: Color32 = Color32::from_rgb(215, 218, 225);
const DIM: Color32 = Color32::from_rgb(140, 145, 155);

/// Text painted with egui at `ppp` pixels per egui point.
struct Pen<'a> {
    painter: &'a Painter,
    ppp: f32,
    small: FontId,
    body: FontId,
}

impl Pen<'_> {
    /// A pixel position as an egui point.
    fn pt(&self, x: f32, y: f32) -> Pos2 {
        Pos2::new(x / self.ppp, y / self.ppp)
    }

    /// Small text at `(x, y)` px; returns where it went, px.
    fn small(
        &self,
        (x, y): (f32, f32),
        align: Align2,
        text: impl ToString,
        color: Color32,
    ) -> [f32; 4] {
        let r = self
            .painter
            .text(self.pt(x, y), align, text, self.small.clone(), color);
        [
            r.min.x * self.ppp,
            r.min.y * self.ppp,
            r.max.x * self.ppp,
            r.max.y * self.ppp,
        ]
    }

    /// The size of `text` in the small font, px.
    fn small_size(&self, text: &str) -> [f32; 2] {
        let g = self
            .painter
            .layout_no_wrap(text.to_string(), self.small.clone(), TEXT);
        [g.size().x * self.ppp, g.size().y * self.ppp]
    }
}

/// Where a label of `size` px beside the point `at` px goes: the first of above-right,
/// below-right, above-left, below-left (`gap` px from the point; to the right first, so
/// that a number does not drift toward the dot on its left) that stays inside `bounds`
/// (`[x0, y0, x1, y1]` px) and overlaps none of `taken`; if none does, the first inside
/// `bounds`, else above-right. Returns the anchor and alignment to paint it with, and its box.
fn place_beside(
    at: [f32; 2],
    size: [f32; 2],
    gap: [f32; 2],
    bounds: [f32; 4],
    taken: &[[f32; 4]],
) -> ((f32, f32), Align2, [f32; 4]) {
    let [x, y] = at;
    let [w, h] = size;
    let [gx, gy] = gap;
    let candidates = [
        (
            (x + gx, y - gy),
            Align2::LEFT_BOTTOM,
            [x + gx, y - gy - h, x + gx + w, y - gy],
        ),
        (
            (x + gx, y + gy),
            Align2::LEFT_TOP,
            [x + gx, y + gy, x + gx + w, y + gy + h],
        ),
        (
            (x - gx, y - gy),
            Align2::RIGHT_BOTTOM,
            [x - gx - w, y - gy - h, x - gx, y - gy],
        ),
        (
            (x - gx, y + gy),
            Align2::RIGHT_TOP,
            [x - gx - w, y + gy, x - gx, y + gy + h],
        ),
    ];
    first_clear(&candidates, bounds, taken)
}

/// The first of `candidates` (anchor, alignment, box px) inside `bounds` and clear of
/// `taken`; else the first inside `bounds`; else the first.
fn first_clear(
    candidates: &[((f32, f32), Align2, [f32; 4])],
    bounds: [f32; 4],
    taken: &[[f32; 4]],
) -> ((f32, f32), Align2, [f32; 4]) {
    let inside = |b: &[f32; 4]| {
        b[0] >= bounds[0] && b[1] >= bounds[1] && b[2] <= bounds[2] && b[3] <= bounds[3]
    };
    let overlaps =
        |a: &[f32; 4], b: &[f32; 4]| a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3];
    candidates
        .iter()
        .find(|c| inside(&c.2) && !taken.iter().any(|t| overlaps(&c.2, t)))
        .or_else(|| candidates.iter().find(|c| inside(&c.2)))
        .or(candidates.first())
        .copied()
        .unwrap_or(((0.0, 0.0), Align2::LEFT_TOP, [0.0; 4]))
}

/// Paints the frame's text with egui (`ppp`: pixels per egui point): what stays the same at
/// a constant speed (axes, titles, excitation labels, the Campbell panel's text) with
/// `still`, what moves (the overlay, the orbits' peaks, the scale bar, labels, banners, the
/// Bode strip) with `live`. The two may be one painter; nothing of one overlaps the other's
/// geometry ([`build`]), so `still`'s text may be drawn under the live parts.
pub(super) fn paint_text(
    still: &Painter,
    live: &Painter,
    d: &Drawing,
    layout: &Layout,
    camera: &Camera,
    style: Style,
    ppp: f32,
) {
    let pen = |painter| Pen {
        painter,
        ppp: if ppp > 0.0 { ppp } else { 1.0 },
        small: FontId::proportional(11.5),
        body: FontId::proportional(13.5),
    };
    let (still, live) = (pen(still), pen(live));
    view_text(&live, d, layout, camera, style);
    for (p, r) in d.orbits.iter().zip(&layout.orbits) {
        orbit_text(&still, &live, p, *r, layout.scale);
    }
    if layout.spectrum.w > 20.0 {
        spectrum_text(&still, &live, &d.spectrum, layout.spectrum, layout.scale);
    }
    if let (Some(c), Some(r)) = (&d.campbell, layout.campbell) {
        campbell_text(&still, c, r, layout.scale);
    }
    if let (Some(b), Some(r)) = (&d.bode, layout.bode) {
        bode_text(&live, b, r, layout.scale);
    }
    if let Some(b) = &d.banner {
        banner_text(&live, b, layout.view3d);
    }
}

/// The Bode strip's plot area, px (the Campbell panel's margins).
fn bode_plot(r: Rect, k: f32) -> [f32; 4] {
    campbell_plot(r, k)
}

/// Maps `(rpm, µm)` into the Bode plot `p`.
fn bode_px(b: &BodePanel, p: [f32; 4], q: [f32; 2]) -> [f32; 2] {
    let [x0, y0, x1, y1] = p;
    let [r0, r1] = b.rpm_range;
    [
        x0 + (q[0] - r0) / (r1 - r0).max(1e-9) * (x1 - x0),
        y1 - (q[1] / b.amplitude_top.max(1e-9)).clamp(0.0, 1.0) * (y1 - y0),
    ]
}

/// The Bode strip's speed grid step, rpm.
fn bode_step(b: &BodePanel) -> f32 {
    nice_ceil(((b.rpm_range[1] - b.rpm_range[0]) / 5.0).max(1e-3) as f64) as f32
}

fn bode_geometry(m: &mut Mesh2, b: &BodePanel, r: Rect, k: f32) {
    m.frame(r.corners(), 1.0, BORDER);
    let p = bode_plot(r, k);
    let [x0, y0, x1, y1] = p;
    if x1 - x0 < 20.0 || y1 - y0 < 20.0 {
        return;
    }
    m.frame(p, 1.0, AXIS);
    for i in 1..4 {
        let y = y1 - i as f32 / 4.0 * (y1 - y0);
        m.rect([x0, y - 0.5, x1, y + 0.5], GRID);
    }
    let rs = bode_step(b);
    for v in ticks(b.rpm_range, rs, 0.0) {
        let x = bode_px(b, p, [v, 0.0])[0];
        m.rect([x - 0.5, y0, x + 0.5, y1], GRID);
    }
    for c in &b.curves {
        let color = line_color(Some(c.rotor));
        for w in c.points.windows(2) {
            let (a, e) = (bode_px(b, p, w[0]), bode_px(b, p, w[1]));
            m.line(a, e, 1.6, color, color);
        }
    }
    let xn = bode_px(b, p, [b.current_rpm, 0.0])[0];
    if xn >= x0 && xn <= x1 {
        m.dashed_vline(xn, y0, y1, 1.5, NOW);
    }
}

/// The Bode strip's title, axes and curve labels.
fn bode_text(pen: &Pen, b: &BodePanel, r: Rect, scale: f32) {
    pen.small((r.x + 8.0, r.y + 5.0), Align2::LEFT_TOP, &b.title, TEXT);
    let p = bode_plot(r, scale);
    let [x0, y0, x1, y1] = p;
    if x1 - x0 < 20.0 || y1 - y0 < 20.0 {
        return;
    }
    for i in 0..=4 {
        let y = y1 - i as f32 / 4.0 * (y1 - y0);
        let v = b.amplitude_top as f64 * i as f64 / 4.0;
        pen.small((x0 - 4.0, y), Align2::RIGHT_CENTER, format_count(v), DIM);
    }
    let rs = bode_step(b);
    for v in ticks(b.rpm_range, rs, 1e-3) {
        let x = bode_px(b, p, [v, 0.0])[0];
        pen.small(
            (x, y1 + 3.0),
            Align2::CENTER_TOP,
            format_count(v as f64),
            DIM,
        );
    }
    pen.small(
        (x1, y1 + 14.0 * pen.ppp),
        Align2::RIGHT_TOP,
        &b.x_label,
        DIM,
    );
    for (i, c) in b.curves.iter().enumerate() {
        pen.small(
            (x0 + 6.0, y0 + 4.0 + 13.0 * pen.ppp * i as f32),
            Align2::LEFT_TOP,
            &c.label,
            srgb(line_color(Some(c.rotor))),
        );
    }
    if b.curves.iter().all(|c| c.points.len() < 2) {
        // A curve needs two windows' points; until then the strip would be bare. On a
        // backing of the panel's colour: the current speed's line runs through the middle.
        let galley = pen.painter.layout_no_wrap(
            "waiting for whole windows…".to_string(),
            pen.body.clone(),
            DIM,
        );
        let at = pen.pt(0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let rect = Align2::CENTER_CENTER.anchor_size(at, galley.size());
        pen.painter
            .rect_filled(rect.expand(3.0), 2.0, srgb(PANEL_BACKGROUND));
        pen.painter.galley(rect.min, galley, DIM);
    }
}

/// The Campbell panel's title, axes, line labels and critical-speed numbers.
fn campbell_text(pen: &Pen, c: &CampbellPanel, r: Rect, scale: f32) {
    pen.small((r.x + 8.0, r.y + 5.0), Align2::LEFT_TOP, &c.title, TEXT);
    let p = campbell_plot(r, scale);
    let [x0, y0, x1, y1] = p;
    if x1 - x0 < 20.0 || y1 - y0 < 20.0 {
        return;
    }
    let (rs, hs) = campbell_steps(c);
    for v in ticks(c.rpm_range, rs, 1e-3) {
        let x = campbell_px(c, p, [v, 0.0])[0];
        pen.small(
            (x, y1 + 3.0),
            Align2::CENTER_TOP,
            format_count(v as f64),
            DIM,
        );
    }
    pen.small(
        (x1, y1 + 14.0 * pen.ppp),
        Align2::RIGHT_TOP,
        &c.x_label,
        DIM,
    );
    for v in ticks(c.hz_range, hs, 1e-3) {
        let y = campbell_px(c, p, [0.0, v])[1];
        pen.small(
            (x0 - 4.0, y),
            Align2::RIGHT_CENTER,
            format_count(v as f64),
            DIM,
        );
    }
    pen.small((x0 + 4.0, y0 + 2.0), Align2::LEFT_TOP, "Hz", DIM);
    // The critical speeds' dots, then the lines' labels (below the line's end, or above it
    // where a dot is in the way, or stacked lower where steep lines end close together at
    // the top: the ball-pass and 2x lines of `--campbell-all`), then the dots' numbers:
    // nothing covers what came before. The lines' labels keep off the mode curves too (each
    // segment's box, a pixel wider than the curve), where a place off them is free.
    let mut taken = mode_segment_boxes(c, p);
    let n_modes = taken.len();
    taken.extend(c.criticals.iter().filter(|x| x.number.is_some()).map(|x| {
        let q = campbell_px(c, p, [x.rpm, x.hz]);
        [q[0] - 5.0, q[1] - 5.0, q[0] + 5.0, q[1] + 5.0]
    }));
    for l in &c.lines {
        let [x, y] = campbell_px(c, p, l.to);
        let [w, h] = pen.small_size(&l.label);
        let below = |k: f32| {
            let top = y + 2.0 + k * (h + 1.0);
            (
                (x - 3.0, top),
                Align2::RIGHT_TOP,
                [x - 3.0 - w, top, x - 3.0, top + h],
            )
        };
        let above = [x - 3.0 - w, y - 2.0 - h, x - 3.0, y - 2.0];
        let (at, align, rect) = first_clear(
            &[
                below(0.0),
                ((x - 3.0, y - 2.0), Align2::RIGHT_BOTTOM, above),
                below(1.0),
                below(2.0),
                below(3.0),
                below(4.0),
                below(5.0),
            ],
            [x0, y0, x1, y1],
            &taken,
        );
        pen.small(at, align, &l.label, srgb(line_color(l.rotor)));
        taken.push(rect);
    }
    // The numbers sit beside their dots, which lie on the curves.
    taken.drain(..n_modes);
    // A critical speed's number goes beside its dot where it stays in the plot and clear of
    // the lines' labels and the other numbers (near the right edge: to the dot's left).
    for x in &c.criticals {
        if let Some(n) = x.number {
            let q = campbell_px(c, p, [x.rpm, x.hz]);
            let text = n.to_string();
            let (at, align, rect) = place_beside(q, pen.small_size(&text), [6.0, 4.0], p, &taken);
            pen.small(at, align, &text, srgb(CRITICAL));
            taken.push(rect);
        }
    }
}

/// The boxes (px) of the mode curves' segments inside the Campbell plot `p`, a pixel wider
/// than the curve each way.
fn mode_segment_boxes(c: &CampbellPanel, p: [f32; 4]) -> Vec<[f32; 4]> {
    let top = c.hz_range[1];
    let mut out = Vec::new();
    for b in &c.branches {
        for w in b.points.windows(2) {
            if let Some((a, e)) = below(w[0], w[1], top) {
                let (a, e) = (campbell_px(c, p, a), campbell_px(c, p, e));
                out.push([
                    a[0].min(e[0]) - 1.0,
                    a[1].min(e[1]) - 1.5,
                    a[0].max(e[0]) + 1.0,
                    a[1].max(e[1]) + 1.5,
                ]);
            }
        }
    }
    out
}

/// The crossing banner along the bottom of the 3D view: amber while a critical speed is
/// being crossed, quieter after it.
fn banner_text(pen: &Pen, b: &Banner, v3: Rect) {
    let (fg, bg) = if b.crossing {
        (Color32::from_rgb(25, 20, 5), srgb(CRITICAL))
    } else {
        (TEXT, Color32::from_black_alpha(170))
    };
    let galley = pen
        .painter
        .layout_no_wrap(b.text.clone(), pen.body.clone(), fg);
    let at = pen.pt(v3.x + 0.5 * v3.w, v3.y + v3.h - 14.0 * pen.ppp);
    let rect = Align2::CENTER_BOTTOM.anchor_size(at, galley.size());
    pen.painter.rect_filled(rect.expand(5.0), 4.0, bg);
    pen.painter.galley(rect.min, galley, fg);
}

/// The overlay lines, the scale bar's length and (teaching) the parts' names in the 3D view.
fn view_text(pen: &Pen, d: &Drawing, layout: &Layout, camera: &Camera, style: Style) {
    let (painter, ppp) = (pen.painter, pen.ppp);
    let v3 = layout.view3d;
    for (i, line) in d.overlay.iter().enumerate() {
        painter.text(
            pen.pt(v3.x + 10.0 * ppp, v3.y + (8.0 + 18.0 * i as f32) * ppp),
            Align2::LEFT_TOP,
            line,
            pen.body.clone(),
            TEXT,
        );
    }
    let (view_proj, _) = camera.matrices(d.bounds, v3.w / v3.h.max(1.0));
    if let Some(bar) = &d.scale_bar
        && let Some(b) = project(view_proj, v3, bar.to)
        && v3.contains(b)
    {
        pen.small((b[0] + 8.0, b[1]), Align2::LEFT_CENTER, &bar.label, TEXT);
    }
    if style.labels {
        for l in &d.labels {
            if let Some(p) = project(view_proj, v3, l.at)
                && v3.contains(p)
            {
                // Laid out once: its box goes under it, then the text.
                let galley =
                    painter.layout_no_wrap(l.text.clone(), pen.small.clone(), Color32::WHITE);
                let r = Align2::CENTER_CENTER.anchor_size(pen.pt(p[0], p[1]), galley.size());
                painter.rect_filled(r.expand(2.0), 3.0, Color32::from_black_alpha(150));
                painter.galley(r.min, galley, Color32::WHITE);
            }
        }
    }
}

/// An orbit panel's title with its peak, and its axes' ends and names (µm).
fn orbit_text(pen: &Pen, live: &Pen, p: &OrbitPanel, r: Rect, scale: f32) {
    let ([cx, cy], half) = orbit_plot(r, scale);
    live.small(
        (r.x + 8.0, r.y + 5.0),
        Align2::LEFT_TOP,
        format!("{}   r max {:.1} µm", p.title, p.peak),
        srgb(lighten(p.color, 0.45)),
    );
    let hr = format_count(p.half_range as f64);
    let below = cy + half + 3.0;
    pen.small((cx + half, below), Align2::RIGHT_TOP, &hr, DIM);
    pen.small((cx - half, below), Align2::LEFT_TOP, format!("-{hr}"), DIM);
    pen.small((cx, below), Align2::CENTER_TOP, "x (µm)", DIM);
    let left = cx - half - 3.0;
    pen.small((left, cy - half), Align2::RIGHT_TOP, &hr, DIM);
    pen.small(
        (left, cy + half - 6.0),
        Align2::RIGHT_BOTTOM,
        format!("-{hr}"),
        DIM,
    );
    pen.small((left, cy), Align2::RIGHT_CENTER, "y (µm)", DIM);
}

/// The spectrum panel's title, axes, excitation labels, waterfall rows and filling notice.
fn spectrum_text(pen: &Pen, live: &Pen, s: &SpectrumPanel, r: Rect, scale: f32) {
    pen.small((r.x + 8.0, r.y + 5.0), Align2::LEFT_TOP, &s.title, TEXT);
    let [x0, y0, x1, y1] = spectrum_plot(r, scale);
    if x1 - x0 < 10.0 || y1 - y0 < 10.0 {
        return;
    }
    let [f0, f1] = s.f_range_hz;
    let fx = |f: f32| x0 + (f - f0) / (f1 - f0).max(1e-9) * (x1 - x0);
    let (lo, hi) = spectrum_decades(s);
    if s.waterfall.is_empty() {
        for dd in 0..=4 {
            let y = y1 - dd as f32 / 4.0 * (y1 - y0);
            let v = 10f64.powf((lo + (hi - lo) * dd as f32 / 4.0) as f64);
            pen.small((x0 - 4.0, y), Align2::RIGHT_CENTER, format_count(v), DIM);
        }
    }
    let step = freq_step(f1 - f0);
    let mut f = (f0 / step).ceil() * step;
    // The unit goes with the last tick ("250 Hz"), right-aligned there when it would
    // leave the panel, so it never sits on another tick.
    let last = ((f1 + 1e-3) / step).floor() * step;
    while f <= f1 + 1e-3 {
        let mut text = if f < 0.0 {
            format!("-{}", format_count(-f as f64))
        } else {
            format_count(f as f64)
        };
        let mut align = Align2::CENTER_TOP;
        let mut x = fx(f);
        if (f - last).abs() < 1e-3 {
            text.push_str(" Hz");
            if x1 - x < 30.0 * scale {
                align = Align2::RIGHT_TOP;
                x = x.max(x1 - 2.0) + 10.0 * scale;
            }
        }
        pen.small((x, y1 + 3.0), align, text, DIM);
        f += step;
    }
    if !s.waterfall.is_empty() {
        // The colour scale's ends (µm), beside the bar.
        let bx = r.x + 20.0 * scale;
        pen.small(
            (bx, y0),
            Align2::LEFT_TOP,
            format_count(10f64.powf(hi as f64)),
            DIM,
        );
        pen.small(
            (bx, y1),
            Align2::LEFT_BOTTOM,
            format_count(10f64.powf(lo as f64)),
            DIM,
        );
        pen.small((bx, 0.5 * (y0 + y1)), Align2::LEFT_CENTER, "µm", DIM);
    }
    excitation_labels(pen, s, y0, &fx);
    if !s.waterfall.is_empty() {
        let n = s.waterfall.len();
        let rh = (y1 - y0) / crate::scene::WATERFALL_ROWS as f32;
        for (r, row) in s.waterfall.iter().enumerate().rev().step_by(12) {
            let y = y1 - (n - 1 - r) as f32 * rh - 0.5 * rh;
            live.small(
                (x1 - 4.0 * pen.ppp, y),
                Align2::RIGHT_CENTER,
                format!("{:.0} rpm  {:.2} s", row.rpm, row.time_s),
                TEXT,
            );
        }
    }
    if !s.ready {
        live.painter.text(
            pen.pt(0.5 * (x0 + x1), 0.5 * (y0 + y1)),
            Align2::CENTER_CENTER,
            "filling the window…",
            pen.body.clone(),
            DIM,
        );
    }
}

/// Excitation labels above the spectrum (top `y0`, frequency to x by `fx`), in up to two
/// rows; a label that finds no room in either is left out (its line is still drawn).
fn excitation_labels(pen: &Pen, s: &SpectrumPanel, y0: f32, fx: &dyn Fn(f32) -> f32) {
    let mut right_end = [f32::NEG_INFINITY; 2];
    let mut order: Vec<usize> = (0..s.markers.len()).collect();
    order.sort_by(|a, b| s.markers[*a].freq_hz.total_cmp(&s.markers[*b].freq_hz));
    for i in order {
        let mk = &s.markers[i];
        let x = fx(mk.freq_hz);
        let half = (3.2 * mk.label.chars().count() as f32 + 2.0) * pen.ppp;
        let Some(row) = (0..2).find(|&k| x - half > right_end[k]) else {
            continue;
        };
        right_end[row] = x + half;
        pen.small(
            (x, y0 - (2.0 + 13.0 * row as f32) * pen.ppp),
            Align2::CENTER_BOTTOM,
            &mk.label,
            srgb(marker_color(&mk.label)),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::place_beside;

    #[test]
    fn the_campbell_lines_labels_stay_apart_where_steep_lines_end_close_together() {
        // `--campbell-all` on paper-study: five steep lines leave the top of the plot within
        // 300 rpm of one another; their labels used to be painted over each other there.
        use crate::scene::{CampbellLine, CampbellPanel};
        let names = [
            "BPF bearing 4",
            "BPF bearing 3",
            "BPF bearing 2",
            "2x LP",
            "2x HP",
        ];
        let ends = [1000.0, 1100.0, 1180.0, 1190.0, 1300.0];
        // A mode at 46.5 Hz across the plot, where the second stacked label used to sit
        // (paper-study's 45 Hz pair).
        let mode = crate::scene::CampbellBranch {
            mode: 3,
            points: (0..=40).map(|i| [50.0 * i as f32, 46.5]).collect(),
            backward: vec![false; 41],
        };
        let c = CampbellPanel {
            branches: vec![mode],
            title: "Campbell diagram".into(),
            x_label: "rpm (HP)".into(),
            rpm_range: [0.0, 2000.0],
            hz_range: [0.0, 50.0],
            lines: names
                .iter()
                .zip(ends)
                .map(|(name, rpm)| CampbellLine {
                    label: name.to_string(),
                    to: [rpm, 50.0],
                    rotor: None,
                    synchronous: false,
                })
                .collect(),
            ..Default::default()
        };
        let r = super::Rect::new(0.0, 0.0, 380.0, 400.0);
        let labels: Vec<(String, egui::Rect)> =
            painted_texts([400.0, 420.0], |pen| super::campbell_text(pen, &c, r, 1.0))
                .into_iter()
                .filter(|(t, _)| names.contains(&t.as_str()))
                .collect();
        assert_eq!(labels.len(), names.len(), "{labels:?}");
        let p = super::campbell_plot(r, 1.0);
        let [x0, y0, x1, y1] = p;
        let plot = egui::Rect::from_min_max(egui::pos2(x0, y0), egui::pos2(x1, y1));
        let mode_y = super::campbell_px(&c, p, [0.0, 46.5])[1];
        for (i, (a, ra)) in labels.iter().enumerate() {
            assert!(
                plot.contains_rect(*ra),
                "{a} {ra:?} leaves the plot {plot:?}"
            );
            assert!(
                ra.min.y > mode_y + 1.0 || ra.max.y < mode_y - 1.0,
                "{a} {ra:?} is painted over the mode curve at y = {mode_y}"
            );
            for (b, rb) in &labels[i + 1..] {
                let overlap = ra.intersect(*rb);
                assert!(
                    overlap.width() <= 0.0 || overlap.height() <= 0.0,
                    "{a} {ra:?} overlaps {b} {rb:?}"
                );
            }
        }
    }

    /// The texts (and their bounds) that `paint` paints with a pen at 1 px a point on a
    /// screen of `size` points.
    fn painted_texts(size: [f32; 2], paint: impl Fn(&super::Pen)) -> Vec<(String, egui::Rect)> {
        let ctx = egui::Context::default();
        let raw = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(size[0], size[1]),
            )),
            ..Default::default()
        };
        let out = ctx.run_ui(raw, |ui| {
            paint(&super::Pen {
                painter: ui.painter(),
                ppp: 1.0,
                small: egui::FontId::proportional(11.5),
                body: egui::FontId::proportional(13.5),
            });
        });
        out.shapes
            .iter()
            .filter_map(|s| match &s.shape {
                egui::Shape::Text(t) => {
                    Some((t.galley.text().to_string(), t.visual_bounding_rect()))
                }
                _ => None,
            })
            .collect()
    }

    /// The texts `bode_text` paints for `b` in a 400 × 200 strip.
    fn bode_texts(b: &crate::scene::BodePanel) -> Vec<String> {
        let r = super::Rect::new(0.0, 0.0, 400.0, 200.0);
        painted_texts([420.0, 220.0], |pen| super::bode_text(pen, b, r, 1.0))
            .into_iter()
            .map(|(t, _)| t)
            .collect()
    }

    #[test]
    fn a_bode_strip_without_two_points_says_what_it_waits_for() {
        use crate::scene::{BodeCurve, BodePanel};
        let mut b = BodePanel {
            title: "1x of HP:3 x".into(),
            x_label: "rpm (HP)".into(),
            rpm_range: [1000.0, 3000.0],
            amplitude_top: 50.0,
            curves: vec![BodeCurve {
                label: "1x LP".into(),
                rotor: 0,
                points: vec![[2000.0, 10.0]],
            }],
            current_rpm: 2000.0,
        };
        let waiting = "waiting for whole windows…";
        assert!(bode_texts(&b).iter().any(|t| t == waiting));
        b.curves[0].points.push([2100.0, 12.0]);
        assert!(!bode_texts(&b).iter().any(|t| t == waiting));
    }

    const PLOT: [f32; 4] = [0.0, 0.0, 200.0, 100.0];

    #[test]
    fn a_number_goes_above_right_of_its_dot_where_there_is_room() {
        let (_, _, r) = place_beside([50.0, 50.0], [8.0, 12.0], [6.0, 4.0], PLOT, &[]);
        assert_eq!(r, [56.0, 34.0, 64.0, 46.0]);
    }

    #[test]
    fn near_the_right_edge_a_number_goes_to_the_left_of_its_dot() {
        // The paper-study picture: the second critical at the panel's right end.
        let (_, _, r) = place_beside([195.0, 50.0], [8.0, 12.0], [6.0, 4.0], PLOT, &[]);
        assert!(r[2] <= 195.0 && r[0] >= PLOT[0], "{r:?}");
    }

    #[test]
    fn a_number_keeps_clear_of_a_lines_label() {
        // "1x HP" right-aligned at the right edge, just above-left and above-right of the dot.
        let label = [150.0, 30.0, 197.0, 47.0];
        let (_, _, r) = place_beside([180.0, 50.0], [8.0, 12.0], [6.0, 4.0], PLOT, &[label]);
        let clear = r[2] <= label[0] || r[0] >= label[2] || r[3] <= label[1] || r[1] >= label[3];
        assert!(clear, "{r:?} overlaps {label:?}");
        assert!(
            r[0] >= 0.0 && r[2] <= 200.0 && r[1] >= 0.0 && r[3] <= 100.0,
            "{r:?}"
        );
    }

    #[test]
    fn a_lines_label_moves_above_its_end_when_a_critical_dot_is_below() {
        use egui::Align2;
        // "1x HP" (40 × 12 px) at the end (197, 20) of its line; a dot just below the end.
        let (x, y, w, h) = (197.0, 20.0, 40.0, 12.0);
        let below = [x - 3.0 - w, y + 2.0, x - 3.0, y + 2.0 + h];
        let above = [x - 3.0 - w, y - 2.0 - h, x - 3.0, y - 2.0];
        let dot = [180.0, 21.0, 190.0, 31.0];
        let cands = [
            ((x - 3.0, y + 2.0), Align2::RIGHT_TOP, below),
            ((x - 3.0, y - 2.0), Align2::RIGHT_BOTTOM, above),
        ];
        assert_eq!(super::first_clear(&cands, PLOT, &[dot]).2, above);
        assert_eq!(super::first_clear(&cands, PLOT, &[]).2, below);
    }

    #[test]
    fn with_no_clear_place_a_number_still_stays_inside_the_plot() {
        let everywhere = [0.0, 0.0, 200.0, 100.0];
        let (_, _, r) = place_beside([195.0, 50.0], [8.0, 12.0], [6.0, 4.0], PLOT, &[everywhere]);
        assert!(r[2] <= 200.0 && r[0] >= 0.0, "{r:?}");
    }
}
