//! The renderer on the software adapter: every shader validates with naga; a fixed state
//! renders like its committed golden image within a measured tolerance
//! (`ROTORSCOPE_UPDATE_GOLDEN=1` rewrites the goldens; a failure leaves the new image and a
//! diff image in `target/golden-failures/`); the export writes N whole frames of the right
//! size that are not blank and change where the rotor moves, and a GIF of N frames; frames
//! that start from the still panels' backdrop are those drawn whole, to the pixel.

use crate::common;

use std::f64::consts::TAU;
use std::path::Path;

use crate::campbell::{frame_at, scene_with_campbell};
use crate::golden::golden;
use common::whirl;
use image::RgbaImage;
use rotorscope::export::{ExportSpec, Progress, export};
use rotorscope::model::presets;
use rotorscope::render::{BACKGROUND, SHADERS};
use rotorscope::render::{BackdropStats, Headless};
use rotorscope::scene::{Drawing, Scene, SceneOptions};
use rotorscope::solver::newmark::SpeedProfile;

#[test]
fn every_shader_validates_with_naga() {
    for (name, src) in SHADERS {
        let module = naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
        assert!(
            module.entry_points.iter().any(|e| e.name == "vs_main")
                && module.entry_points.iter().any(|e| e.name == "fs_main"),
            "{name}: vs_main and fs_main"
        );
    }
}

#[test]
fn shader_files_on_disk_are_the_embedded_ones() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    on_disk.sort();
    let mut embedded: Vec<String> = SHADERS.iter().map(|(n, _)| n.to_string()).collect();
    embedded.sort();
    assert_eq!(
        on_disk, embedded,
        "every shaders/*.wgsl is embedded and tested"
    );
}

/// A fixed state: paper-study whirling forward at 25 Hz, 1.2 s of history, exaggeration 1000.
fn fixed_drawing(labels: bool) -> Drawing {
    let model = presets::load("paper-study", &[]).unwrap();
    let mut o = SceneOptions::defaults(&model, 1530.0);
    o.exaggeration = Some(1000.0);
    let mut s = Scene::new(&model, o).unwrap();
    let dofs = s.trace_dofs().to_vec();
    let n = (1.2 / (16.0 * model.integrator.dt)).ceil() as u64;
    for k in 0..n {
        s.push(&whirl::frame(&model, &dofs, TAU * 25.0, k, 16));
    }
    let mut d = Drawing::default();
    s.drawing(
        &mut d,
        &[if labels { "teaching labels" } else { "golden" }.to_string()],
    );
    // Squash the orbits into ellipses leaning one way, so that a mirrored or rotated axis
    // shows in the picture.
    for p in &mut d.orbits {
        for q in p.points.iter_mut().chain(p.markers.iter_mut()) {
            *q = [q[0], 0.5 * q[1] + 0.3 * q[0]];
        }
    }
    d
}

pub(crate) fn render(d: &Drawing, size: [u32; 2], labels: bool) -> RgbaImage {
    let mut h = Headless::new(size).expect("a software adapter (see README: Mesa)");
    eprintln!("adapter: {}", h.gpu.summary);
    h.renderer.style.labels = labels;
    let mut rgba = Vec::new();
    h.render(d, &mut rgba).unwrap();
    RgbaImage::from_raw(size[0], size[1], rgba).unwrap()
}

#[test]
fn a_fixed_state_renders_like_its_golden_image() {
    let img = render(&fixed_drawing(false), [480, 270], false);
    golden("fixed-state-480x270", &img);
}

