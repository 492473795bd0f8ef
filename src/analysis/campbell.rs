//! Campbell diagrams and critical speeds: natural frequencies against the reference speed,
//! with each rotor's gyroscopic term at its own speed, modes tracked from one speed to the next
//! by the modal assurance criterion of their shapes weighted by frequency continuity (not by
//! sorting), forward and backward
//! whirl marked, and the crossings with excitation lines: 1× and 2× of each rotor, and the
//! ball-pass (varying-compliance) frequency of every Hertz bearing.

use std::sync::atomic::{AtomicBool, Ordering};

use num_complex::Complex64;
use serde::Serialize;

use super::modes::{Mode, ModesError, Whirl, modes};
use crate::model::{BearingKind, Model};
use crate::rpm_to_rad_s;
use crate::solver::assembly::System;

/// One tracked mode across speeds.
#[derive(Debug, Clone, Serialize)]
pub struct Branch {
    /// Index, by frequency at the first speed.
    pub index: usize,
    /// Frequency at each speed, Hz.
    pub freq_hz: Vec<f64>,
    /// Whirl at each speed.
    pub whirl: Vec<Whirl>,
    /// Rotor with the largest share at each speed.
    pub dominant_rotor: Vec<usize>,
    /// Whether the supports hold more of the energy than any rotor, at each speed.
    #[serde(skip)]
    pub on_supports: Vec<bool>,
}

/// An excitation line: frequency (Hz) = `hz_per_rev_s` × reference speed (rev/s), i.e.
/// `hz_per_rev_s × rpm / 60`.
#[derive(Debug, Clone, Serialize)]
pub struct Excitation {
    /// Label, e.g. `1x LP`, `BPF bearing 4`.
    pub label: String,
    /// Hz of excitation per rev/s of reference speed (the line's order); `slope` in JSON.
    #[serde(rename = "slope")]
    pub hz_per_rev_s: f64,
}

/// Below this frequency (Hz) a crossing is a rigid-body mode at rest, not a critical speed.
pub const RIGID_BODY_HZ: f64 = 0.01;

/// A crossing of a branch with an excitation line: a critical speed.
#[derive(Debug, Clone, Serialize)]
pub struct Crossing {
    /// Reference speed, rpm.
    pub rpm: f64,
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Branch index.
    pub branch: usize,
    /// Whirl of the branch there.
    pub whirl: Whirl,
    /// Rotor the mode lives on, or `supports` where they hold most of its energy.
    pub rotor: String,
    /// Excitation label.
    pub excitation: String,
}

/// A Campbell diagram.
#[derive(Debug, Clone, Serialize)]
pub struct Campbell {
    /// Reference speeds, rpm.
    pub rpm: Vec<f64>,
    /// Tracked branches.
    pub branches: Vec<Branch>,
    /// Excitation lines.
    pub excitations: Vec<Excitation>,
    /// Crossings, by speed.
    pub crossings: Vec<Crossing>,
}

fn mac(a: &[Complex64], b: &[Complex64]) -> f64 {
    let ab: Complex64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
    let aa: f64 = a.iter().map(|x| x.norm_sqr()).sum();
    let bb: f64 = b.iter().map(|x| x.norm_sqr()).sum();
    if aa == 0.0 || bb == 0.0 {
        0.0
    } else {
        ab.norm_sqr() / (aa * bb)
    }
}

/// The excitation lines of a model: 1× and 2× of each rotor and each Hertz bearing's ball pass.
pub fn excitations(model: &Model) -> Vec<Excitation> {
    let mut out = Vec::new();
    for r in &model.rotors {
        for k in [1.0, 2.0] {
            out.push(Excitation {
                label: format!("{k}x {}", r.name),
                hz_per_rev_s: k * r.speed_ratio.abs(),
            });
        }
    }
    for b in &model.bearings {
        if let BearingKind::Hertz(h) = &b.kind {
            let (wi, wo) = model.race_speeds(b, 1.0);
            out.push(Excitation {
                label: format!("BPF {}", b.name),
                hz_per_rev_s: h.ball_pass(wi, wo),
            });
        }
    }
    out
}

/// Computes the diagram at `rpm` (ascending), tracking `count` modes.
pub fn campbell(
    model: &Model,
    system: &System,
    rpm: &[f64],
    count: usize,
) -> Result<Campbell, ModesError> {
    campbell_until(model, system, rpm, count, &AtomicBool::new(false))
}

