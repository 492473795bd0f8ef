//! The Campbell panel and the crossing banner of the shared picture: the lines where they
//! must be, every critical speed of the analysis marked, forward and backward modes told
//! apart, the banner exactly while the speed is inside a critical speed's band (from the
//! drawing and from an export's per-frame log), and a golden image of the panel.

use crate::common;

use std::f64::consts::TAU;

use common::whirl;
use rotorscope::analysis::campbell::{Campbell, campbell, campbell_up_to};
use rotorscope::analysis::modes::Whirl;
use rotorscope::model::{Model, presets};
use rotorscope::scene::{Drawing, Scene, SceneOptions, excited_crossings};
use rotorscope::solver::assembly::{AssemblyOptions, System};

/// paper-study's scene with the picture's Campbell diagram for runs up to `max_rpm`.
pub(crate) fn scene_with_campbell(max_rpm: f64) -> (Model, Scene, Campbell) {
    let model = presets::load("paper-study", &[]).unwrap();
    let mut o = SceneOptions::defaults(&model, max_rpm);
    o.exaggeration = Some(1000.0);
    let mut s = Scene::new(&model, o).unwrap();
    let c = campbell_up_to(&model, max_rpm).unwrap();
    s.set_campbell(Some(c.clone()));
    (model, s, c)
}

/// Frame `k` of a forward whirl, the rotors turning at reference speed `rpm`.
pub(crate) fn frame_at(model: &Model, dofs: &[usize], k: u64, rpm: f64) -> rotorscope::sim::Frame {
    let mut f = whirl::frame(model, dofs, TAU * 25.0, k, 16);
    let w = rpm * TAU / 60.0;
    f.speed = model.rotors.iter().map(|r| r.speed_ratio * w).collect();
    f
}

#[test]
fn the_campbell_panel_shows_the_lines_modes_and_critical_speeds_of_the_analysis() {
    let (model, mut s, _) = scene_with_campbell(3000.0);
    let dofs = s.trace_dofs().to_vec();
    for k in 0..20 {
        s.push(&frame_at(&model, &dofs, k, 1500.0));
    }
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    let p = d.campbell.as_ref().expect("a Campbell panel");
    // The 1x LP line: ωL = 1.2 ωH, so 60 Hz at 3000 rpm HP.
    let lp = p.lines.iter().find(|l| l.label == "1x LP").unwrap();
    let at_3000 = lp.to[1] / lp.to[0] * 3000.0;
    assert!(
        (at_3000 - 60.0).abs() < 1e-3,
        "1x LP at 3000 rpm: {at_3000} Hz"
    );
    assert!(
        p.lines.iter().all(|l| l.synchronous),
        "only 1x lines by default"
    );
    // The current speed and where it meets the lines.
    assert!((p.current_rpm - 1500.0).abs() < 1e-3);
    let i = p.lines.iter().position(|l| l.label == "1x LP").unwrap();
    assert!((p.current_points[i][1] - 30.0).abs() < 1e-3);
    // Every 1x critical speed the `campbell` command finds (its grid: 50 rpm steps) inside
    // the panel is marked at its speed and frequency; excited = not backward.
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let grid: Vec<f64> = (0..=120).map(|i| 50.0 * i as f64).collect();
    let reference = campbell(&model, &sys, &grid, 8).unwrap();
    let mut checked = 0;
    for x in reference
        .crossings
        .iter()
        .filter(|x| x.source.is_synchronous())
    {
        if x.rpm > 0.98 * p.rpm_range[1] as f64 || x.freq_hz > 0.98 * p.hz_range[1] as f64 {
            continue;
        }
        // The nearest marker (two critical speeds can lie 11 rpm apart).
        let m = p
            .criticals
            .iter()
            .min_by(|a, b| {
                (a.rpm as f64 - x.rpm)
                    .abs()
                    .total_cmp(&(b.rpm as f64 - x.rpm).abs())
            })
            .filter(|m| {
                (m.rpm as f64 - x.rpm).abs() < 0.003 * x.rpm
                    && (m.hz as f64 - x.freq_hz).abs() < 0.003 * x.freq_hz
            })
            .unwrap_or_else(|| panic!("no marker at {} rpm, {} Hz", x.rpm, x.freq_hz));
        assert_eq!(m.excited, x.whirl != Whirl::Backward, "{} rpm", x.rpm);
        assert_eq!(m.number.is_some(), m.excited);
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} critical speeds in the panel");
    // Forward and backward modes are told apart point by point (drawn solid and dashed).
    let c = s.campbell().unwrap();
    for b in &p.branches {
        let src = c.branches.iter().find(|x| x.index == b.mode).unwrap();
        let want: Vec<bool> = src.whirl.iter().map(|w| *w == Whirl::Backward).collect();
        assert_eq!(b.backward, want, "mode {}", b.mode);
    }
    assert!(p.branches.iter().any(|b| b.backward.iter().any(|&x| x)));
    assert!(p.branches.iter().any(|b| b.backward.iter().any(|&x| !x)));
    // Hidden: no panel, no banner.
    s.set_campbell_options(false, false);
    s.drawing(&mut d, &[]);
    assert!(d.campbell.is_none() && d.banner.is_none());
}

