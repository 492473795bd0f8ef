//! CPU meshing of a [`Drawing`](crate::scene::Drawing)'s 3D parts (tubes, annuli, balls) into
//! triangle lists, and of the 2D panels into pixel-space triangles. Buffers are kept and
//! cleared between frames, so a steady picture stops allocating. The 3D solids are closed
//! and their triangles wound counter-clockwise seen from outside (from where their outward
//! normals point), so that the opaque pipeline can leave out the faces turned away.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

use crate::scene::{Annulus, Ball, Tube};

/// Vertices around a tube or an annulus.
const RING: usize = 32;

/// A vertex of the 3D scene: world position (m), normal, linear RGBA colour.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Vertex3 {
    /// Position, world m.
    pub position: [f32; 3],
    /// Normal (unit).
    pub normal: [f32; 3],
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// A vertex of the 2D panels: position in pixels (origin top left), linear RGBA colour.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Vertex2 {
    /// Position, px.
    pub position: [f32; 2],
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// Whether [`Mesh3`]'s quad strip winds its triangles the other way.
#[derive(Debug, Clone, Copy)]
enum Flip {
    No,
    Yes,
}

/// A triangle mesh being built.
#[derive(Debug, Default)]
pub struct Mesh3 {
    /// Vertices.
    pub vertices: Vec<Vertex3>,
    /// Triangle indices.
    pub indices: Vec<u32>,
}

/// Stripe pattern that turns with the shaft: lighter in one third of each 120° sector.
fn stripe(phi: f32, spin: f32, color: [f32; 4]) -> [f32; 4] {
    let sector = std::f32::consts::TAU / 3.0;
    let s = (phi - spin).rem_euclid(sector) / sector;
    let k = if s < 0.18 { 1.55 } else { 1.0 };
    [
        (color[0] * k).min(1.0),
        (color[1] * k).min(1.0),
        (color[2] * k).min(1.0),
        color[3],
    ]
}

/// Two unit vectors perpendicular to `axis` and to each other: `u` as close to world up as
/// possible, `v = axis × u`.
fn frame(axis: Vec3) -> (Vec3, Vec3) {
    let a = axis.normalize_or(Vec3::X);
    let up = if a.y.abs() > 0.9 { Vec3::Z } else { Vec3::Y };
    let u = (up - a * up.dot(a)).normalize();
    (u, a.cross(u))
}

impl Mesh3 {
    /// Empties the mesh, keeping its memory.
    pub fn clear(&mut self) {
        self.vertices.clear();
        self.indices.clear();
    }

    fn push(&mut self, p: Vec3, n: Vec3, color: [f32; 4]) -> u32 {
        let i = self.vertices.len() as u32;
        self.vertices.push(Vertex3 {
            position: p.to_array(),
            normal: n.to_array(),
            color,
        });
        i
    }

    /// Two triangles per step between the rows `a0 ..= a0 + n` and `b0 ..= b0 + n`, wound
    /// counter-clockwise seen from the side of `(b − a) × (a₁ − a)` (`Flip::No`) or from the
    /// other side (`Flip::Yes`, the same triangles wound the other way): each caller names the
    /// side its solid's outside is on, so that the opaque pipeline can cull the faces turned
    /// away (the unit test below checks every solid).
    fn quad_strip(&mut self, a0: u32, b0: u32, n: usize, flip: Flip) {
        for k in 0..n {
            let (a, b) = (a0 + k as u32, b0 + k as u32);
            let quad = match flip {
                Flip::No => [a, b, a + 1, a + 1, b, b + 1],
                Flip::Yes => [a, a + 1, b, a + 1, b + 1, b],
            };
            self.indices.extend_from_slice(&quad);
        }
    }

