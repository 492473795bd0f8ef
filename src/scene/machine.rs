//! The machine in 3D: each shaft as a tube along its deflected centreline (the beam
//! element's cubic Hermite shape between nodes), its disks, the bolted joints' collars
//! coloured by their secant stiffness, and the bearings with their races and balls at the cage
//! angle. World metres; deflections multiplied by the scene's exaggeration.

use std::f64::consts::TAU;

use super::{
    Annulus, Ball, Drawing, Label3d, ROTOR_COLORS, SUBDIVISIONS, Scene, Tube, shade,
    stiffness_color, world,
};
use crate::model::{BearingKind, Segment};

/// The box the undeflected machine fills, world m, grown part by part.
pub(super) struct Bounds {
    /// Lower corner.
    pub lo: [f32; 3],
    /// Upper corner.
    pub hi: [f32; 3],
}

impl Bounds {
    fn new() -> Self {
        Self {
            lo: [f32::INFINITY; 3],
            hi: [f32::NEG_INFINITY; 3],
        }
    }

    /// Takes in a part at `p` of radius `r` (m) about the axis.
    fn grow(&mut self, p: [f32; 3], r: f32) {
        // Along the axis the point itself; across it the part's radius either side.
        for (k, &pk) in p.iter().enumerate() {
            let (a, b) = if k == 0 { (pk, pk) } else { (-r, r) };
            self.lo[k] = self.lo[k].min(a);
            self.hi[k] = self.hi[k].max(b);
        }
    }
}

impl Scene {
    /// Fills the tubes, bodies, balls and labels of `out`; returns the machine's bounds.
    pub(super) fn machine(&self, out: &mut Drawing) -> Bounds {
        out.tubes
            .resize_with(self.model.rotors.len(), Tube::default);
        out.bodies.clear();
        out.balls.clear();
        out.labels.clear();
        let mut bounds = Bounds::new();
        for ri in 0..self.model.rotors.len() {
            self.shaft(ri, out, &mut bounds);
            self.disks(ri, out, &mut bounds);
            self.joints(ri, out, &mut bounds);
        }
        self.bearings(out, &mut bounds);
        bounds
    }

    /// Rotor `ri`'s shaft as a tube, and its name.
    fn shaft(&self, ri: usize, out: &mut Drawing, bounds: &mut Bounds) {
        let r = &self.model.rotors[ri];
        let shape = &self.shapes[ri];
        let (points, radius) = self.centreline(ri, &self.q, 1.0);
        for (p, rad) in points.iter().zip(&radius) {
            bounds.grow(*p, *rad);
        }
        let tube = &mut out.tubes[ri];
        tube.points = points;
        tube.radius = radius;
        tube.color = ROTOR_COLORS[ri % ROTOR_COLORS.len()];
        if shape.translucent {
            tube.color[3] = 0.45;
        }
        tube.translucent = shape.translucent;
        tube.spin = self.angle[ri].rem_euclid(TAU) as f32;
        // The first rotor is named a quarter along (clear of the others), the rest at
        // their middle.
        let at = if ri == 0 {
            r.n_nodes() / 4
        } else {
            r.n_nodes() / 2
        };
        out.labels.push(Label3d {
            text: format!("{} rotor", r.name),
            at: [r.node_z[at] as f32, -(1.4 * shape.radius[at]) as f32, 0.0],
        });
    }

