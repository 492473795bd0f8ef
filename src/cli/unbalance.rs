//! `rotorscope unbalance`: the steady synchronous unbalance response of the linear model in
//! the frequency domain (no time integration): Bode, polar and deflected shapes, and per peak
//! its amplification factor and API separation margin.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::analysis::unbalance::{refine_grid, response_peaks, unbalance_response};
use rotorscope::model::show;
use rotorscope::report::unbalance::{LINEAR_MODEL_NOTE, write_unbalance};

use super::outln;
use super::{Source, parse_node};

/// Most speeds of one response.
const MAX_SPEEDS: f64 = 1e5;

/// Options of `unbalance`.
#[derive(Args)]
pub struct UnbalanceArgs {
    #[command(flatten)]
    source: Source,
    /// First reference (HP) speed, rpm.
    #[arg(long, default_value_t = 300.0)]
    from: f64,
    /// Last reference speed, rpm.
    #[arg(long, default_value_t = 6000.0)]
    to: f64,
    /// Speed step, rpm (refined automatically around each resonance).
    #[arg(long, default_value_t = 5.0)]
    step: f64,
    /// Nodes as ROTOR:NODE (repeatable; default: every disk's node).
    #[arg(long = "node", value_name = "ROTOR:NODE")]
    nodes: Vec<String>,
    /// Operating speed range MIN:MAX (reference rpm): each peak's separation margin from it,
    /// judged against the API 617 / API 684 rule.
    #[arg(long, value_name = "MIN:MAX")]
    operating: Option<String>,
    /// Also draw the deflected shape at this reference speed, rpm (repeatable).
    #[arg(long = "shape-at", value_name = "RPM")]
    shape_at: Vec<f64>,
    /// Output folder.
    #[arg(long, default_value = "unbalance")]
    out: PathBuf,
}

/// The speed grid from the flags.
fn grid(a: &UnbalanceArgs) -> Result<Vec<f64>> {
    for (name, v) in [("--from", a.from), ("--to", a.to), ("--step", a.step)] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name} {v}: give a positive speed in rpm");
        }
    }
    if a.to < a.from {
        bail!("--to {} is below --from {}", show(a.to), show(a.from));
    }
    let count = ((a.to - a.from) / a.step).floor() + 1.0;
    if count > MAX_SPEEDS {
        bail!(
            "--from {} --to {} --step {}: {count:.3e} speeds; at most {MAX_SPEEDS:e} (give a \
             larger step or a narrower range)",
            show(a.from),
            show(a.to),
            show(a.step)
        );
    }
    Ok((0..count as usize)
        .map(|i| a.from + a.step * i as f64)
        .collect())
}

/// `MIN:MAX` of `--operating`, inside the swept range.
fn operating(a: &UnbalanceArgs) -> Result<Option<(f64, f64)>> {
    let Some(text) = &a.operating else {
        return Ok(None);
    };
    let parts: Vec<&str> = text.split(':').collect();
    let parsed: Vec<f64> = parts.iter().filter_map(|p| p.trim().parse().ok()).collect();
    let [lo, hi] = parsed[..] else {
        bail!("--operating {text}: give MIN:MAX in rpm, e.g. --operating 2400:3000");
    };
    if parts.len() != 2 || !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
        bail!("--operating {text}: give MIN:MAX in rpm with 0 < MIN ≤ MAX");
    }
    if lo < a.from || hi > a.to {
        bail!(
            "--operating {text}: the range must lie inside the swept speeds --from {} --to {} \
             (a margin needs the response on both sides)",
            show(a.from),
            show(a.to)
        );
    }
    Ok(Some((lo, hi)))
}

/// The `unbalance` command.
pub fn run(a: &UnbalanceArgs) -> Result<()> {
    let speeds = grid(a)?;
    let operating = operating(a)?;
    let loaded = a.source.load_full()?;
    loaded.check_speed_tables(a.from, a.to, "--from/--to")?;
    let model = &loaded.model;
    let nodes = if a.nodes.is_empty() {
        model.recorded_nodes()
    } else {
        a.nodes
            .iter()
            .map(|s| parse_node(model, "--node", s))
            .collect::<Result<Vec<_>>>()?
    };
    for &r in &a.shape_at {
        if !(r.is_finite() && r >= a.from && r <= a.to) {
            bail!(
                "--shape-at {r}: give a speed inside --from {} --to {} rpm",
                show(a.from),
                show(a.to)
            );
        }
    }
    // A first pass finds the resonances; a second resolves them (a lightly damped one is
    // narrower than the grid).
    let coarse = unbalance_response(model, &speeds, &nodes, &[])?;
    let mut speeds = refine_grid(&speeds, &response_peaks(&coarse, operating));
    // The deflected shapes are solved at exactly the speeds asked for.
    speeds.extend(a.shape_at.iter().copied());
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let resp = unbalance_response(model, &speeds, &nodes, &a.shape_at)?;
    let peaks = response_peaks(&resp, operating);
    let prov = loaded.provenance(vec![("model".into(), LINEAR_MODEL_NOTE.into())]);
    let written = write_unbalance(&a.out, model, &prov, &resp, &peaks, operating)?;
    outln!(
        "{}: linear unbalance response at {} speeds ({}–{} rpm), {} nodes, unbalance of {}",
        model.name,
        speeds.len(),
        show(a.from),
        show(a.to),
        nodes.len(),
        resp.spools.join(" and ")
    );
    outln!("({LINEAR_MODEL_NOTE})");
    for p in &peaks {
        let af = p
            .amplification_factor
            .map_or("AF: flanks outside the range".into(), |af| {
                format!("AF {af:.1}")
            });
        let margin = p
            .margin
            .as_ref()
            .map_or(String::new(), |m| match m.required_percent {
                None if m.meets => "; AF < 2.5: critically damped, no margin required".into(),
                _ if m.position == "inside" => {
                    "; inside the operating range: DOES NOT MEET the API separation margin".into()
                }
                req => format!(
                    "; {} the operating range by {:.1}%, API asks {} ({})",
                    m.position,
                    m.actual_percent,
                    req.map_or("16%/26% (AF unknown)".into(), |r| format!("{r:.1}%")),
                    if m.meets {
                        "meets it"
                    } else {
                        "DOES NOT MEET IT"
                    }
                ),
            });
        outln!(
            "peak at {:.0} rpm ({}), {} from {} unbalance: {:.2} µm major semi-axis, {af}{margin}",
            p.rpm,
            model.reference_name(),
            p.node,
            p.spool,
            1e6 * p.amplitude_m
        );
    }
    let names: Vec<String> = written
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    outln!("wrote {}/{}", a.out.display(), names.join(", "));
    Ok(())
}