    /// A flat disk (a tube's end cap) facing `normal`.
    fn cap(&mut self, c: Vec3, normal: Vec3, radius: f32, color: [f32; 4]) {
        let (u, v) = frame(normal);
        let centre = self.push(c, normal, color);
        let first = self.vertices.len() as u32;
        for k in 0..=RING {
            let phi = std::f32::consts::TAU * k as f32 / RING as f32;
            self.push(c + radius * (phi.cos() * u + phi.sin() * v), normal, color);
        }
        // Counter-clockwise about `normal` (`frame` gives `u × v = normal`).
        for k in 0..RING as u32 {
            self.indices
                .extend_from_slice(&[centre, first + k, first + k + 1]);
        }
    }

    /// A shaft along its centreline, with end caps: a ring of vertices at each of the
    /// centreline points `rings` names (increasing indices into `t.points`, the first and
    /// the last among them; [`tube_rings`] picks them), joined ring to ring.
    pub fn tube(&mut self, t: &Tube, rings: &[usize]) {
        let n = t.points.len().min(t.radius.len());
        let m = rings.len();
        if n < 2 || m < 2 || rings.iter().any(|&i| i >= n) {
            return;
        }
        let point = |j: usize| Vec3::from_array(t.points[rings[j]]);
        let mut prev_row = None;
        for (j, &i) in rings.iter().enumerate() {
            let tangent =
                (point((j + 1).min(m - 1)) - point(j.saturating_sub(1))).normalize_or(Vec3::X);
            let (u, v) = frame(tangent);
            let row = self.vertices.len() as u32;
            for k in 0..=RING {
                let phi = std::f32::consts::TAU * k as f32 / RING as f32;
                let dir = phi.cos() * u + phi.sin() * v;
                self.push(
                    point(j) + t.radius[i] * dir,
                    dir,
                    stripe(phi, t.spin, t.color),
                );
            }
            if let Some(prev) = prev_row {
                self.quad_strip(prev, row, RING, Flip::Yes);
            }
            prev_row = Some(row);
        }
        let d0 = (point(0) - point(1)).normalize_or(-Vec3::X);
        let d1 = (point(m - 1) - point(m - 2)).normalize_or(Vec3::X);
        self.cap(point(0), d0, t.radius[rings[0]], t.color);
        self.cap(point(m - 1), d1, t.radius[rings[m - 1]], t.color);
    }

    /// A disk, flange or race: inner and outer cylinders and both faces.
    pub fn annulus(&mut self, a: &Annulus) {
        let axis = Vec3::from_array(a.axis).normalize_or(Vec3::X);
        let (u, v) = frame(axis);
        let c = Vec3::from_array(a.center);
        let h = 0.5 * a.thickness * axis;
        let spin = a.spin;
        let color = |phi: f32| match spin {
            Some(s) => stripe(phi, s, a.color),
            None => a.color,
        };
        let ring = |m: &mut Mesh3, r: f32, off: Vec3, normal: Option<Vec3>, outward: f32| {
            let start = m.vertices.len() as u32;
            for k in 0..=RING {
                let phi = std::f32::consts::TAU * k as f32 / RING as f32;
                let dir = phi.cos() * u + phi.sin() * v;
                let nrm = normal.unwrap_or(dir * outward);
                m.push(c + off + r * dir, nrm, color(phi));
            }
            start
        };
        // Outer and inner cylinders.
        let o0 = ring(self, a.outer_radius, -h, None, 1.0);
        let o1 = ring(self, a.outer_radius, h, None, 1.0);
        self.quad_strip(o0, o1, RING, Flip::Yes);
        let i0 = ring(self, a.inner_radius, -h, None, -1.0);
        let i1 = ring(self, a.inner_radius, h, None, -1.0);
        self.quad_strip(i0, i1, RING, Flip::No);
        // Faces.
        let f0o = ring(self, a.outer_radius, -h, Some(-axis), 1.0);
        let f0i = ring(self, a.inner_radius, -h, Some(-axis), 1.0);
        self.quad_strip(f0o, f0i, RING, Flip::No);
        let f1o = ring(self, a.outer_radius, h, Some(axis), 1.0);
        let f1i = ring(self, a.inner_radius, h, Some(axis), 1.0);
        self.quad_strip(f1o, f1i, RING, Flip::Yes);
    }