    /// Rotor `ri`'s deflected centreline for the displacements `q` (every DOF, m): points
    /// (world) through the nodes and, between them, the beam element's cubic Hermite shape,
    /// with the display radius times `radius_factor` at each.
    pub(super) fn centreline(
        &self,
        ri: usize,
        q: &[f64],
        radius_factor: f64,
    ) -> (Vec<[f32; 3]>, Vec<f32>) {
        let e = self.exaggeration;
        let r = &self.model.rotors[ri];
        let shape = &self.shapes[ri];
        let dofs = |n: crate::model::GlobalNode| {
            let d = n.dof();
            [q[d], q[d + 1], q[d + 2], q[d + 3]]
        };
        let mut points = Vec::with_capacity(SUBDIVISIONS * r.segments.len() + 1);
        let mut radius = Vec::with_capacity(points.capacity());
        for (s, seg) in r.segments.iter().enumerate() {
            let (a, b) = (
                dofs(self.model.node(ri, s)),
                dofs(self.model.node(ri, s + 1)),
            );
            let (z1, z2) = (r.node_z[s], r.node_z[s + 1]);
            let l = z2 - z1;
            let pieces = match seg {
                Segment::Beam(_) => SUBDIVISIONS,
                Segment::Joint { .. } => 1,
            };
            let first = if s == 0 { 0 } else { 1 };
            for k in first..=pieces {
                let xi = k as f64 / pieces as f64;
                let (x, y) = if matches!(seg, Segment::Beam(_)) {
                    let h1 = 1.0 - 3.0 * xi * xi + 2.0 * xi * xi * xi;
                    let h2 = l * (xi - 2.0 * xi * xi + xi * xi * xi);
                    let h3 = 3.0 * xi * xi - 2.0 * xi * xi * xi;
                    let h4 = l * (-xi * xi + xi * xi * xi);
                    (
                        h1 * a[0] + h2 * a[3] + h3 * b[0] + h4 * b[3],
                        h1 * a[1] - h2 * a[2] + h3 * b[1] - h4 * b[2],
                    )
                } else {
                    (a[0] + xi * (b[0] - a[0]), a[1] + xi * (b[1] - a[1]))
                };
                let rad = shape.radius[s] + xi * (shape.radius[s + 1] - shape.radius[s]);
                points.push(world(z1 + xi * l, x, y, e));
                radius.push((radius_factor * rad) as f32);
            }
        }
        (points, radius)
    }

    /// Rotor `ri`'s disks, turning with it, and their names.
    fn disks(&self, ri: usize, out: &mut Drawing, bounds: &mut Bounds) {
        let r = &self.model.rotors[ri];
        let shape = &self.shapes[ri];
        // Disks.
        for (di, d) in r.disks.iter().enumerate() {
            let n = self.model.node(ri, d.node);
            let (c, axis) = self.node_pose(n);
            let ro = self.disk_radius[ri][di];
            bounds.grow(c, ro as f32);
            out.bodies.push(Annulus {
                center: c,
                axis,
                inner_radius: shape.radius[d.node] as f32,
                outer_radius: ro as f32,
                thickness: (0.018 * self.length) as f32,
                color: shade(ROTOR_COLORS[ri % ROTOR_COLORS.len()], 0.55),
                spin: Some(self.angle[ri].rem_euclid(TAU) as f32),
            });
            // Disks at the same place (either side of a joint) share one label.
            let same = r.disks[..di]
                .iter()
                .any(|o| (r.node_z[o.node] - r.node_z[d.node]).abs() < 1e-9);
            if let Some(l) = out
                .labels
                .iter_mut()
                .rev()
                .find(|l| same && (l.at[0] - c[0]).abs() < 1e-6)
            {
                l.text = format!("{}, {}", l.text, d.name);
            } else {
                out.labels.push(Label3d {
                    text: d.name.clone(),
                    at: [c[0], c[1] + ro as f32 * 1.1, c[2]],
                });
            }
        }
    }

    /// Rotor `ri`'s bolted joints: a collar coloured by the secant stiffness, standing out
    /// of any disk mounted at the joint.
    fn joints(&self, ri: usize, out: &mut Drawing, bounds: &mut Bounds) {
        let r = &self.model.rotors[ri];
        let shape = &self.shapes[ri];
        // Bolted joints: a collar coloured by the secant stiffness, standing out of any
        // disk mounted at the joint.
        for (jn, j) in r.joints() {
            let color = stiffness_color(self.joint_k, j.k_theta1, j.k_theta2);
            let rad = shape.radius[jn].max(shape.radius[jn + 1]);
            let mut outer = 1.6 * rad;
            for (di, d) in r.disks.iter().enumerate() {
                if d.node == jn || d.node == jn + 1 {
                    outer = outer.max(1.15 * self.disk_radius[ri][di]);
                }
            }
            let (c1, axis) = self.node_pose(self.model.node(ri, jn));
            let (c2, _) = self.node_pose(self.model.node(ri, jn + 1));
            let c = [
                0.5 * (c1[0] + c2[0]),
                0.5 * (c1[1] + c2[1]),
                0.5 * (c1[2] + c2[2]),
            ];
            out.bodies.push(Annulus {
                center: c,
                axis,
                inner_radius: rad as f32,
                outer_radius: outer as f32,
                thickness: (0.007 * self.length) as f32,
                color,
                spin: None,
            });
            bounds.grow(c, outer as f32);
            out.labels.push(Label3d {
                text: "bolted joint".into(),
                at: [c[0], c[1] - (1.1 * outer) as f32, c[2]],
            });
        }
    }

