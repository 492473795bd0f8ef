//! `rotorscope compare`: the amplitude curves of several sweeps in one figure, with linear
//! unbalance responses (`unbalance` folders) beside them.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::report::run_figures::compare_with_linear;

use super::outln;

/// Options of `compare`.
#[derive(Args)]
pub struct CompareArgs {
    /// Sweep output folders (each with a sweep.csv) and linear unbalance response folders
    /// (each with an unbalance.csv, drawn dashed at the sweeps' nodes).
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
    let (written, notes) = compare_with_linear(&a.dirs, &a.out, a.from, a.to)?;
    for n in notes {
        outln!("{n}");
    }
    for w in written {
        outln!("wrote {}", w.display());
    }
    Ok(())
}
