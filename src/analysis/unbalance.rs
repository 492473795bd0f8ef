//! The steady synchronous unbalance response of the linear model, solved in the frequency
//! domain speed by speed: the Bode and polar plots, deflected shapes, and per resonance its
//! amplification factor and the separation margin the API rule asks for.
//!
//! The linear model is the one of the modes and the Campbell diagram: Hertz bearings at their
//! tangent stiffness at `linearize_at`, the bolted joint at its first-stage stiffness kθ1, the
//! intershaft bearing linear, gravity left out (it adds a static sag, not a synchronous
//! response). Each spool's unbalances turn at that spool's speed, so each spool's response is
//! solved at its own frequency ω_s and the motion is their sum (superposition):
//! `(K − ω_s² M + i ω_s (C + G(Ω))) X_s = F_s`, with `q(t) = Σ_s Re(X_s e^{iω_s t})` and the
//! unbalance force of a disk of mass m and eccentricity e at angle φ
//! `F_x = m e ω_s² e^{iφ}`, `F_y = −i m e ω_s² e^{iφ}` (turning with the rotor).

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use super::sweep::find_peaks;
use crate::model::{DOF_PER_NODE, GlobalNode, Model};
use crate::solver::assembly::{AssemblyError, AssemblyOptions, System};

/// Why the response could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum UnbalanceError {
    /// The linear model did not assemble.
    #[error("the linear model: {0}")]
    Assembly(#[from] AssemblyError),
    /// The dynamic stiffness is singular at a speed (an undamped resonance hit exactly).
    #[error(
        "the dynamic stiffness is singular at {rpm} rpm for the unbalance of {spool} (an \
         undamped resonance hit exactly); move the speed grid or add damping"
    )]
    Singular {
        /// Reference speed, rpm.
        rpm: f64,
        /// Spool.
        spool: String,
    },
    /// No disk has an eccentricity.
    #[error("no disk has an eccentricity: there is no unbalance to respond to")]
    NoUnbalance,
}

/// The response of one node to one spool's unbalance at one speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NodeResponse {
    /// Complex amplitude of x, m: `x(t) = Re(X e^{iωt})`.
    #[serde(skip)]
    pub x: Complex<f64>,
    /// Complex amplitude of y, m.
    #[serde(skip)]
    pub y: Complex<f64>,
    /// |X|, m.
    pub x_amplitude_m: f64,
    /// arg X, degrees (the response lags the unbalance by −phase).
    pub x_phase_deg: f64,
    /// |Y|, m.
    pub y_amplitude_m: f64,
    /// arg Y, degrees.
    pub y_phase_deg: f64,
    /// Radius of the forward-whirling circle `|X + iY|/2`, m.
    pub forward_m: f64,
    /// Radius of the backward-whirling circle `|X̄ + iȲ|/2`, m.
    pub backward_m: f64,
    /// Major semi-axis of the orbit ellipse (forward + backward), m.
    pub major_m: f64,
    /// Minor semi-axis, m.
    pub minor_m: f64,
}

impl NodeResponse {
    /// From the complex amplitudes.
    pub fn new(x: Complex<f64>, y: Complex<f64>) -> Self {
        let i = Complex::new(0.0, 1.0);
        let forward = (x + i * y).norm() / 2.0;
        let backward = (x.conj() + i * y.conj()).norm() / 2.0;
        Self {
            x,
            y,
            x_amplitude_m: x.norm(),
            x_phase_deg: x.arg().to_degrees(),
            y_amplitude_m: y.norm(),
            y_phase_deg: y.arg().to_degrees(),
            forward_m: forward,
            backward_m: backward,
            major_m: forward + backward,
            minor_m: (forward - backward).abs(),
        }
    }
}

/// The response at one reference speed.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedResponse {
    /// Reference (HP) speed, rpm.
    pub rpm: f64,
    /// Per spool (in rotor order, those with unbalance), per node of the request.
    pub spools: Vec<Vec<NodeResponse>>,
    /// Per node: the largest |x| the spools' responses can reach together, Σ_s |X_s|, m
    /// (reached where their phases align; at incommensurate frequencies, approached).
    pub sum_x_m: Vec<f64>,
    /// Per node: Σ_s of the major semi-axes, m (the same bound for the orbit's radius).
    pub sum_major_m: Vec<f64>,
}