    /// A support under a bearing: a housing around the outer race (whose outer radius is
    /// `race_r`, m) at `co`, moving with the support, on a post towards the ground. Returns
    /// how far below the axis the label goes, m.
    fn housing(
        &self,
        co: [f32; 3],
        race_r: f64,
        shaft_r: f64,
        out: &mut Drawing,
        bounds: &mut Bounds,
    ) -> f64 {
        let color = [0.36, 0.40, 0.46, 1.0];
        let outer = race_r + 0.6 * shaft_r;
        let t = (0.035 * self.length) as f32;
        out.bodies.push(Annulus {
            center: co,
            axis: [1.0, 0.0, 0.0],
            inner_radius: race_r as f32,
            outer_radius: outer as f32,
            thickness: t,
            color,
            spin: None,
        });
        let post = 1.2 * outer;
        let center = [co[0], co[1] - (outer + 0.5 * post) as f32, co[2]];
        out.bodies.push(Annulus {
            center,
            axis: [0.0, 1.0, 0.0],
            inner_radius: 0.0,
            outer_radius: 0.5 * t,
            thickness: post as f32,
            color,
            spin: None,
        });
        bounds.grow(co, (outer + post) as f32);
        outer + post + 0.3 * shaft_r
    }

    /// Bearings: the outer race (fixed, on the outer rotor or on a support, drawn as a
    /// housing), balls at the cage angle.
    fn bearings(&self, out: &mut Drawing, bounds: &mut Bounds) {
        let e = self.exaggeration;
        for b in &self.model.bearings {
            let inner_r = self.shapes[b.inner.rotor].radius[b.inner.node];
            let (ci, _) = self.node_pose(b.inner);
            let (clearance, n_balls, cage) = match &b.kind {
                BearingKind::Hertz(h) => {
                    let th_i = self.angle[b.inner.rotor];
                    let th_o = b.outer.map(|o| self.angle[o.rotor]).unwrap_or(0.0);
                    (h.clearance, h.n_balls, h.cage_speed(th_i, th_o))
                }
                BearingKind::Linear { .. } => (0.0, 0, 0.0),
            };
            let z = self.model.rotors[b.inner.rotor].node_z[b.inner.node];
            let (co, outer_r) = match (b.outer, b.support) {
                (Some(o), _) => (self.node_pose(o).0, self.shapes[o.rotor].radius[o.node]),
                (None, Some(s)) => {
                    let d = self.model.support_dof(s);
                    (world(z, self.q[d], self.q[d + 1], e), inner_r * 1.35)
                }
                (None, None) => (world(z, 0.0, 0.0, e), inner_r * 1.35),
            };
            let gap = (clearance * e).min(0.3 * inner_r);
            let ball_r = 0.5 * (outer_r - inner_r).max(0.2 * inner_r);
            let race_in = inner_r + 2.0 * ball_r + gap;
            let t = (0.02 * self.length) as f32;
            out.bodies.push(Annulus {
                center: co,
                axis: [1.0, 0.0, 0.0],
                inner_radius: race_in as f32,
                outer_radius: (race_in + 0.35 * inner_r) as f32,
                thickness: t,
                color: [0.55, 0.55, 0.58, 1.0],
                spin: None,
            });
            bounds.grow(co, (race_in + 0.35 * inner_r) as f32);
            for k in 0..n_balls {
                let a = cage + TAU * k as f64 / n_balls as f64;
                let rr = inner_r + ball_r;
                // Ball centres on the inner race's circle, in the model's x–y plane.
                let (x, y) = (rr * a.cos(), rr * a.sin());
                out.balls.push(Ball {
                    center: [ci[0], ci[1] + y as f32, ci[2] - x as f32],
                    radius: (0.8 * ball_r) as f32,
                    color: [0.80, 0.80, 0.84, 1.0],
                });
            }
            let mut below = race_in + 0.6 * inner_r;
            let name = match (b.outer, b.support) {
                (Some(_), _) => format!("{} (intershaft)", b.name),
                (None, Some(s)) => {
                    below = self.housing(co, race_in + 0.35 * inner_r, inner_r, out, bounds);
                    format!("{} on {}", b.name, self.model.supports[s].name)
                }
                (None, None) => b.name.clone(),
            };
            out.labels.push(Label3d {
                text: name,
                at: [co[0], co[1] - below as f32, co[2]],
            });
        }
    }
}
