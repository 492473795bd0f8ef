//! The environment a software Vulkan driver wants, set before anything starts.
//!
//! Mesa's Vulkan device-select layer (shipped with lavapipe) asks Wayland for a default GPU
//! and, where `XDG_RUNTIME_DIR` is not a usable directory (as under `ssh`, `cron`, CI and
//! containers), libwayland prints `error: XDG_RUNTIME_DIR is invalid or not set in the
//! environment.` twice, which reads as a failure of ours. rotorscope picks its adapter itself,
//! so the layer has nothing to add: the process re-executes itself once with the layer off
//! (`NODEVICE_SELECT=1`). `exec` replaces the process (same PID, same signals and exit
//! status), before any thread or window exists, and setting the variable in-process would
//! need `unsafe` (`std::env::set_var` in edition 2024).

use std::os::unix::process::CommandExt;

/// Mesa's switch for its device-select layer.
const LAYER_OFF: &str = "NODEVICE_SELECT";

/// Whether the device-select layer would complain: `XDG_RUNTIME_DIR` unset or not a
/// directory, and the layer not already off.
fn layer_would_complain() -> bool {
    if std::env::var_os(LAYER_OFF).is_some() {
        return false;
    }
    !std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir())
}

/// For a command that opens a GPU adapter: re-executes this program with the layer off where
/// it would complain. Returns only where no re-execution was needed or it failed (then the
/// run goes on, with the harmless lines).
pub fn quiet_device_select() {
    if !layer_would_complain() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    let err = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env(LAYER_OFF, "1")
        .exec();
    // exec returns only on failure; going on is correct, only noisier.
    eprintln!(
        "note: could not re-execute with {LAYER_OFF}=1 ({err}); Mesa may print XDG_RUNTIME_DIR errors, which are harmless"
    );
}