/// The whole response over the speeds.
#[derive(Debug, Clone, Serialize)]
pub struct Response {
    /// Spools whose unbalance is solved, by rotor name.
    pub spools: Vec<String>,
    /// Their rotor indices.
    #[serde(skip)]
    pub spool_rotors: Vec<usize>,
    /// Where the response is read: nodes as `ROTOR:NODE`, then each support by its name.
    pub nodes: Vec<String>,
    /// The nodes (not the supports).
    #[serde(skip)]
    pub node_ids: Vec<GlobalNode>,
    /// Per speed.
    pub speeds: Vec<SpeedResponse>,
    /// The full DOF response per speed and spool (for deflected shapes), kept only for the
    /// speeds asked for.
    #[serde(skip)]
    pub shapes: Vec<(f64, Vec<DVector<Complex<f64>>>)>,
}

/// The unbalance force vector of rotor `ri`'s disks at that rotor's speed `w` (rad/s).
fn force(model: &Model, ri: usize, w: f64, n: usize) -> DVector<Complex<f64>> {
    let i = Complex::new(0.0, 1.0);
    let r = &model.rotors[ri];
    let mut f = DVector::from_element(n, Complex::new(0.0, 0.0));
    for d in &r.disks {
        let e = Complex::from_polar(d.body.mass * d.eccentricity * w * w, d.phase);
        let dof = (r.first_node + d.node) * DOF_PER_NODE;
        f[dof] += e;
        f[dof + 1] += -i * e;
    }
    f
}

/// One speed's response and, when asked, the full DOF responses per spool.
type SolvedSpeed = (SpeedResponse, Option<Vec<DVector<Complex<f64>>>>);

/// Solves one reference speed `rpm` for every spool's unbalance.
fn solve_speed(
    model: &Model,
    system: &System,
    spool_rotors: &[usize],
    points: &[usize],
    rpm: f64,
    keep_full: bool,
) -> Result<SolvedSpeed, UnbalanceError> {
    let i = Complex::new(0.0, 1.0);
    let n = system.n_dof;
    let omega = rpm * std::f64::consts::TAU / 60.0;
    // Speed-dependent bearings: the system at this speed.
    let system = system.at_speed(model, rpm)?;
    let (m, k, c) = system.dense();
    let rotor_speeds: Vec<f64> = model.rotors.iter().map(|r| r.speed_ratio * omega).collect();
    let damp = c + system.gyroscopic_dense(&rotor_speeds);
    let mut per_spool = Vec::with_capacity(spool_rotors.len());
    let mut full = Vec::new();
    for &ri in spool_rotors {
        let w = rotor_speeds[ri];
        let a = DMatrix::from_fn(n, n, |r, col| {
            Complex::new(k[(r, col)] - w * w * m[(r, col)], 0.0) + i * w * damp[(r, col)]
        });
        let f = force(model, ri, w, n);
        let x = a
            .lu()
            .solve(&f)
            .filter(|x| x.iter().all(|v| v.re.is_finite() && v.im.is_finite()))
            .ok_or_else(|| UnbalanceError::Singular {
                rpm,
                spool: model.rotors[ri].name.clone(),
            })?;
        per_spool.push(
            points
                .iter()
                .map(|&d| NodeResponse::new(x[d], x[d + 1]))
                .collect::<Vec<_>>(),
        );
        if keep_full {
            full.push(x);
        }
    }
    let sum = |f: fn(&NodeResponse) -> f64| {
        (0..points.len())
            .map(|j| per_spool.iter().map(|s| f(&s[j])).sum())
            .collect()
    };
    Ok((
        SpeedResponse {
            rpm,
            sum_x_m: sum(|r| r.x_amplitude_m),
            sum_major_m: sum(|r| r.major_m),
            spools: per_spool,
        },
        keep_full.then_some(full),
    ))
}