    /// A ball (UV sphere) of `detail` (see [`ball_detail`]).
    pub fn ball(&mut self, b: &Ball, detail: BallDetail) {
        let BallDetail { lat, lon } = detail;
        let c = Vec3::from_array(b.center);
        let start = self.vertices.len() as u32;
        for i in 0..=lat {
            let th = std::f32::consts::PI * i as f32 / lat as f32;
            for k in 0..=lon {
                let phi = std::f32::consts::TAU * k as f32 / lon as f32;
                let n = Vec3::new(th.sin() * phi.cos(), th.cos(), th.sin() * phi.sin());
                self.push(c + b.radius * n, n, b.color);
            }
        }
        for i in 0..lat as u32 {
            let row = start + i * (lon as u32 + 1);
            self.quad_strip(row, row + lon as u32 + 1, lon, Flip::Yes);
        }
    }
}

/// How finely a ball is tessellated: `lat` bands from pole to pole, `lon` sectors around.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BallDetail {
    /// Bands from pole to pole.
    pub lat: usize,
    /// Sectors around the axis.
    pub lon: usize,
}

impl BallDetail {
    /// The finest: what every ball had before detail followed the size on screen.
    pub const FULL: Self = Self { lat: 6, lon: 10 };
}

/// The detail a ball of `radius_px` pixels on screen needs: the fewest sectors whose polygon
/// stays within a quarter of a pixel of the circle (`r (1 − cos(π/n)) ≤ 0.25`), from 6 up to
/// [`BallDetail::FULL`]'s 10. A bearing's balls are a few pixels across in the default views:
/// 120 triangles each were a third of the opaque triangles, most smaller than a pixel.
pub fn ball_detail(radius_px: f32) -> BallDetail {
    let sectors = if radius_px.is_finite() && radius_px > 0.25 {
        std::f32::consts::PI / (1.0 - 0.25 / radius_px).acos()
    } else {
        0.0
    };
    if sectors <= 6.0 {
        BallDetail { lat: 3, lon: 6 }
    } else if sectors <= 8.0 {
        BallDetail { lat: 4, lon: 8 }
    } else {
        BallDetail::FULL
    }
}

/// How far a tube drawn through fewer rings may stray from the one through every
/// centreline point, px on screen: its axis and its radius together.
pub const TUBE_TOLERANCE_PX: f32 = 0.25;

