//! The quantities a study collects from each case, read back from the files the case's command
//! wrote (so a finished case folder is all that `study merge` needs): resonance peaks, joint
//! extremes and the count of speeds not steady of a sweep, critical speeds of a Campbell
//! diagram, natural frequencies of `modes`, unbalance-response peaks, and a channel's peak,
//! half peak-to-peak or RMS of a time history. A quantity that a case does not have (a third peak where there are two) is
//! empty in the table, never invented.

use std::path::Path;

use super::spec::Analysis;

/// One quantity (it may give several columns, e.g. `peaks:2`).
#[derive(Debug, Clone, PartialEq)]
pub enum Quantity {
    /// Sweep or unbalance: the first `n` resonance peaks by speed (rpm and amplitude).
    Peaks(usize),
    /// Sweep: the largest amplitude and its speed.
    MaxAmplitude,
    /// Sweep: the joint's largest relative angle Φ and lowest secant stiffness.
    Joint,
    /// Sweep: how many speeds were not steady over their record window
    /// ([`crate::analysis::sweep::SpeedPoint::is_steady`]).
    NotSteady,
    /// Campbell: the first `n` excited critical speeds.
    CriticalSpeeds(usize),
    /// Modes: the first `n` modes' frequencies and damping ratios at the first speed.
    Frequencies(usize),
    /// Simulate: the largest |x| of a recorded column.
    Peak(String),
    /// Simulate: half the peak-to-peak of a recorded column.
    HalfPp(String),
    /// Simulate: the RMS of a recorded column.
    Rms(String),
}

/// A collected value: a number, or `None` where the case has none.
pub type Cell = Option<f64>;

