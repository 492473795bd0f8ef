//! The orbit panels: each traced node's trail over the last revolutions of its own rotor
//! (µm), its once-per-revolution (Keyphasor) markers, and axes that grow at once and shrink
//! only when far too big.

use std::f64::consts::TAU;

use super::{
    Drawing, MAX_TRAIL_POINTS, MAX_TRAIL_SECONDS, OrbitPanel, ROTOR_COLORS, Scene, nice_ceil,
};

impl Scene {
    /// Fills the orbit panels of `out` from the trace history.
    pub(super) fn orbits(&mut self, out: &mut Drawing) {
        let n_rows = self.times.len();
        out.orbits
            .resize_with(self.opts.orbit_nodes.len(), OrbitPanel::default);
        for k in 0..self.opts.orbit_nodes.len() {
            let node = self.opts.orbit_nodes[k];
            let panel = &mut out.orbits[k];
            panel.points.clear();
            panel.markers.clear();
            let rotor = node.rotor;
            let w = self.speed[rotor].abs();
            let dur = if w > 1e-3 {
                (self.opts.trail_revolutions * TAU / w).min(MAX_TRAIL_SECONDS)
            } else {
                MAX_TRAIL_SECONDS
            };
            let rows = ((dur / self.dt).ceil() as usize).min(n_rows);
            let start = n_rows - rows;
            let step = rows.div_ceil(MAX_TRAIL_POINTS).max(1);
            let angle_c = self.trace_dofs.len() + rotor;
            let mut peak: f64 = 0.0;
            let mut prev_rev = None;
            for i in start..n_rows {
                let (x, y) = (self.row(i, 2 * k) * 1e6, self.row(i, 2 * k + 1) * 1e6);
                peak = peak.max((x * x + y * y).sqrt());
                if (i - start).is_multiple_of(step) || i + 1 == n_rows {
                    panel.points.push([x as f32, y as f32]);
                }
                let rev = (self.row(i, angle_c) / TAU).floor();
                if prev_rev.is_some_and(|p| p != rev) {
                    panel.markers.push([x as f32, y as f32]);
                }
                prev_rev = Some(rev);
            }
            // Axes: a nice half range that grows at once and shrinks only when far too big.
            let want = nice_ceil((peak * 1.1).max(1e-3));
            let cur = self.orbit_range[k];
            if cur <= 0.0 || want > cur || want < 0.45 * cur {
                self.orbit_range[k] = want;
            }
            panel.half_range = self.orbit_range[k] as f32;
            panel.peak = peak as f32;
            panel.color = ROTOR_COLORS[rotor % ROTOR_COLORS.len()];
            let mut names: Vec<&str> = self.model.rotors[rotor]
                .disks
                .iter()
                .filter(|d| d.node == node.node)
                .map(|d| d.name.as_str())
                .collect();
            if self.model.rotors[rotor]
                .joints()
                .any(|(n, _)| n == node.node || n + 1 == node.node)
            {
                names.push("joint");
            }
            panel.title = if names.is_empty() {
                self.model.node_label(node)
            } else {
                format!("{} ({})", names.join(", "), self.model.node_label(node))
            };
        }
    }
}
