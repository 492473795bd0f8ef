//! The overlay's text: scenario and time, each rotor's speed and their ratio, the first
//! orbit's amplitude, the joint's secant stiffness and stage, the exaggeration, and the
//! caller's lines; with the number formats the picture uses.

use std::f64::consts::TAU;

use super::{Drawing, Scene};

impl Scene {
    /// Fills the overlay lines of `out`, `info` last.
    pub(super) fn overlay(&self, out: &mut Drawing, info: &[String]) {
        let e = self.exaggeration;
        out.overlay.clear();
        out.overlay
            .push(format!("{}   t = {:.3} s", self.model.name, self.time));
        let rpm: Vec<String> = self
            .model
            .rotors
            .iter()
            .zip(&self.speed)
            .map(|(r, w)| format!("ω{} = {:.0} rpm", r.name, w * 60.0 / TAU))
            .collect();
        out.overlay.push(rpm.join("   "));
        if self.model.rotors.len() == 2 && self.speed[1] != 0.0 {
            out.overlay.push(format!(
                "ω{}/ω{} = {:.3}",
                self.model.rotors[0].name,
                self.model.rotors[1].name,
                self.model.rotors[0].speed_ratio / self.model.rotors[1].speed_ratio
            ));
        }
        if let Some((p, o)) = out.orbits.first().zip(self.opts.orbit_nodes.first()) {
            out.overlay.push(format!(
                "orbit radius at {}: {:.2} µm (largest over the trail)",
                self.model.node_label(*o),
                p.peak
            ));
        }
        if let Some((_, _, j)) = self.model.first_joint() {
            out.overlay.push(format!(
                "joint k = {:.3e} N·m/rad ({})",
                self.joint_k,
                if self.joint_k < j.k_theta1 * (1.0 - 1e-9) {
                    "2nd stage"
                } else {
                    "1st stage"
                }
            ));
        }
        out.overlay.push(format!("deflection ×{}", format_count(e)));
        out.overlay.extend(info.iter().cloned());
    }
}

/// `LP` → `L`, `HP` → `H`; other names stay.
pub(super) fn short(name: &str) -> String {
    match name {
        "LP" => "L".into(),
        "HP" => "H".into(),
        n => n.to_string(),
    }
}

/// A length in m as µm or mm text.
pub fn format_length(m: f64) -> String {
    if m < 1e-3 {
        format!("{} µm", format_count(m * 1e6))
    } else {
        format!("{} mm", format_count(m * 1e3))
    }
}

/// A positive number without trailing zeros (`20000`, `0.5`).
pub fn format_count(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x >= 1.0 {
        format!("{x:.0}")
    } else {
        let s = format!("{x:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}