impl Quantity {
    /// The quantities `analysis` can collect, for messages.
    pub fn names(analysis: Analysis) -> &'static str {
        match analysis {
            Analysis::Sweep => "peaks[:N], max_amplitude, joint, not_steady",
            Analysis::Unbalance => "peaks[:N]",
            Analysis::Campbell => "critical_speeds[:N]",
            Analysis::Modes => "frequencies[:N]",
            Analysis::Simulate => "peak:COLUMN, half_pp:COLUMN, rms:COLUMN (columns of run.csv)",
        }
    }

    /// Reads `s` (e.g. `peaks:3`, `rms:LP:3_x_m`) for `analysis`.
    pub fn parse(analysis: Analysis, s: &str) -> Result<Self, String> {
        let (head, arg) = match s.split_once(':') {
            Some((h, a)) => (h.trim(), Some(a.trim())),
            None => (s.trim(), None),
        };
        let count = |default: usize| -> Result<usize, String> {
            match arg {
                None => Ok(default),
                Some(a) => match a.parse::<usize>() {
                    Ok(n) if (1..=50).contains(&n) => Ok(n),
                    _ => Err(format!("'{a}' is not a count from 1 to 50")),
                },
            }
        };
        let column = || -> Result<String, String> {
            match arg {
                Some(c) if !c.is_empty() => Ok(c.to_string()),
                _ => Err(format!(
                    "write {head}:COLUMN, a column of the case's run.csv"
                )),
            }
        };
        let q = match (analysis, head) {
            (Analysis::Sweep | Analysis::Unbalance, "peaks") => Quantity::Peaks(count(2)?),
            (Analysis::Sweep, "max_amplitude") if arg.is_none() => Quantity::MaxAmplitude,
            (Analysis::Sweep, "joint") if arg.is_none() => Quantity::Joint,
            (Analysis::Sweep, "not_steady") if arg.is_none() => Quantity::NotSteady,
            (Analysis::Campbell, "critical_speeds") => Quantity::CriticalSpeeds(count(3)?),
            (Analysis::Modes, "frequencies") => Quantity::Frequencies(count(4)?),
            (Analysis::Simulate, "peak") => Quantity::Peak(column()?),
            (Analysis::Simulate, "half_pp") => Quantity::HalfPp(column()?),
            (Analysis::Simulate, "rms") => Quantity::Rms(column()?),
            _ => {
                return Err(format!(
                    "{} does not collect this; it collects {}",
                    analysis.command(),
                    Self::names(analysis)
                ));
            }
        };
        Ok(q)
    }

    /// The quantity as written in the study file.
    pub fn spec(&self) -> String {
        match self {
            Quantity::Peaks(n) => format!("peaks:{n}"),
            Quantity::MaxAmplitude => "max_amplitude".into(),
            Quantity::Joint => "joint".into(),
            Quantity::NotSteady => "not_steady".into(),
            Quantity::CriticalSpeeds(n) => format!("critical_speeds:{n}"),
            Quantity::Frequencies(n) => format!("frequencies:{n}"),
            Quantity::Peak(c) => format!("peak:{c}"),
            Quantity::HalfPp(c) => format!("half_pp:{c}"),
            Quantity::Rms(c) => format!("rms:{c}"),
        }
    }

    /// Its columns in the study's table, with units in the names.
    pub fn columns(&self, analysis: Analysis) -> Vec<String> {
        match self {
            Quantity::Peaks(n) => (1..=*n)
                .flat_map(|k| {
                    let amp = if analysis == Analysis::Unbalance {
                        format!("peak{k}_amplitude_um")
                    } else {
                        format!("peak{k}_half_pp_um")
                    };
                    [format!("peak{k}_rpm"), amp]
                })
                .collect(),
            Quantity::MaxAmplitude => vec!["max_half_pp_um".into(), "max_half_pp_rpm".into()],
            Quantity::Joint => vec![
                "joint_phi_max_rad".into(),
                "joint_k_secant_min_nm_per_rad".into(),
            ],
            Quantity::NotSteady => vec!["not_steady_speeds".into()],
            Quantity::CriticalSpeeds(n) => (1..=*n).map(|k| format!("critical{k}_rpm")).collect(),
            Quantity::Frequencies(n) => (1..=*n)
                .flat_map(|k| [format!("mode{k}_hz"), format!("mode{k}_damping_ratio")])
                .collect(),
            Quantity::Peak(c) => vec![format!("peak_{c}")],
            Quantity::HalfPp(c) => vec![format!("half_pp_{c}")],
            Quantity::Rms(c) => vec![format!("rms_{c}")],
        }
    }
}

