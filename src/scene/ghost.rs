//! The mode-shape ghost: a mode's shape drawn as translucent shells around the shafts,
//! turning at the mode's natural frequency, with the largest rotor-node translation drawn at
//! the size the automatic exaggeration gives the real deflection. It shows the mode being
//! crossed (while the banner says so) or a mode chosen ([`Scene::set_ghost`]).

use std::f64::consts::TAU;

use num_complex::Complex64;

use super::{Drawing, ModeGhost, Scene, TARGET_DEFLECTION, Tube};

/// Ghost radius as a multiple of the shaft's: a shell around it.
const GHOST_RADIUS: f64 = 1.35;

/// The ghost of `m`, mode number `number` of `model`: "mode 2, forward on HP, 30.3 Hz".
pub fn mode_ghost(
    model: &crate::model::Model,
    m: &crate::analysis::modes::Mode,
    number: usize,
) -> ModeGhost {
    let on = if m.on_supports() {
        "supports".to_string()
    } else {
        model.rotors[m.dominant_rotor].name.clone()
    };
    ModeGhost {
        title: format!(
            "mode {number}, {} on {on}, {:.1} Hz",
            m.whirl.word(),
            m.freq_hz
        ),
        freq_hz: m.freq_hz,
        shape: m.shape.clone(),
    }
}

impl Scene {
    /// Shows mode `ghost` (or none) as the ghost, instead of the mode being crossed.
    pub fn set_ghost(&mut self, ghost: Option<ModeGhost>) {
        self.ghost = ghost;
    }

    /// The ghost of each crossing of the Campbell diagram given (same order as its
    /// crossings; `None` where there is none): shown while that crossing's banner is.
    pub fn set_crossing_ghosts(&mut self, ghosts: Vec<Option<ModeGhost>>) {
        self.crossing_ghosts = ghosts;
    }

    /// The mode chosen as the ghost, if any.
    pub fn ghost(&self) -> Option<&ModeGhost> {
        self.ghost.as_ref()
    }

    /// The ghost drawn now: the chosen one, else the mode being crossed.
    fn current_ghost(&self) -> Option<&ModeGhost> {
        self.ghost.as_ref().or_else(|| {
            let i = self.watch_inside()?;
            self.crossing_ghosts.get(i)?.as_ref()
        })
    }

    /// The ghost's displacement of global DOF `d` at the scene's time, m of the model:
    /// `Re(φ_d e^{iωt})` scaled so that a unit translation is drawn as the target deflection.
    pub fn ghost_displacement(&self, g: &ModeGhost, d: usize) -> f64 {
        let scale = TARGET_DEFLECTION * self.length / self.exaggeration.max(1e-30);
        let phase = Complex64::from_polar(1.0, TAU * g.freq_hz * self.time);
        scale * (g.shape[d] * phase).re
    }

    /// Fills `out.ghosts` (and names the ghost in `info`-style overlay text, returned).
    pub(super) fn ghosts(&self, out: &mut Drawing) -> Option<String> {
        let Some(g) = self.current_ghost() else {
            out.ghosts.clear();
            return None;
        };
        if g.shape.len() != self.q.len() {
            out.ghosts.clear();
            return None;
        }
        let q: Vec<f64> = (0..self.q.len())
            .map(|d| self.ghost_displacement(g, d))
            .collect();
        out.ghosts
            .resize_with(self.model.rotors.len(), Tube::default);
        for (ri, t) in out.ghosts.iter_mut().enumerate() {
            let (points, radius) = self.centreline(ri, &q, GHOST_RADIUS);
            t.points = points;
            t.radius = radius;
            t.color = [0.92, 0.93, 0.97, 0.28];
            t.translucent = true;
            t.spin = 0.0;
        }
        Some(format!("ghost: {} (the shape that resonates)", g.title))
    }
}
