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
    /// Damping ratio at each speed.
    #[serde(skip)]
    pub damping_ratio: Vec<f64>,
}

/// What an excitation line is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// `order` × the speed of rotor `rotor` (1: its unbalance, 2: misalignment, a crack).
    Order {
        /// 1, 2.
        order: u32,
        /// Rotor index.
        rotor: usize,
    },
    /// The ball-pass (varying-compliance) frequency of Hertz bearing `bearing`.
    BallPass {
        /// Bearing index.
        bearing: usize,
    },
}

impl Source {
    /// Whether this is the synchronous (1×) line of a rotor: what its unbalance excites.
    pub fn is_synchronous(&self) -> bool {
        matches!(self, Source::Order { order: 1, .. })
    }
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
    /// What the line is.
    #[serde(skip)]
    pub source: Source,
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
    /// What the excitation is.
    #[serde(skip)]
    pub source: Source,
    /// Whether the unbalance of the line's spool excites the mode: a synchronous (1×) line
    /// meeting a mode that does not whirl backward. A backward mode at a 1× crossing is a
    /// critical speed on paper only (isotropic bearings: unbalance cannot excite it).
    pub excited: bool,
    /// The mode's damping ratio there.
    pub damping_ratio: f64,
    /// The crossing's band, rpm: the half-power band `rpm·(1 ∓ ζ)` of the linear model, or
    /// ±[`DEFAULT_BAND`] where ζ is not positive.
    pub band_rpm: (f64, f64),
}

/// Half width of a crossing's band, as a share of its speed, where the mode's damping gives
/// none (ζ ≤ 0).
pub const DEFAULT_BAND: f64 = 0.03;

/// The half-power band of a resonance at `rpm` with damping ratio `zeta`, rpm.
pub fn crossing_band(rpm: f64, zeta: f64) -> (f64, f64) {
    let h = if zeta > 0.0 && zeta.is_finite() {
        zeta.min(DEFAULT_BAND)
    } else {
        DEFAULT_BAND
    };
    (rpm * (1.0 - h), rpm * (1.0 + h))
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
    for (ri, r) in model.rotors.iter().enumerate() {
        for k in [1u32, 2] {
            out.push(Excitation {
                label: format!("{k}x {}", r.name),
                hz_per_rev_s: k as f64 * r.speed_ratio.abs(),
                source: Source::Order {
                    order: k,
                    rotor: ri,
                },
            });
        }
    }
    for (bi, b) in model.bearings.iter().enumerate() {
        if let BearingKind::Hertz(h) = &b.kind {
            let (wi, wo) = model.race_speeds(b, 1.0);
            out.push(Excitation {
                label: format!("BPF {}", b.name),
                hz_per_rev_s: h.ball_pass(wi, wo),
                source: Source::BallPass { bearing: bi },
            });
        }
    }
    out
}

/// Speeds of the Campbell diagram drawn beside an export or in the viewer: 0 to a quarter
/// above the highest speed of the run (at least 1000 rpm), in this many steps.
pub const PICTURE_SPEEDS: usize = 60;

/// The Campbell diagram (8 tracked modes) the picture shows for a run up to `max_rpm`
/// (reference speed, rpm).
pub fn campbell_up_to(model: &Model, max_rpm: f64) -> Result<Campbell, ModesError> {
    let top = (1.25 * max_rpm.abs()).max(1000.0);
    let rpm: Vec<f64> = (0..=PICTURE_SPEEDS)
        .map(|i| top * i as f64 / PICTURE_SPEEDS as f64)
        .collect();
    let sys = System::assemble(model, crate::solver::assembly::AssemblyOptions::LINEAR)
        .map_err(|e| ModesError::Assembly(e.to_string()))?;
    campbell(model, &sys, &rpm, 8)
}

/// The mode of each crossing of `c` that a spool's unbalance excites, at the crossing's
/// speed (the linear model's mode nearest its frequency with its whirl); `None` for the
/// others. In the order of `c.crossings`.
pub fn crossing_modes(model: &Model, c: &Campbell) -> Result<Vec<Option<Mode>>, ModesError> {
    let sys = System::assemble(model, crate::solver::assembly::AssemblyOptions::LINEAR)
        .map_err(|e| ModesError::Assembly(e.to_string()))?;
    c.crossings
        .iter()
        .map(|x| {
            if !x.excited {
                return Ok(None);
            }
            let ms = modes(
                model,
                &sys,
                &model.rotor_speeds(rpm_to_rad_s(x.rpm)),
                Some(x.branch + 6),
            )?;
            Ok(ms
                .into_iter()
                .filter(|m| m.whirl == x.whirl)
                .min_by(|a, b| {
                    (a.freq_hz - x.freq_hz)
                        .abs()
                        .total_cmp(&(b.freq_hz - x.freq_hz).abs())
                }))
        })
        .collect()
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
                    damping_ratio: vec![m.damping_ratio],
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
            b.damping_ratio.push(m.damping_ratio);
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
                    let zeta =
                        b.damping_ratio[k - 1] + s * (b.damping_ratio[k] - b.damping_ratio[k - 1]);
                    crossings.push(Crossing {
                        rpm: r,
                        freq_hz: e.hz_per_rev_s * r / 60.0,
                        branch: b.index,
                        whirl: b.whirl[i],
                        source: e.source,
                        excited: e.source.is_synchronous() && b.whirl[i] != Whirl::Backward,
                        damping_ratio: zeta,
                        band_rpm: crossing_band(r, zeta),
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