/// The export hands its writers each frame in its readback buffer, still mapped, where the
/// rows need no padding (and a copy where they do); the buffers go back to the renderer when
/// the frames are dropped. Two drawings alternate, two frames in flight as in the export,
/// each frame held a while as the writers hold them, for more frames than there are
/// buffers: every frame must be its own drawing's picture as read into a copy.
#[test]
fn frames_handed_over_in_their_readback_buffers_are_the_pictures_read_into_a_copy() {
    let d0 = fixed_drawing(false);
    let mut d1 = fixed_drawing(false);
    for p in &mut d1.orbits {
        for q in &mut p.points {
            *q = [-q[1], q[0]];
        }
    }
    // 640 px rows are 2 560 bytes, a multiple of 256 (handed over); 600 px rows are not.
    for size in [[640, 360], [600, 338]] {
        let mut h = Headless::new(size).expect("a software adapter");
        let (mut c0, mut c1) = (Vec::new(), Vec::new());
        h.render(&d0, &mut c0).unwrap();
        h.render(&d1, &mut c1).unwrap();
        assert_ne!(c0, c1, "the two drawings must differ");
        let mut held = std::collections::VecDeque::new();
        let frames = 20;
        for k in 0..=frames {
            if k < frames {
                h.submit(if k % 2 == 0 { &d0 } else { &d1 }).unwrap();
            }
            if k == 0 {
                continue;
            }
            let f = h.read_oldest_pixels().unwrap().expect("a frame in flight");
            let want = if (k - 1) % 2 == 0 { &c0 } else { &c1 };
            assert!(
                f[..] == want[..],
                "{size:?}: frame {} is not its drawing's picture",
                k - 1
            );
            held.push_back(f);
            if held.len() > 5 {
                held.pop_front();
            }
        }
        assert!(h.read_oldest_pixels().unwrap().is_none());
    }
}

#[test]
fn teaching_labels_render_like_their_golden_image() {
    let img = render(&fixed_drawing(true), [640, 360], true);
    golden("teaching-labels-640x360", &img);
}

fn background_srgb() -> [u8; 3] {
    let enc = |x: f64| {
        let v = if x <= 0.0031308 {
            12.92 * x
        } else {
            1.055 * x.powf(1.0 / 2.4) - 0.055
        };
        (v * 255.0).round() as u8
    };
    [enc(BACKGROUND[0]), enc(BACKGROUND[1]), enc(BACKGROUND[2])]
}

#[test]
fn export_writes_whole_frames_that_change_where_the_rotor_moves() {
    let model = presets::load("paper-study", &[]).unwrap();
    let dir = std::env::temp_dir().join(format!("rotorscope-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let gif = dir.join("orbit.gif");
    let spec = ExportSpec {
        profile: SpeedProfile::Constant { rpm: 1530.0 },
        frames: 5,
        fps: 30.0,
        sim_time_per_frame: 2e-3,
        settle: 0.3,
        size: [320, 200],
        out_dir: Some(dir.clone()),
        gif: Some(gif.clone()),
        mp4: None,
        scene: SceneOptions::defaults(&model, 1530.0),
        labels: false,
        info: vec![],
        cancel: None,
        mode: None,
    };
    let mut seen = Vec::new();
    let report = export(
        &model,
        &spec,
        &mut |p| {
            if let Progress::Written(n) = p {
                seen.push(n)
            }
        },
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(report.frames, 5);
    assert_eq!(seen, vec![1, 2, 3, 4, 5]);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(
        names,
        vec![
            "frame_00001.png",
            "frame_00002.png",
            "frame_00003.png",
            "frame_00004.png",
            "frame_00005.png",
            "frames.csv",
            "orbit.gif"
        ],
        "whole frames only, no temporaries"
    );
    let bg = background_srgb();
    let frames: Vec<RgbaImage> = (1..=5)
        .map(|i| {
            image::open(dir.join(format!("frame_{i:05}.png")))
                .unwrap()
                .to_rgba8()
        })
        .collect();
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.dimensions(), (320, 200), "frame {}", i + 1);
        let lit = f
            .pixels()
            .filter(|p| (0..3).any(|c| p[c].abs_diff(bg[c]) > 12))
            .count();
        assert!(
            lit > 320 * 200 / 10,
            "frame {} is nearly blank: {lit} pixels differ from the background",
            i + 1
        );
        let colours: std::collections::HashSet<[u8; 3]> = f
            .pixels()
            .map(|p| [p[0] >> 3, p[1] >> 3, p[2] >> 3])
            .collect();
        assert!(
            colours.len() > 100,
            "frame {}: {} colours",
            i + 1,
            colours.len()
        );
    }
    // The 3D view (top 58%) changes from frame to frame: the shafts spin and whirl.
    for w in frames.windows(2) {
        let changed = (0..320)
            .flat_map(|x| (0..110).map(move |y| (x, y)))
            .filter(|&(x, y)| {
                let (a, b) = (w[0].get_pixel(x, y), w[1].get_pixel(x, y));
                (0..3).any(|c| a[c].abs_diff(b[c]) > 8)
            })
            .count();
        assert!(changed > 50, "only {changed} pixels of the 3D view changed");
    }
    // The GIF has the same frames, at half size.
    use image::AnimationDecoder;
    let dec = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(&gif).unwrap(),
    ))
    .unwrap();
    let gif_frames = dec.into_frames().collect_frames().unwrap();
    assert_eq!(gif_frames.len(), 5);
    assert_eq!(gif_frames[0].buffer().dimensions(), (160, 100));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The MP4 an export writes decodes back (demuxed with `mp4`, decoded with OpenH264) to as
