//! `rotorscope plot`: the figures of a `simulate` CSV.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use rotorscope::report::run_figures::plot_run;

use super::outln;

/// Options of `plot`.
#[derive(Args)]
pub struct PlotArgs {
    /// A CSV written by `rotorscope simulate`.
    input: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "plots")]
    out: PathBuf,
    /// Only the last S seconds (default: the last half of the run).
    #[arg(long)]
    last: Option<f64>,
}

/// The `plot` command.
pub fn run(a: &PlotArgs) -> Result<()> {
    for w in plot_run(&a.input, &a.out, a.last)? {
        outln!("wrote {}", w.display());
    }
    Ok(())
}