#[test]
fn the_banner_announces_a_critical_speed_exactly_inside_its_band() {
    let (model, mut s, c) = scene_with_campbell(1700.0);
    // The ghost of each excited crossing's mode.
    let ghosts = rotorscope::analysis::campbell::crossing_modes(&model, &c)
        .unwrap()
        .iter()
        .zip(&c.crossings)
        .map(|(m, x)| {
            m.as_ref()
                .map(|m| rotorscope::scene::mode_ghost(&model, m, x.branch))
        })
        .collect();
    s.set_crossing_ghosts(ghosts);
    let dofs = s.trace_dofs().to_vec();
    let first = &c.crossings[excited_crossings(&c)[0]];
    let (lo, hi) = first.band_rpm;
    // The half-power band of the linear model: ±ζ of the speed.
    assert!((hi - lo - 2.0 * first.damping_ratio * first.rpm).abs() < 1e-9 * first.rpm);
    let mut d = Drawing::default();
    let (mut inside_frames, mut passed_frames) = (0, 0);
    for k in 0..=400u64 {
        let rpm = 1300.0 + k as f64;
        s.push(&frame_at(&model, &dofs, k, rpm));
        s.drawing(&mut d, &[]);
        let inside = rpm >= lo && rpm <= hi;
        let crossing = d.banner.as_ref().filter(|b| b.crossing);
        assert_eq!(crossing.is_some(), inside, "{rpm} rpm: {:?}", d.banner);
        if let Some(b) = crossing {
            assert_eq!(b.critical, 1);
            assert!(
                b.text.starts_with("crossing critical speed 1 (1514 rpm)"),
                "{}",
                b.text
            );
            inside_frames += 1;
        }
        if rpm > hi && rpm < hi + 0.02 * first.rpm {
            let b = d.banner.as_ref().expect("a banner after the crossing");
            assert!(!b.crossing && b.text.contains("peaked at"), "{}", b.text);
            passed_frames += 1;
        }
        let marked = d
            .campbell
            .as_ref()
            .unwrap()
            .criticals
            .iter()
            .any(|m| m.active);
        assert_eq!(marked, inside, "{rpm} rpm: the marker is highlighted");
        // The mode being crossed is drawn as a ghost, and only then.
        assert_eq!(!d.ghosts.is_empty(), inside, "{rpm} rpm: the ghost");
        if inside {
            assert!(
                d.overlay
                    .iter()
                    .any(|l| l.starts_with("ghost: mode 2, forward on HP, 30.3 Hz")),
                "{:?}",
                d.overlay
            );
        }
    }
    assert!(inside_frames >= 10 && passed_frames >= 20);
}

#[cfg(feature = "render")]
mod picture {
    use super::*;
    use crate::golden::golden;
    use crate::render::render;
    use rotorscope::export::{ExportSpec, export};
    use rotorscope::solver::newmark::SpeedProfile;

