//! `rotorscope compare`: the amplitude curves of several sweeps in one figure.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::report::run_figures::compare_sweeps;

use super::outln;

/// Options of `compare`.
#[derive(Args)]
pub struct CompareArgs {
    /// Sweep output folders (each with a sweep.csv).
    dirs: Vec<PathBuf>,
    /// Output figure, without extension (PNG and SVG are written).
    #[arg(long, default_value = "compare")]
    out: PathBuf,
    /// Lowest speed shown, rpm.
    #[arg(long)]
    from: Option<f64>,
    /// Highest speed shown, rpm.
    #[arg(long)]
    to: Option<f64>,
}

/// The `compare` command.
pub fn run(a: &CompareArgs) -> Result<()> {
    if a.dirs.is_empty() {
        bail!("give one or more sweep folders");
    }
    for w in compare_sweeps(&a.dirs, &a.out, a.from, a.to)? {
        outln!("wrote {}", w.display());
    }
    Ok(())
}
