//! `rotorscope campbell`: natural frequencies against speed, modes tracked by shape, the
//! crossings with every excitation line; prints the critical speeds.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::analysis::campbell::campbell_until;
use rotorscope::report::campbell::write_campbell;
use rotorscope::solver::assembly::{AssemblyOptions, System};

use super::Source;
use super::interrupt::{self, Interrupted};
use super::outln;
use rotorscope::model::show;

/// Most speeds of one diagram.
const MAX_SPEEDS: f64 = 1e5;

/// Options of `campbell`.
#[derive(Args)]
pub struct CampbellArgs {
    #[command(flatten)]
    source: Source,
    /// Highest reference speed, rpm.
    #[arg(long, default_value_t = 6000.0)]
    to: f64,
    /// Speed step, rpm.
    #[arg(long, default_value_t = 50.0)]
    step: f64,
    /// Modes to track.
    #[arg(long, default_value_t = 8)]
    count: usize,
    /// Output folder.
    #[arg(long, default_value = "campbell")]
    out: PathBuf,
}

/// The `campbell` command.
pub fn run(a: &CampbellArgs) -> Result<()> {
    let (to, step, count) = (a.to, a.step, a.count);
    if !(to.is_finite() && to > 0.0 && step.is_finite() && step > 0.0) {
        bail!("--to and --step must be positive speeds in rpm");
    }
    if count == 0 {
        bail!("--count 0: track 1 mode or more");
    }
    let speeds = (to / step).round() + 1.0;
    if speeds > MAX_SPEEDS {
        bail!(
            "--step {}: {speeds:.3e} speeds up to --to {} rpm; at most {MAX_SPEEDS:e} (give a \
             larger step)",
            show(step),
            show(to)
        );
    }
    let loaded = a.source.load_full()?;
    loaded.check_speed_tables(0.0, to, "--to (from 0)")?;
    let model = &loaded.model;
    let sys = System::assemble(model, AssemblyOptions::LINEAR)?;
    let n = (to / step).round() as usize + 1;
    let rpm: Vec<f64> = (0..n).map(|i| step * i as f64).collect();
    interrupt::stoppable();
    let c = campbell_until(model, &sys, &rpm, count, interrupt::flag())?;
    write_campbell(&a.out, model, &loaded.provenance(Vec::new()), &rpm, &c, to)?;
    if c.rpm.len() < rpm.len() {
        return Err(Interrupted(format!(
            "the diagram stopped after {} of {} speeds; {}/campbell.csv and .json are marked \
             incomplete",
            c.rpm.len(),
            rpm.len(),
            a.out.display()
        ))
        .into());
    }
    outln!(
        "{} — critical speeds (crossings of the tracked modes with 1x lines):",
        model.name
    );
    for x in c.crossings.iter().filter(|x| x.source.is_synchronous()) {
        outln!(
            "  {:8.0} rpm ({})  {:7.2} Hz  mode {:2} {:>8} on {:<3}  excited by {}",
            x.rpm,
            model.reference_name(),
            x.freq_hz,
            x.branch,
            format!("{:?}", x.whirl).to_lowercase(),
            x.rotor,
            x.excitation
        );
    }
    outln!(
        "all crossings (2x and ball-pass lines too) are in {}/campbell.json; figure campbell.png/.svg",
        a.out.display()
    );
    Ok(())
}
