//! `rotorscope view`: the interactive viewer.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::ui::{self, ViewerOptions};

use super::interrupt::{self, Interrupted};
use super::outln;
use super::render::{SceneArgs, scene_options};
use super::{Source, parse_size, reference_rpm};

/// Options of `view`.
#[derive(Args, Clone, Default)]
pub struct ViewArgs {
    #[command(flatten)]
    pub source: Source,
    /// Starting reference (HP) speed, rpm (default: the scenario's).
    #[arg(long)]
    pub rpm: Option<f64>,
    /// Window size WIDTHxHEIGHT, px.
    #[arg(long, default_value = "1280x800")]
    pub size: String,
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Start in teaching mode (labels and explanations).
    #[arg(long)]
    pub teaching: bool,
    /// Exit after this many frames (and not before the Campbell diagram is in and was drawn
    /// in one frame before the last, so that a scripted last frame shows it as every later
    /// frame would)
    #[arg(long)]
    pub exit_after: Option<u64>,
    /// Write the last frame (with --exit-after) to this PNG; the same frame rendered
    /// offscreen goes beside it as NAME.offscreen.png.
    #[arg(long)]
    pub last_frame: Option<PathBuf>,
    /// Run for SECONDS (plus one of warm-up) at real-time pace and print frames/s and the
    /// simulation's real-time factor.
    #[arg(long, value_name = "SECONDS")]
    pub bench: Option<f64>,
    /// With --bench: print JSON.
    #[arg(long)]
    pub json: bool,
    /// Start with mode N (1 = lowest, at the starting speed) animated alone at its natural
    /// frequency, the simulation waiting (the control panel's "mode ghost" and "alone")
    #[arg(long, value_name = "N")]
    pub mode: Option<usize>,
}

/// The `view` command.
pub fn run(args: &ViewArgs) -> Result<()> {
    let loaded = args.source.load_full()?;
    let rpm = reference_rpm(args.rpm, &loaded.model)?;
    loaded.check_time_step(rpm, "--rpm")?;
    let model = loaded.model;
    if let Some(s) = args.bench
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--bench {s}: give a positive number of seconds");
    }
    if args.last_frame.is_some() && args.exit_after.is_none() {
        bail!("--last-frame needs --exit-after N (which frame is the last)");
    }
    let size = parse_size(&args.size)?;
    if let Some(n) = args.mode
        && !(1..=40).contains(&n)
    {
        bail!("--mode {n}: give a mode number from 1 to 40 (1 is the lowest)");
    }
    let scene = scene_options(&args.scene, &model, (rpm * 2.0).max(6000.0))?;
    let mut opts = ViewerOptions {
        model,
        origin: loaded.origin,
        rpm,
        scene,
        size,
        exit_after: args.exit_after,
        last_frame: args.last_frame.clone(),
        bench: args.bench,
        teaching: args.teaching,
        cancel: Some(interrupt::flag()),
        mode: args.mode,
    };
    if args.bench.is_some() {
        // The benchmark runs at real time.
        opts.exit_after = None;
    }
    interrupt::stoppable();
    let report = ui::run(opts)?;
    if report.interrupted {
        let recording = report.recording.as_ref().map_or(String::new(), |(dir, n)| {
            format!(
                "; the recording in {} keeps its {n} whole frames",
                dir.display()
            )
        });
        return Err(Interrupted(format!(
            "the viewer closed after {} frames{recording}",
            report.frames
        ))
        .into());
    }
    if args.bench.is_some() {
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            outln!(
                "viewer ({}, {}x{}): {:.1} frames/s, simulation {:.2}x real time, {} frames \
                 dropped at that pace ({} skipped while the start-up ran ahead)",
                report.adapter,
                report.size[0],
                report.size[1],
                report.fps,
                report.real_time_factor,
                report.dropped,
                report.dropped_settling
            );
            outln!("  {}", report.profile.summary());
            outln!("  {}", panel_line(&report));
        }
    } else if let Some(p) = &args.last_frame {
        if !report.last_frame_written {
            bail!(
                "the viewer closed after {} frames without capturing its last frame for \
                 --last-frame {}",
                report.frames,
                p.display()
            );
        }
        if let Some(b) = &report.banner {
            outln!("banner: {b}");
        }
        if let Some(m) = &report.mode_alone {
            outln!("animated alone: {m}");
        }
        outln!(
            "wrote {} ({}x{}, read from the {})",
            p.display(),
            report.size[0],
            report.size[1],
            if report.captured_from_surface {
                "window's surface"
            } else {
                "offscreen twin: the surface cannot be read"
            }
        );
        outln!("{}", panel_line(&report));
        outln!(
            "the last frame: {}, the controls panel {}",
            if report.last_from_backdrop {
                "started from the still panels' copy"
            } else {
                "drew the still panels"
            },
            if report.last_panel_copied {
                "copied from its layer"
            } else {
                "drawn in its pass"
            }
        );
    }
    Ok(())
}

/// How often the controls panel was drawn anew rather than copied from its layer.
fn panel_line(report: &ui::ViewerReport) -> String {
    format!(
        "controls panel: drawn {} times in {} frames, copied from its layer in the others; \
         the picture's still panels: drawn {} times, {} frames started from them",
        report.panel_drawn,
        report.panel_drawn + report.panel_reused,
        report.backdrop_drawn,
        report.backdrop_drawn + report.backdrop_reused
    )
}
