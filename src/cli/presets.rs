//! `rotorscope presets`: the embedded scenarios.

use anyhow::Result;

use rotorscope::model::presets;

use super::outln;

/// Prints each preset's name and summary, the default marked.
pub fn run() -> Result<()> {
    for p in presets::PRESETS {
        let default = if p.name == presets::DEFAULT {
            " (default)"
        } else {
            ""
        };
        outln!("{:<20} {}{default}", p.name, p.summary);
    }
    Ok(())
}