/// Which centreline points of a tube need a ring of their own on screen: `screen` holds each
/// point's position and the tube's radius there, in pixels (`[x, y, radius]`, from the
/// camera's projection), and `rings` receives the indices, the first and the last point
/// always among them. Between two kept points every point left out lies within
/// [`TUBE_TOLERANCE_PX`] of the straight tube joining them (the distance of its centre from
/// that segment plus that of its radius from the linear one), so the outline stays within a
/// quarter pixel of the tube through every point. A shaft's centreline has six points per
/// beam element (the element's cubic shape); where it is nearly straight on screen most of
/// them are not needed, and each ring left out spares 64 triangles. With a point that does
/// not project (non-finite, behind the eye) every point is kept.
pub fn tube_rings(screen: &[[f32; 3]], rings: &mut Vec<usize>) {
    rings.clear();
    let n = screen.len();
    if n == 0 {
        return;
    }
    if n <= 2 || screen.iter().flatten().any(|v| !v.is_finite()) {
        rings.extend(0..n);
        return;
    }
    // Whether the points strictly between `a` and `c` lie within the tolerance of the
    // straight tube from `a` to `c`.
    let fits = |a: usize, c: usize| {
        let [ax, ay, ar] = screen[a];
        let [cx, cy, cr] = screen[c];
        let (dx, dy) = (cx - ax, cy - ay);
        let len2 = dx * dx + dy * dy;
        screen[a + 1..c].iter().all(|&[x, y, r]| {
            let s = if len2 > 0.0 {
                (((x - ax) * dx + (y - ay) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let off = (x - (ax + s * dx)).hypot(y - (ay + s * dy));
            off + (r - (ar + s * (cr - ar))).abs() <= TUBE_TOLERANCE_PX
        })
    };
    rings.push(0);
    let mut a = 0;
    while a < n - 1 {
        let mut b = a + 1;
        while b + 1 < n && fits(a, b + 1) {
            b += 1;
        }
        rings.push(b);
        a = b;
    }
}

/// Pixel-space triangles being built.
#[derive(Debug, Default)]
pub struct Mesh2 {
    /// Vertices, three per triangle.
    pub vertices: Vec<Vertex2>,
}

impl Mesh2 {
    /// Empties the mesh, keeping its memory.
    pub fn clear(&mut self) {
        self.vertices.clear();
    }

    fn tri(&mut self, a: [f32; 2], b: [f32; 2], c: [f32; 2], color: [f32; 4]) {
        for p in [a, b, c] {
            self.vertices.push(Vertex2 { position: p, color });
        }
    }

    /// A filled axis-aligned rectangle `[x0, y0, x1, y1]`, px.
    pub fn rect(&mut self, r: [f32; 4], color: [f32; 4]) {
        let [x0, y0, x1, y1] = r;
        self.tri([x0, y0], [x1, y0], [x0, y1], color);
        self.tri([x1, y0], [x1, y1], [x0, y1], color);
    }

    /// A rectangle's outline, `w` px wide.
    pub fn frame(&mut self, r: [f32; 4], w: f32, color: [f32; 4]) {
        let [x0, y0, x1, y1] = r;
        self.rect([x0, y0, x1, y0 + w], color);
        self.rect([x0, y1 - w, x1, y1], color);
        self.rect([x0, y0, x0 + w, y1], color);
        self.rect([x1 - w, y0, x1, y1], color);
    }

    /// A line segment `w` px wide, with colours at both ends.
    pub fn line(&mut self, a: [f32; 2], b: [f32; 2], w: f32, ca: [f32; 4], cb: [f32; 4]) {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 1e-6 {
            return;
        }
        let (nx, ny) = (-dy / len * 0.5 * w, dx / len * 0.5 * w);
        let (a0, a1) = ([a[0] + nx, a[1] + ny], [a[0] - nx, a[1] - ny]);
        let (b0, b1) = ([b[0] + nx, b[1] + ny], [b[0] - nx, b[1] - ny]);
        for (p, c) in [(a0, ca), (b0, cb), (a1, ca), (b0, cb), (b1, cb), (a1, ca)] {
            self.vertices.push(Vertex2 {
                position: p,
                color: c,
            });
        }
    }

    /// A dashed vertical line from `y0` to `y1` at `x`.
    pub fn dashed_vline(&mut self, x: f32, y0: f32, y1: f32, w: f32, color: [f32; 4]) {
        let (dash, gap) = (5.0, 4.0);
        let mut y = y0;
        while y < y1 {
            let e = (y + dash).min(y1);
            self.rect([x - 0.5 * w, y, x + 0.5 * w, e], color);
            y = e + gap;
        }
    }

    /// A dashed line segment `w` px wide (dashes of 6 px, gaps of 4 px).
    pub fn dashed_line(&mut self, a: [f32; 2], b: [f32; 2], w: f32, color: [f32; 4]) {
        let (dash, gap) = (6.0, 4.0);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 1e-6 {
            return;
        }
        let (ux, uy) = (dx / len, dy / len);
        let mut t = 0.0;
        while t < len {
            let e = (t + dash).min(len);
            self.line(
                [a[0] + ux * t, a[1] + uy * t],
                [a[0] + ux * e, a[1] + uy * e],
                w,
                color,
                color,
            );
            t = e + gap;
        }
    }

    /// A filled circle (a marker dot) of radius `r` px.
    pub fn dot(&mut self, c: [f32; 2], r: f32, color: [f32; 4]) {
        const N: usize = 12;
        for k in 0..N {
            let a0 = std::f32::consts::TAU * k as f32 / N as f32;
            let a1 = std::f32::consts::TAU * (k + 1) as f32 / N as f32;
            self.tri(
                c,
                [c[0] + r * a0.cos(), c[1] + r * a0.sin()],
                [c[0] + r * a1.cos(), c[1] + r * a1.sin()],
                color,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every triangle's winding normal `(b − a) × (c − a)` points out of the solid: away
    /// from `inside(centroid)`, a point inside the solid near the triangle. Returns the
    /// number of triangles checked.
    fn outward(m: &Mesh3, inside: impl Fn(Vec3) -> Vec3) -> usize {
        let p = |i: u32| Vec3::from_array(m.vertices[i as usize].position);
        let mut n = 0;
        for t in m.indices.chunks_exact(3) {
            let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
            let face = (b - a).cross(c - a);
            if face.length() < 1e-12 {
                continue;
            }
            let g = (a + b + c) / 3.0;
            let out = (g - inside(g)).normalize();
            assert!(
                face.normalize().dot(out) > 0.05,
                "a triangle at {g} faces inwards: {face} against {out}"
            );
            n += 1;
        }
        n
    }

    #[test]
    fn a_ball_has_the_fewest_sectors_within_a_quarter_pixel_of_its_circle() {
        let err = |r: f32, d: BallDetail| r * (1.0 - (std::f32::consts::PI / d.lon as f32).cos());
        let mut last = 0;
        for i in 0..400 {
            let r = 0.05 * i as f32;
            let d = ball_detail(r);
            // Finer with size, never finer than before, and within the bound below the finest.
            assert!(
                d.lon >= last && d.lon <= BallDetail::FULL.lon,
                "{r} px: {d:?}"
            );
            assert!(
                d == BallDetail::FULL || err(r, d) <= 0.25 + 1e-6,
                "{r} px: {d:?}"
            );
            last = d.lon;
        }
        // Beside the limits: 1.5 px needs 6 sectors, 3 px 8, 6 px more.
        assert_eq!(ball_detail(1.5).lon, 6);
        assert_eq!(ball_detail(3.0).lon, 8);
        assert_eq!(ball_detail(6.0), BallDetail::FULL);
        assert_eq!(ball_detail(f32::NAN).lon, 6);
    }

    /// The largest distance, px, of a tube through every point of `screen` from the one
    /// through the points `rings` keeps: each point left out against the straight tube
    /// between the kept points either side of it (axis and radius together).
    fn tube_error(screen: &[[f32; 3]], rings: &[usize]) -> f32 {
        let mut worst = 0.0f32;
        for w in rings.windows(2) {
            let ([ax, ay, ar], [cx, cy, cr]) = (screen[w[0]], screen[w[1]]);
            for &[x, y, r] in &screen[w[0] + 1..w[1]] {
                let (dx, dy) = (cx - ax, cy - ay);
                let s = (((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
                let off = (x - ax - s * dx).hypot(y - ay - s * dy);
                worst = worst.max(off + (r - ar - s * (cr - ar)).abs());
            }
        }
        worst
    }

    #[test]
    fn a_tube_keeps_the_rings_its_outline_needs_on_screen() {
        let mut rings = Vec::new();
        // Straight on screen with a linear taper: the two ends are enough.
        let straight: Vec<[f32; 3]> = (0..67)
            .map(|i| [10.0 * i as f32, 3.0 * i as f32, 8.0 + 0.05 * i as f32])
            .collect();
        tube_rings(&straight, &mut rings);
        assert_eq!(rings, vec![0, 66]);

        // Bent (a bow of 6 px over 660 px): fewer rings, each point left out within the
        // tolerance, the ends kept, the indices increasing.
        let bent: Vec<[f32; 3]> = (0..67)
            .map(|i| {
                let x = 10.0 * i as f32;
                [x, 6.0 * (std::f32::consts::PI * x / 660.0).sin(), 10.0]
            })
            .collect();
        tube_rings(&bent, &mut rings);
        assert_eq!((rings[0], *rings.last().unwrap()), (0, 66));
        assert!(rings.windows(2).all(|w| w[0] < w[1]));
        assert!(rings.len() > 2 && rings.len() < 30, "{rings:?}");
        let err = tube_error(&bent, &rings);
        assert!(err <= TUBE_TOLERANCE_PX + 1e-4, "{err} px");
        // Half as many rings would stray further than the tolerance: the bound is what
        // decides, not a fixed count.
        let halved: Vec<usize> = rings
            .iter()
            .copied()
            .step_by(2)
            .chain(std::iter::once(66))
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        assert!(tube_error(&bent, &halved) > TUBE_TOLERANCE_PX, "{halved:?}");

        // A step in the radius on a straight axis (a shoulder): the points either side of
        // it keep their rings.
        let shoulder: Vec<[f32; 3]> = (0..13)
            .map(|i| [10.0 * i as f32, 0.0, if i < 6 { 8.0 } else { 12.0 }])
            .collect();
        tube_rings(&shoulder, &mut rings);
        assert_eq!(rings, vec![0, 5, 6, 12]);

        // A point that does not project: every point keeps its ring.
        let mut behind = straight.clone();
        behind[30] = [f32::NAN; 3];
        tube_rings(&behind, &mut rings);
        assert_eq!(rings, (0..67).collect::<Vec<_>>());
        tube_rings(&[], &mut rings);
        assert!(rings.is_empty());
    }

    #[test]
    fn solids_are_wound_counter_clockwise_seen_from_outside() {
        // A ball, at each detail.
        let centre = Vec3::new(0.1, -0.2, 0.3);
        for detail in [BallDetail::FULL, ball_detail(1.0), ball_detail(3.0)] {
            let mut m = Mesh3::default();
            m.ball(
                &Ball {
                    center: centre.to_array(),
                    radius: 0.01,
                    color: [1.0; 4],
                },
                detail,
            );
            assert!(
                outward(&m, |_| centre) >= 2 * detail.lon * (detail.lat - 1),
                "{detail:?}"
            );
        }
        // An annulus on a tilted axis: inside, the circle through the middle of its cross
        // section.
        let mut m = Mesh3::default();
        let axis = Vec3::new(1.0, 0.3, -0.2).normalize();
        let (inner, outer) = (0.02, 0.05);
        m.annulus(&Annulus {
            center: centre.to_array(),
            axis: axis.to_array(),
            inner_radius: inner,
            outer_radius: outer,
            thickness: 0.01,
            color: [1.0; 4],
            spin: Some(0.4),
        });
        let core = |g: Vec3| {
            let r = g - centre;
            let radial = (r - axis * r.dot(axis)).normalize();
            centre + radial * 0.5 * (inner + outer)
        };
        assert!(outward(&m, core) >= 4 * RING);
        // A bent shaft of varying radius with its end caps: inside, the nearest point of the
        // centreline a little in from its ends.
        let mut m = Mesh3::default();
        let points: Vec<[f32; 3]> = (0..9)
            .map(|i| {
                let x = i as f32 * 0.1;
                [x, 0.02 * (3.0 * x).sin(), -0.01 * x * x]
            })
            .collect();
        let all: Vec<usize> = (0..9).collect();
        m.tube(
            &Tube {
                points: points.clone(),
                radius: (0..9).map(|i| 0.01 + 0.002 * i as f32).collect(),
                color: [1.0; 4],
                spin: 0.0,
                translucent: false,
            },
            &all,
        );
        let line: Vec<Vec3> = points.iter().map(|p| Vec3::from_array(*p)).collect();
        let axis_point = |g: Vec3| {
            let mut best = (f32::INFINITY, line[0]);
            for (k, w) in line.windows(2).enumerate() {
                let d = w[1] - w[0];
                let lo = if k == 0 { 0.05 } else { 0.0 };
                let hi = if k == line.len() - 2 { 0.95 } else { 1.0 };
                let s = ((g - w[0]).dot(d) / d.length_squared()).clamp(lo, hi);
                let q = w[0] + d * s;
                if (g - q).length() < best.0 {
                    best = ((g - q).length(), q);
                }
            }
            best.1
        };
        assert!(outward(&m, axis_point) >= 8 * 2 * RING + 2 * RING);
    }
}