/// Solves the response at `speeds_rpm` (reference speed) at `nodes`, and at every support
/// (housing, pedestal: its label is its name, after the nodes); the full response is kept at
/// the speeds of `shapes_at` (rpm, each must be one of the speeds).
pub fn unbalance_response(
    model: &Model,
    speeds_rpm: &[f64],
    nodes: &[GlobalNode],
    shapes_at: &[f64],
) -> Result<Response, UnbalanceError> {
    let system = System::assemble(model, AssemblyOptions::LINEAR)?;
    let spool_rotors: Vec<usize> = (0..model.rotors.len())
        .filter(|&ri| model.rotors[ri].disks.iter().any(|d| d.eccentricity > 0.0))
        .collect();
    if spool_rotors.is_empty() {
        return Err(UnbalanceError::NoUnbalance);
    }
    // Where the response is read: the nodes' x DOF, then the supports'.
    let points: Vec<usize> = nodes
        .iter()
        .map(|nd| nd.index * DOF_PER_NODE)
        .chain((0..model.supports.len()).map(|s| model.support_dof(s)))
        .collect();
    // Speeds are independent: solved in parallel (rayon's pool), collected in order.
    use rayon::prelude::*;
    let solved: Vec<SolvedSpeed> = speeds_rpm
        .par_iter()
        .map(|&rpm| {
            solve_speed(
                model,
                &system,
                &spool_rotors,
                &points,
                rpm,
                shapes_at.contains(&rpm),
            )
        })
        .collect::<Result<_, _>>()?;
    let mut speeds = Vec::with_capacity(solved.len());
    let mut shapes = Vec::new();
    for (resp, full) in solved {
        if let Some(full) = full {
            shapes.push((resp.rpm, full));
        }
        speeds.push(resp);
    }
    Ok(Response {
        spools: spool_rotors
            .iter()
            .map(|&ri| model.rotors[ri].name.clone())
            .collect(),
        spool_rotors,
        nodes: nodes
            .iter()
            .map(|&nd| model.node_label(nd))
            .chain(model.supports.iter().map(|s| s.name.clone()))
            .collect(),
        node_ids: nodes.to_vec(),
        speeds,
        shapes,
    })
}

/// Where a critical speed lies against the operating range, and what the API rule asks.
#[derive(Debug, Clone, Serialize)]
pub struct Margin {
    /// `below`, `above` or `inside` the operating range.
    pub position: &'static str,
    /// Separation from the nearest end of the range, % of that end's speed (negative inside).
    pub actual_percent: f64,
    /// What API 617 (8th ed., 2014, §6.8.2.5; API RP 684 §2.8.2.10) asks for this AF, %:
    /// `None` where AF < 2.5 (critically damped: no margin required).
    pub required_percent: Option<f64>,
    /// Whether the margin is met.
    pub meets: bool,
}

/// A resonance of the response.
#[derive(Debug, Clone, Serialize)]
pub struct ResponsePeak {
    /// Node.
    pub node: String,
    /// Spool whose unbalance excites it.
    pub spool: String,
    /// Reference speed of the peak, rpm (parabola through the grid points).
    pub rpm: f64,
    /// Peak major semi-axis, m.
    pub amplitude_m: f64,
    /// Amplification factor `N_c / (N₂ − N₁)` from the half-power (peak/√2) speeds, where the
    /// curve falls below them on both sides within the range.
    pub amplification_factor: Option<f64>,
    /// Half-power speeds `N₁`, `N₂`, rpm.
    pub half_power_rpm: Option<(f64, f64)>,
    /// Against the operating range, if one was given.
    pub margin: Option<Margin>,
}

/// The separation margin the API rule asks of a critical speed with amplification factor
/// `af` lying `below` (or above) the operating range, %: `None` for AF < 2.5. Below:
/// `min(16, 17·(1 − 1/(AF − 1.5)))`; above: `min(26, 10 + 17·(1 − 1/(AF − 1.5)))`.
pub fn required_margin(af: f64, below: bool) -> Option<f64> {
    if af < 2.5 {
        return None;
    }
    let base = 17.0 * (1.0 - 1.0 / (af - 1.5));
    Some(if below {
        base.min(16.0)
    } else {
        (10.0 + base).min(26.0)
    })
}