/// Reads a case's outputs in `dir` for `quantities`: one cell per column, in order.
pub fn collect(
    analysis: Analysis,
    quantities: &[Quantity],
    dir: &Path,
) -> Result<Vec<Cell>, String> {
    let mut cells = Vec::new();
    let json = |name: &str| -> Result<serde_json::Value, String> {
        let p = dir.join(name);
        let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
    };
    let mut record: Option<(Vec<String>, Vec<Vec<f64>>)> = None;
    for q in quantities {
        match q {
            Quantity::Peaks(n) => {
                let (file, amp_key, field) = if analysis == Analysis::Unbalance {
                    ("unbalance.json", "amplitude_m", "peaks")
                } else {
                    ("sweep.json", "amplitude_m", "peaks")
                };
                let d = json(file)?;
                let mut peaks: Vec<(f64, f64)> = d[field]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|p| Some((p["rpm"].as_f64()?, p[amp_key].as_f64()?)))
                            .collect()
                    })
                    .unwrap_or_default();
                peaks.sort_by(|a, b| a.0.total_cmp(&b.0));
                if analysis == Analysis::Unbalance {
                    // One resonance seen at several nodes is one peak: speeds within 1% are
                    // merged, keeping the largest amplitude.
                    let mut merged: Vec<(f64, f64)> = Vec::new();
                    for p in peaks {
                        match merged.last_mut() {
                            Some(m) if (p.0 - m.0).abs() <= 0.01 * m.0.abs() => {
                                if p.1 > m.1 {
                                    *m = p;
                                }
                            }
                            _ => merged.push(p),
                        }
                    }
                    peaks = merged;
                }
                for k in 0..*n {
                    let p = peaks.get(k);
                    cells.push(p.map(|p| p.0));
                    cells.push(p.map(|p| p.1 * 1e6));
                }
            }
            Quantity::MaxAmplitude => {
                let d = json("sweep.json")?;
                let best = rows(&d)
                    .filter_map(|r| Some((r["reference_rpm"].as_f64()?, r["half_pp_m"].as_f64()?)))
                    .max_by(|a, b| a.1.total_cmp(&b.1));
                cells.push(best.map(|b| b.1 * 1e6));
                cells.push(best.map(|b| b.0));
            }
            Quantity::Joint => {
                let d = json("sweep.json")?;
                let phi = rows(&d)
                    .filter_map(|r| r["joint_phi_max_rad"].as_f64())
                    .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
                let k = rows(&d)
                    .filter_map(|r| r["joint_k_secant_min_nm_per_rad"].as_f64())
                    .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))));
                cells.push(phi);
                cells.push(k);
            }
            Quantity::NotSteady => {
                // Empty for a sweep.json written before the speeds were checked.
                let d = json("sweep.json")?;
                cells.push(d["not_steady_rpm"].as_array().map(|a| a.len() as f64));
            }
            Quantity::CriticalSpeeds(n) => {
                let d = json("campbell.json")?;
                let mut crit: Vec<f64> = d["campbell"]["crossings"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter(|c| c["excited"].as_bool() == Some(true))
                            .filter_map(|c| c["rpm"].as_f64())
                            .collect()
                    })
                    .unwrap_or_default();
                crit.sort_by(f64::total_cmp);
                cells.extend((0..*n).map(|k| crit.get(k).copied()));
            }
            Quantity::Frequencies(n) => {
                let d = json("modes.json")?;
                let modes = d["speeds"][0]["modes"]
                    .as_array()
                    .cloned()
                    .unwrap_or_default();
                for k in 0..*n {
                    let m = modes.get(k);
                    cells.push(m.and_then(|m| m["freq_hz"].as_f64()));
                    cells.push(m.and_then(|m| m["damping_ratio"].as_f64()));
                }
            }
            Quantity::Peak(c) | Quantity::HalfPp(c) | Quantity::Rms(c) => {
                if record.is_none() {
                    record = Some(read_csv(&dir.join("run.csv"))?);
                }
                let Some((names, data)) = &record else {
                    continue;
                };
                let j = names.iter().position(|n| n == c).ok_or_else(|| {
                    format!("run.csv has no column '{c}'; it has {}", names.join(", "))
                })?;
                let x = &data[j];
                let v = if x.is_empty() {
                    None
                } else {
                    Some(match q {
                        Quantity::Peak(_) => x.iter().fold(0.0_f64, |m, v| m.max(v.abs())),
                        Quantity::HalfPp(_) => {
                            let (lo, hi) = x
                                .iter()
                                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                                    (lo.min(*v), hi.max(*v))
                                });
                            0.5 * (hi - lo)
                        }
                        _ => (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt(),
                    })
                };
                cells.push(v);
            }
        }
    }
    Ok(cells)
}

fn rows(d: &serde_json::Value) -> impl Iterator<Item = &serde_json::Value> {
    d["rows"].as_array().into_iter().flatten()
}

/// A `simulate` CSV: its column names and columns (comment lines skipped).
fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let names: Vec<String> = lines
        .next()
        .ok_or_else(|| format!("{}: no header", path.display()))?
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let mut cols = vec![Vec::new(); names.len()];
    for (i, l) in lines.enumerate() {
        for (j, v) in l.split(',').enumerate().take(names.len()) {
            let x: f64 = v.trim().parse().map_err(|_| {
                format!(
                    "{}: data line {}: '{v}' is not a number",
                    path.display(),
                    i + 1
                )
            })?;
            cols[j].push(x);
        }
    }
    Ok((names, cols))
}