    /// A run-up export through the first critical speed: its per-frame log says "1" in the
    /// crossing column exactly on the frames whose speed lies inside the band.
    #[test]
    fn a_run_up_export_logs_the_crossing_exactly_inside_its_band() {
        let model = presets::load("paper-study", &[]).unwrap();
        let dir = std::env::temp_dir().join(format!("rotorscope-crossing-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let spec = ExportSpec {
            profile: SpeedProfile::RunUp {
                from_rpm: 1300.0,
                to_rpm: 1700.0,
                duration: 4.0,
            },
            frames: 200,
            fps: 50.0,
            sim_time_per_frame: 0.02,
            settle: 0.0,
            size: [256, 144],
            out_dir: Some(dir.clone()),
            gif: None,
            mp4: None,
            scene: SceneOptions::defaults(&model, 1700.0),
            labels: false,
            info: vec![],
            cancel: None,
            mode: None,
        };
        let report = export(&model, &spec, &mut |_| {}, &mut |_| {}).unwrap();
        assert_eq!(report.frames, 200);
        let c = campbell_up_to(&model, 1700.0).unwrap();
        let (lo, hi) = c.crossings[excited_crossings(&c)[0]].band_rpm;
        let log = std::fs::read_to_string(dir.join("frames.csv")).unwrap();
        let mut lines = log.lines().filter(|l| !l.starts_with('#'));
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
        let (hp, crossing, frame) = (col("rpm_HP"), col("crossing"), col("frame"));
        let mut rows = 0;
        let mut inside = 0;
        for l in lines {
            let f: Vec<&str> = l.split(',').collect();
            let rpm: f64 = f[hp].parse().unwrap();
            let want = if rpm >= lo && rpm <= hi { "1" } else { "" };
            assert_eq!(f[crossing], want, "frame {} at {rpm} rpm", f[frame]);
            inside += usize::from(!want.is_empty());
            rows += 1;
        }
        assert_eq!(rows, 200, "one row per frame written");
        assert!(inside >= 5, "{inside} frames inside the band");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The Campbell panel and the banner at a fixed state: paper-study whirling at 25 Hz,
    /// the speed at the first critical speed.
    #[test]
    fn the_campbell_panel_renders_like_its_golden_image() {
        let (model, mut s, _) = scene_with_campbell(1700.0);
        let dofs = s.trace_dofs().to_vec();
        let n = (1.2 / (16.0 * model.integrator.dt)).ceil() as u64;
        for k in 0..n {
            s.push(&frame_at(&model, &dofs, k, 1514.0));
        }
        let mut d = Drawing::default();
        s.drawing(&mut d, &["golden".to_string()]);
        assert!(d.banner.as_ref().is_some_and(|b| b.crossing));
        let img = render(&d, [640, 360], false);
        golden("campbell-crossing-640x360", &img);
    }

    /// The Bode strip at the end of a run-up past a fixed whirl (no Campbell panel: the strip
    /// takes the whole right column).
    #[test]
    fn the_bode_strip_renders_like_its_golden_image() {
        let (_, _, d) = run_up_past_a_fixed_whirl();
        assert!(d.bode.is_some() && d.campbell.is_none());
        let img = render(&d, [640, 360], false);
        golden("bode-strip-640x360", &img);
    }
}

/// The Bode strip of a run-up: a whirl of fixed amplitude at 25 Hz seen by a run-up whose LP
/// spool passes 25 Hz at 1250 rpm HP (ωL = 1.2 ωH) peaks there, at the whirl's amplitude.
/// paper-study's scene with a Bode strip over 1000–1500 rpm, fed 5 s of a whirl of fixed
/// amplitude at 25 Hz while the speed runs up from 1000 to 1500 rpm HP (the rotors' angles
/// following it), drawn every 8 frames.
fn run_up_past_a_fixed_whirl() -> (Model, Scene, Drawing) {
    let model = presets::load("paper-study", &[]).unwrap();
    let mut o = SceneOptions::defaults(&model, 1500.0);
    o.exaggeration = Some(1000.0);
    o.bode = Some([1000.0, 1500.0]);
    let mut s = Scene::new(&model, o).unwrap();
    let dofs = s.trace_dofs().to_vec();
    let dt = model.integrator.dt;
    // HP speed 1000 → 1500 rpm over 5 s; the rotors' angles follow it.
    let rpm_at = |t: f64| 1000.0 + 100.0 * t;
    let theta = |t: f64| TAU / 60.0 * (1000.0 * t + 50.0 * t * t);
    let mut d = Drawing::default();
    let steps = 16;
    let n = (5.0 / (steps as f64 * dt)) as u64;
    for k in 0..n {
        let mut f = whirl::frame(&model, &dofs, TAU * 25.0, k, steps);
        let w = rpm_at(f.time_s) * TAU / 60.0;
        f.speed = model.rotors.iter().map(|r| r.speed_ratio * w).collect();
        let width = dofs.len() + model.rotors.len();
        for (row, t) in f.trace_time.iter().enumerate() {
            for (ri, r) in model.rotors.iter().enumerate() {
                f.trace[row * width + dofs.len() + ri] = r.speed_ratio * theta(*t);
            }
        }
        s.push(&f);
        if k % 8 == 0 || k + 1 == n {
            s.drawing(&mut d, &["golden".to_string()]);
        }
    }
    (model, s, d)
}

#[test]
fn the_bode_strip_builds_the_synchronous_amplitude_against_speed() {
    let (model, s, d) = run_up_past_a_fixed_whirl();
    let b = d.bode.as_ref().expect("a Bode strip");
    let lp = b.curves.iter().find(|c| c.label == "1x LP").unwrap();
    assert!(lp.points.len() > 50, "{} points", lp.points.len());
    let top = lp
        .points
        .iter()
        .copied()
        .fold([0.0f32, 0.0], |a, p| if p[1] > a[1] { p } else { a });
    assert!(
        (top[0] - 1250.0).abs() < 15.0,
        "the 1x LP peak at {} rpm, not 1250",
        top[0]
    );
    // The whirl's amplitude at the spectrum node (a half sine along the machine).
    let node = s.options().spectrum_node;
    let (z0, z1) = model.axial_span();
    let z = model.rotors[node.rotor].node_z[node.node];
    let want = whirl::A * (std::f64::consts::PI * (z - z0) / (z1 - z0)).sin() * 1e6;
    assert!(
        (top[1] as f64 - want).abs() < 0.03 * want,
        "peak {} µm, the whirl's {want} µm",
        top[1]
    );
}