/// The half-power speeds around the peak at index `ip` of `amp(rpm)`: where the curve first
/// falls below `peak/√2` on each side (linear interpolation).
fn half_power(rpm: &[f64], amp: &[f64], ip: usize, peak: f64) -> Option<(f64, f64)> {
    let hp = peak / std::f64::consts::SQRT_2;
    let cross = |a: usize, b: usize| rpm[a] + (hp - amp[a]) * (rpm[b] - rpm[a]) / (amp[b] - amp[a]);
    let lo = (0..ip)
        .rev()
        .find(|&j| amp[j] < hp)
        .map(|j| cross(j, j + 1))?;
    let hi = (ip + 1..amp.len())
        .find(|&j| amp[j] < hp)
        .map(|j| cross(j - 1, j))?;
    Some((lo, hi))
}

/// The peaks of each node's and spool's major semi-axis, with their amplification factors
/// and, given an `operating` range (rpm), their separation margins.
pub fn response_peaks(resp: &Response, operating: Option<(f64, f64)>) -> Vec<ResponsePeak> {
    let rpm: Vec<f64> = resp.speeds.iter().map(|s| s.rpm).collect();
    let mut out = Vec::new();
    for (si, spool) in resp.spools.iter().enumerate() {
        for (ni, node) in resp.nodes.iter().enumerate() {
            let amp: Vec<f64> = resp
                .speeds
                .iter()
                .map(|s| s.spools[si][ni].major_m)
                .collect();
            let span = rpm.last().copied().unwrap_or(0.0) - rpm.first().copied().unwrap_or(0.0);
            for p in find_peaks(&rpm, &amp, (0.05 * span).max(1.0), 1.5) {
                // The peak's amplitude is its grid point's own value.
                let ip = amp.iter().position(|&a| a == p.amplitude_m).unwrap_or(0);
                let hp = half_power(&rpm, &amp, ip, p.amplitude_m);
                let af = hp.map(|(a, b)| p.rpm / (b - a));
                let margin = operating.map(|(lo, hi)| {
                    let (position, actual) = if p.rpm < lo {
                        ("below", 100.0 * (lo - p.rpm) / lo)
                    } else if p.rpm > hi {
                        ("above", 100.0 * (p.rpm - hi) / hi)
                    } else {
                        ("inside", -100.0 * (p.rpm - lo).min(hi - p.rpm) / lo)
                    };
                    let required = af.and_then(|af| required_margin(af, position == "below"));
                    let meets = match (position, required) {
                        (_, None) if af.is_some() => true,
                        ("inside", _) => false,
                        (_, Some(req)) => actual >= req,
                        // No AF (the peak's flanks leave the range): judged as the most
                        // demanding rule.
                        (_, None) => actual >= if position == "below" { 16.0 } else { 26.0 },
                    };
                    Margin {
                        position,
                        actual_percent: actual,
                        required_percent: required,
                        meets,
                    }
                });
                out.push(ResponsePeak {
                    node: node.clone(),
                    spool: spool.clone(),
                    rpm: p.rpm,
                    amplitude_m: p.amplitude_m,
                    amplification_factor: af,
                    half_power_rpm: hp,
                    margin,
                });
            }
        }
    }
    out
}

/// `speeds` (sorted) with extra speeds around each peak, `1/40` of its half-power bandwidth
/// apart over ±3 bandwidths (or over ±2 grid steps where the bandwidth is unknown), so that
/// a lightly damped resonance, narrower than the grid, is resolved: its peak, its half-power
/// speeds and its circle in the polar plot.
pub fn refine_grid(speeds: &[f64], peaks: &[ResponsePeak]) -> Vec<f64> {
    let step = speeds
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let (lo, hi) = (
        speeds.first().copied().unwrap_or(0.0),
        speeds.last().copied().unwrap_or(0.0),
    );
    let mut out = speeds.to_vec();
    for p in peaks {
        let bw = match p.half_power_rpm {
            Some((a, b)) if b > a => b - a,
            _ => step,
        };
        let (from, to) = ((p.rpm - 3.0 * bw).max(lo), (p.rpm + 3.0 * bw).min(hi));
        let h = bw / 40.0;
        if !(h > 0.0 && h < step) {
            continue;
        }
        let n = ((to - from) / h).floor() as usize;
        out.extend((0..=n).map(|i| from + h * i as f64));
    }
    out.sort_by(f64::total_cmp);
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * b.abs().max(1.0));
    out
}
