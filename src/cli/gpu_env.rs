//! The environment a software Vulkan driver wants, set before anything starts.
//!
//! **Rasteriser threads.** llvmpipe (under lavapipe and Mesa's GL) starts one rasteriser
//! thread per core. While it rasterises a frame, rotorscope's other threads keep those cores
//! busy too (the next frame's scene and commands, the PNG writers), and each frame waits for
//! its slowest rasteriser thread. One thread more than the cores gives the rasteriser a larger
//! share of them: on a 2-core VM the export with PNG ran at 90.8 – 100.1 frames/s with 3
//! threads against 90.4 – 92.4 with 2 (`bench`, 1280 × 720, four runs each, alternately;
//! docs/performance.md, session 18). Where the
//! user set `LP_NUM_THREADS`, theirs is kept; on one core nothing is set. Other drivers ignore
//! the variable.
//!
//! **Device selection.** Mesa's Vulkan device-select layer (shipped with lavapipe) asks
//! Wayland for a default GPU and, where `XDG_RUNTIME_DIR` is not a usable directory (as under
//! `ssh`, `cron`, CI and containers), libwayland prints `error: XDG_RUNTIME_DIR is invalid or
//! not set in the environment.` twice, which reads as a failure of ours. rotorscope picks its
//! adapter itself, so the layer has nothing to add: it is turned off (`NODEVICE_SELECT=1`).
//!
//! Both are set by re-executing the process once with them: `exec` replaces the process (same
//! PID, same signals and exit status), before any thread or window exists, and setting a
//! variable in-process would need `unsafe` (`std::env::set_var` in edition 2024).

use std::os::unix::process::CommandExt;

/// Mesa's switch for its device-select layer.
const LAYER_OFF: &str = "NODEVICE_SELECT";

/// llvmpipe's number of rasteriser threads.
const RASTER_THREADS: &str = "LP_NUM_THREADS";

/// The rasteriser threads to ask for (see the module's doc): one more than `cores`, where
/// the user asked for none (`set` false) and there are at least two cores.
fn raster_threads(set: bool, cores: usize) -> Option<usize> {
    (!set && cores >= 2).then_some(cores + 1)
}

/// Whether the device-select layer would complain: `XDG_RUNTIME_DIR` unset or not a
/// directory, and the layer not already off.
fn layer_would_complain() -> bool {
    if std::env::var_os(LAYER_OFF).is_some() {
        return false;
    }
    !std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir())
}

/// For a command that opens a GPU adapter: re-executes this program with the layer off where
/// it would complain and with llvmpipe's rasteriser threads set where the user set none.
/// Returns only where no re-execution was needed or it failed (then the run goes on, with the
/// driver's defaults).
pub fn prepare_software_driver() {
    let quiet = layer_would_complain();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = raster_threads(std::env::var_os(RASTER_THREADS).is_some(), cores);
    if !quiet && threads.is_none() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    let mut cmd = std::process::Command::new(exe);
    cmd.args(std::env::args_os().skip(1));
    if quiet {
        cmd.env(LAYER_OFF, "1");
    }
    if let Some(n) = threads {
        cmd.env(RASTER_THREADS, n.to_string());
    }
    let err = cmd.exec();
    // exec returns only on failure; going on is correct, only noisier and slower.
    eprintln!(
        "note: could not re-execute with {LAYER_OFF}=1 and {RASTER_THREADS} set ({err}); Mesa may print XDG_RUNTIME_DIR errors, which are harmless"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rasteriser_gets_one_thread_more_than_the_cores_unless_the_user_chose() {
        assert_eq!(raster_threads(false, 2), Some(3));
        assert_eq!(raster_threads(false, 16), Some(17));
        // The user's own LP_NUM_THREADS is kept; one core is left alone.
        assert_eq!(raster_threads(true, 2), None);
        assert_eq!(raster_threads(false, 1), None);
    }
}