/// [`campbell`], stopping at the first speed after `cancel` is set: the diagram then covers
/// the speeds done (its `rpm` is shorter than asked for).
pub fn campbell_until(
    model: &Model,
    system: &System,
    rpm: &[f64],
    count: usize,
    cancel: &AtomicBool,
) -> Result<Campbell, ModesError> {
    let mut rpm = rpm;
    // A few spare modes so that a branch leaving the band does not steal another's place.
    let extra = count + 4;
    let mut branches: Vec<Branch> = Vec::new();
    let mut last: Vec<Mode> = Vec::new();
    for (k, &r) in rpm.iter().enumerate() {
        if cancel.load(Ordering::Relaxed) {
            rpm = &rpm[..k];
            break;
        }
        let ms = modes(
            model,
            system,
            &model.rotor_speeds(rpm_to_rad_s(r)),
            Some(extra),
        )?;
        if k == 0 {
            for (i, m) in ms.iter().take(count).enumerate() {
                branches.push(Branch {
                    index: i + 1,
                    freq_hz: vec![m.freq_hz],
                    whirl: vec![m.whirl],
                    dominant_rotor: vec![m.dominant_rotor],
                    on_supports: vec![m.on_supports()],
                });
            }
            last = ms.into_iter().take(count).collect();
            continue;
        }
        // Greedy assignment, best pairs first, by the shapes' MAC weighted by frequency
        // continuity: a degenerate pair's shapes can turn freely within their plane from one
        // speed to the next, and the MAC alone could then prefer a distant mode.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (bi, prev) in last.iter().enumerate() {
            for (mi, m) in ms.iter().enumerate() {
                let df = (m.freq_hz - prev.freq_hz) / (0.02 * prev.freq_hz + 0.2);
                pairs.push((mac(&prev.shape, &m.shape) / (1.0 + df * df), bi, mi));
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut taken_b = vec![false; last.len()];
        let mut taken_m = vec![false; ms.len()];
        let mut assign = vec![usize::MAX; last.len()];
        for (_, bi, mi) in pairs {
            if !taken_b[bi] && !taken_m[mi] {
                taken_b[bi] = true;
                taken_m[mi] = true;
                assign[bi] = mi;
            }
        }
        let mut next = last.clone();
        for (bi, &mi) in assign.iter().enumerate() {
            let m = &ms[mi.min(ms.len() - 1)];
            let b = &mut branches[bi];
            b.freq_hz.push(m.freq_hz);
            b.whirl.push(m.whirl);
            b.dominant_rotor.push(m.dominant_rotor);
            b.on_supports.push(m.on_supports());
            next[bi] = m.clone();
        }
        last = next;
    }
    let ex = excitations(model);
    let mut crossings = Vec::new();
    for b in &branches {
        for e in &ex {
            for k in 1..rpm.len() {
                let g = |i: usize| b.freq_hz[i] - e.hz_per_rev_s * rpm[i] / 60.0;
                let (g0, g1) = (g(k - 1), g(k));
                if g0 == 0.0 || g0.signum() != g1.signum() {
                    let s = if g1 != g0 { g0 / (g0 - g1) } else { 0.0 };
                    let r = rpm[k - 1] + s * (rpm[k] - rpm[k - 1]);
                    let i = if s < 0.5 { k - 1 } else { k };
                    // A rigid-body mode (a free rotor's, at 0 Hz) meets every line at rest:
                    // that is no critical speed.
                    if e.hz_per_rev_s * r / 60.0 < RIGID_BODY_HZ {
                        continue;
                    }
                    crossings.push(Crossing {
                        rpm: r,
                        freq_hz: e.hz_per_rev_s * r / 60.0,
                        branch: b.index,
                        whirl: b.whirl[i],
                        rotor: if b.on_supports[i] {
                            "supports".to_string()
                        } else {
                            model.rotors[b.dominant_rotor[i]].name.clone()
                        },
                        excitation: e.label.clone(),
                    });
                }
            }
        }
    }
    crossings.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    Ok(Campbell {
        rpm: rpm.to_vec(),
        branches,
        excitations: ex,
        crossings,
    })
}