/// many frames as were written, of the export's size, and looks like the PNG frames.
#[test]
fn the_mp4_export_decodes_back_to_its_frames() {
    let model = presets::load("paper-study", &[]).unwrap();
    let dir = std::env::temp_dir().join(format!("rotorscope-mp4-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mp4_path = dir.join("orbit.mp4");
    let spec = ExportSpec {
        profile: SpeedProfile::Constant { rpm: 1530.0 },
        frames: 12,
        fps: 30.0,
        sim_time_per_frame: 2e-3,
        settle: 0.3,
        size: [320, 180],
        out_dir: Some(dir.clone()),
        gif: None,
        mp4: Some(mp4_path.clone()),
        scene: SceneOptions::defaults(&model, 1530.0),
        labels: false,
        info: vec![],
        cancel: None,
        mode: None,
    };
    let report = export(&model, &spec, &mut |_| {}, &mut |_| {}).unwrap();
    // The frame profile accounts for the main thread's time without counting any twice:
    // its stages fit in the wall time after the first frame. Frame k is read while frame
    // k + 1 is drawn, so the window from the first frame's hand-off to the last frame's read
    // holds 10 frames of every stage (recorded: 3..12, read: 2..11).
    let p = report.profile;
    assert_eq!(p.frames, 10);
    let stages = p.stages();
    assert!(
        stages.iter().all(|(_, ms)| ms.is_finite() && *ms >= 0.0),
        "{p:?}"
    );
    let main_s: f64 = stages.iter().map(|(_, ms)| ms).sum::<f64>() * 1e-3 * p.frames as f64;
    let steady_s = report.seconds - report.first_frame_seconds;
    assert!(
        main_s <= steady_s + 1e-4,
        "{main_s} s of stages in {steady_s} s: {p:?}"
    );
    assert!(p.raster_ms + p.encode_ms > 0.0, "{p:?}");
    assert!(
        p.png_ms.is_some_and(|ms| ms > 0.0),
        "PNGs were written: {p:?}"
    );
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    let bytes = std::fs::read(&mp4_path).unwrap();
    let size = bytes.len() as u64;
    let mut reader = mp4::Mp4Reader::read_header(std::io::Cursor::new(bytes), size).unwrap();
    let (&id, track) = reader.tracks().iter().next().unwrap();
    assert_eq!((track.width(), track.height()), (320, 180));
    let n = reader.sample_count(id).unwrap();
    assert_eq!(n, 12, "one sample per frame");
    // Decode: the parameter sets, then each sample's NAL units with start codes.
    let mut dec = openh264::decoder::Decoder::new().unwrap();
    let sps = track.sequence_parameter_set().unwrap().to_vec();
    let pps = track.picture_parameter_set().unwrap().to_vec();
    let annexb = |nal: &[u8]| [&[0u8, 0, 0, 1][..], nal].concat();
    let _ = dec.decode(&annexb(&sps));
    let _ = dec.decode(&annexb(&pps));
    let mut decoded = 0;
    let mut last = Vec::new();
    for i in 1..=n {
        let s = reader.read_sample(id, i).unwrap().unwrap();
        let mut b = &s.bytes[..];
        let mut stream = Vec::new();
        while b.len() >= 4 {
            let len = u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize;
            stream.extend(annexb(&b[4..4 + len]));
            b = &b[4 + len..];
        }
        if let Some(yuv) = dec.decode(&stream).unwrap() {
            use openh264::formats::YUVSource;
            assert_eq!(yuv.dimensions(), (320, 180));
            last = vec![0u8; 320 * 180 * 3];
            yuv.write_rgb8(&mut last);
            decoded += 1;
        }
    }
    decoded += dec.flush_remaining().map(|v| v.len()).unwrap_or(0);
    assert_eq!(decoded, 12, "every frame decodes");
    // The last decoded frame is the last PNG, up to compression.
    let png = image::open(dir.join("frame_00012.png")).unwrap().to_rgb8();
    let diff: f64 = png
        .as_raw()
        .iter()
        .zip(&last)
        .map(|(a, b)| (*a as f64 - *b as f64).abs())
        .sum::<f64>()
        / last.len().max(1) as f64;
    assert!(diff < 6.0, "mean difference {diff:.2} levels from the PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Renders the drawings `frames` gives, one after another, with the still panels kept in a
/// backdrop and drawn whole, and checks that every frame is the same to the pixel; returns
/// the backdrop's counts.
fn backdrop_changes_nothing(
    mut s: Scene,
    frames: impl Fn(u64) -> rotorscope::sim::Frame,
    n: u64,
) -> BackdropStats {
    let size = [640, 360];
    let mut kept = Headless::new(size).expect("a software adapter");
    let mut whole = Headless::new(size).expect("a software adapter");
    whole.backdrop = false;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut d = Drawing::default();
    for k in 0..n {
        let f = frames(k);
        s.push(&f);
        s.drawing(&mut d, &["backdrop".to_string()]);
        kept.render(&d, &mut a).unwrap();
        whole.render(&d, &mut b).unwrap();
        let differ = a
            .chunks_exact(4)
            .zip(b.chunks_exact(4))
            .filter(|(p, q)| p != q)
            .count();
        assert_eq!(
            differ, 0,
            "frame {k}: {differ} pixels differ from the frame drawn whole"
        );
    }
    assert_eq!(whole.renderer.backdrop_stats().drawn, 0);
    kept.renderer.backdrop_stats()
}

#[test]
fn the_backdrop_changes_nothing_in_the_picture_and_is_reused_at_a_constant_speed() {
    // At a constant speed the still panels are drawn once and copied into the later frames.
    let (model, s, _) = scene_with_campbell(3000.0);
    let dofs = s.trace_dofs().to_vec();
    let st = backdrop_changes_nothing(s, |k| frame_at(&model, &dofs, 40 + k, 1530.0), 6);
    assert!(st.drawn >= 1 && st.reused >= 3, "{st:?}");
    assert_eq!(st.drawn + st.reused + st.whole, 6, "{st:?}");

    // The waterfall goes under the excitation lines: those are live there.
    let model = presets::load("paper-study", &[]).unwrap();
    let mut o = SceneOptions::defaults(&model, 3000.0);
    o.exaggeration = Some(1000.0);
    o.waterfall = true;
    let s = Scene::new(&model, o).unwrap();
    let dofs = s.trace_dofs().to_vec();
    let st = backdrop_changes_nothing(s, |k| frame_at(&model, &dofs, 40 + k, 1530.0), 5);
    assert!(st.reused >= 2, "{st:?}");

    // In a run-up the Campbell panel's current speed moves: every frame is drawn whole.
    let (model, s, _) = scene_with_campbell(3000.0);
    let dofs = s.trace_dofs().to_vec();
    let st = backdrop_changes_nothing(
        s,
        |k| frame_at(&model, &dofs, 40 + k, 1200.0 + 150.0 * k as f64),
        4,
    );
    assert_eq!((st.drawn, st.reused, st.whole), (0, 0, 4), "{st:?}");
}
