//! A real window: the viewer binary under X (the `DISPLAY` given, else an Xvfb this test
//! starts), run for a number of frames; its last frame, read from the window's surface, has
//! the window's size, is not blank, shows the rotor, and matches coarse regions of the same
//! frame rendered offscreen. Without a display the viewer says so and points at `render`.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]
#![cfg(feature = "gui")]

use std::path::PathBuf;
use std::process::{Child, Command};

struct Display {
    name: String,
    server: Option<Child>,
}

impl Display {
    /// The binary, to run on this display (with a private runtime directory, never on
    /// Wayland).
    fn viewer(&self) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_rotorscope"));
        c.env("DISPLAY", &self.name)
            .env("XDG_RUNTIME_DIR", runtime_dir())
            .env_remove("WAYLAND_DISPLAY");
        c
    }
}

impl Drop for Display {
    fn drop(&mut self) {
        if let Some(s) = &mut self.server {
            let _ = s.kill();
            let _ = s.wait();
        }
    }
}

fn display() -> Display {
    if let Some(d) = std::env::var_os("DISPLAY").filter(|d| !d.is_empty()) {
        return Display {
            name: d.to_string_lossy().into_owned(),
            server: None,
        };
    }
    // Xvfb picks a free display itself (it checks the lock files, which a stale socket left
    // by a killed server does not fool) and writes its number on stdout (-displayfd 1).
    let mut server = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "1280x800x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap_or_else(|e| {
            panic!("this test needs a display or Xvfb (apt-get install xvfb; .ci/setup does): {e}")
        });
    let mut line = String::new();
    {
        use std::io::BufRead;
        let out = server.stdout.take().expect("Xvfb's stdout");
        std::io::BufReader::new(out)
            .read_line(&mut line)
            .expect("Xvfb says its display");
    }
    let n: u32 = line
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("Xvfb said {line:?}"));
    let name = format!(":{n}");
    Display {
        name,
        server: Some(server),
    }
}

fn runtime_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotorscope-xdg-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    d
}

/// Runs `view ARGS --last-frame …` on `d` in a folder of its own (`name`), requires it to
/// succeed, and returns its standard output and its last frame (the folder is removed).
fn last_frame(d: &Display, name: &str, args: &[&str]) -> (String, image::RgbaImage) {
    let dir = std::env::temp_dir().join(format!("rotorscope-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let last = dir.join("last.png");
    let out = d
        .viewer()
        .arg("view")
        .args(args)
        .arg("--last-frame")
        .arg(&last)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "viewer failed:\n{stdout}\n{stderr}");
    let shot = image::open(&last).unwrap().to_rgba8();
    let _ = std::fs::remove_dir_all(&dir);
    (stdout, shot)
}

/// Mean colour of each cell of a `nx × ny` grid.
fn cells(img: &image::RgbaImage, nx: u32, ny: u32) -> Vec<[f64; 3]> {
    let (w, h) = img.dimensions();
    let mut out = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (x0, x1, y0, y1) = (i * w / nx, (i + 1) * w / nx, j * h / ny, (j + 1) * h / ny);
            let mut s = [0.0; 3];
            for y in y0..y1 {
                for x in x0..x1 {
                    let p = img.get_pixel(x, y);
                    for c in 0..3 {
                        s[c] += p[c] as f64;
                    }
                }
            }
            let n = ((x1 - x0) * (y1 - y0)) as f64;
            out.push([s[0] / n, s[1] / n, s[2] / n]);
        }
    }
    out
}

#[test]
fn the_viewer_window_shows_the_rotor_like_the_headless_renderer() {
    let d = display();
    let dir = std::env::temp_dir().join(format!("rotorscope-window-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let last = dir.join("last.png");
    let out = d
        .viewer()
        .args([
            "view",
            "--size",
            "960x600",
            "--exit-after",
            "30",
            "--last-frame",
        ])
        .arg(&last)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "viewer failed:\n{stdout}\n{stderr}");
    assert!(stderr.contains("adapter:"), "{stderr}");
    assert!(
        stdout.contains("window's surface"),
        "the last frame must be read from the window's surface; wgpu's GL backend cannot read \
         a surface back, Vulkan (lavapipe: apt-get install mesa-vulkan-drivers libvulkan1, \
         as .ci/setup does) can: {stdout}"
    );
    let shot = image::open(&last).unwrap().to_rgba8();
    assert_eq!(shot.dimensions(), (960, 600));
    let twin = image::open(last.with_extension("offscreen.png"))
        .unwrap()
        .to_rgba8();
    assert_eq!(twin.dimensions(), (960, 600));
    // Not blank: many colours.
    let mut colours = std::collections::HashSet::new();
    for p in shot.pixels() {
        colours.insert([p[0] >> 3, p[1] >> 3, p[2] >> 3]);
    }
    assert!(colours.len() > 200, "only {} colours", colours.len());
    // The rotor: LP-blue pixels right of the controls panel.
    let blue = shot
        .enumerate_pixels()
        .filter(|(x, _, p)| *x > 320 && p[2] > 150 && p[2] as i32 > p[0] as i32 + 60)
        .count();
    assert!(blue > 2000, "{blue} LP-blue pixels");
    // The window and the offscreen renderer agree region by region.
    let (a, b) = (cells(&shot, 12, 8), cells(&twin, 12, 8));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    assert!(worst < 6.0, "a region differs by {worst} levels");
    // The controls panel reached the window copied from its cached layer (drawn again only
    // when it changes), and reads there as the twin, drawn whole, has it: pixel for pixel
    // (0 levels measured on lavapipe; 1 allowed).
    let line = stdout
        .lines()
        .find(|l| l.starts_with("controls panel: drawn"))
        .unwrap_or_else(|| panic!("no panel line: {stdout}"));
    let n: Vec<u64> = line
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert!(n.len() == 4 && n[0] >= 1 && n[0] < n[1], "{line}");
    // So did the picture's still panels (grids, axes, the Campbell panel): the frames
    // started from their backdrop, drawn again only when they change, where the twin draws
    // them whole; the picture reads the same, pixel for pixel.
    assert!(n[2] >= 1 && n[2] < n[3], "{line}");
    // And the last frame, compared below, is one of those: started from the backdrop's copy,
    // with the controls panel copied in from its layer (not drawn whole, as the frame the
    // Campbell diagram arrives in is).
    assert!(
        stdout.contains(
            "the last frame: started from the still panels' copy, the controls panel copied \
             from its layer"
        ),
        "{stdout}"
    );
    let (mut panel_worst, mut picture_worst) = (0, 0);
    for (x, y, p) in shot.enumerate_pixels() {
        let q = twin.get_pixel(x, y);
        let d = (0..3)
            .map(|c| (p[c] as i32 - q[c] as i32).abs())
            .max()
            .unwrap_or(0);
        if x < 290 {
            panel_worst = panel_worst.max(d);
        } else if x > 310 {
            picture_worst = picture_worst.max(d);
        }
    }
    assert!(
        panel_worst <= 1,
        "the controls panel differs by {panel_worst} levels"
    );
    assert!(
        picture_worst <= 1,
        "the picture differs by {picture_worst} levels"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_a_display_the_viewer_says_so_and_points_at_render() {
    let out = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(["view", "--exit-after", "1"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("cannot open a window") && stderr.contains("rotorscope render"),
        "{stderr}"
    );
}

#[test]
fn ctrl_c_closes_the_viewer_cleanly_and_exits_130() {
    use std::io::{BufRead, BufReader};
    let d = display();
    let mut child = d
        .viewer()
        .args(["view", "--size", "640x400"])
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::sync_channel::<String>(1000);
    std::thread::Builder::new()
        .name("viewer stderr".into())
        .spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        })
        .unwrap();
    let mut seen = Vec::new();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while !seen.iter().any(|l: &String| l.contains("adapter:")) {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) => seen.push(l),
            Err(_) => {
                let _ = child.kill();
                panic!("the viewer never opened: {seen:?}");
            }
        }
    }
    // Let it draw, then Ctrl-C.
    std::thread::sleep(std::time::Duration::from_secs(2));
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if std::time::Instant::now() > deadline + std::time::Duration::from_secs(30) {
            let _ = child.kill();
            panic!("the viewer did not close after Ctrl-C");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    seen.extend(rx.try_iter());
    let text = seen.join("\n");
    assert_eq!(status.code(), Some(130), "{text}");
    let closed = text
        .lines()
        .find_map(|l| l.split("the viewer closed after ").nth(1))
        .unwrap_or_else(|| panic!("says what was interrupted: {text}"));
    let frames: u64 = closed
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(frames > 0, "{text}");
    assert!(text.contains("interrupted"), "{text}");
    assert!(!text.contains("panicked"), "{text}");
}

/// Started at paper-study's first critical speed, the viewer shows the crossing banner (in
/// its log and in the window's last frame) and the Campbell panel on screen at 1280×720.
#[test]
fn at_a_critical_speed_the_viewer_shows_the_banner_and_the_campbell_panel() {
    let d = display();
    let (stdout, shot) = last_frame(
        &d,
        "crossing",
        &["--rpm", "1514", "--size", "1280x720", "--exit-after", "20"],
    );
    assert!(
        stdout.contains("banner: crossing critical speed 1 (1514 rpm)"),
        "{stdout}"
    );
    assert_eq!(shot.dimensions(), (1280, 720));
    // Amber (the banner's box, the critical-speed markers) and the 1x LP line's blue.
    let amber = |p: &image::Rgba<u8>| p[0] > 235 && (200..=245).contains(&p[1]) && p[2] < 170;
    let line_blue = |p: &image::Rgba<u8>| p[2] > 230 && p[0] < 190 && p[0] > 120 && p[1] > 170;
    let count = |x0: u32, y0: u32, x1: u32, y1: u32, f: &dyn Fn(&image::Rgba<u8>) -> bool| {
        shot.enumerate_pixels()
            .filter(|(x, y, p)| *x >= x0 && *x < x1 && *y >= y0 && *y < y1 && f(p))
            .count()
    };
    // The scene area is right of the control panel; the Campbell panel takes the right 30%
    // of it above the strip of orbits and spectrum (which starts below y = 400).
    let banner = count(300, 300, 990, 470, &amber);
    assert!(banner > 3000, "{banner} amber banner pixels");
    let markers = count(990, 0, 1280, 470, &amber);
    let blue = count(990, 0, 1280, 470, &line_blue);
    assert!(
        markers > 30,
        "{markers} amber marker pixels in the Campbell panel"
    );
    assert!(
        blue > 150,
        "{blue} pixels of the 1x LP line in the Campbell panel"
    );
}

/// Started at its default pace (50× slow motion after the start-up run as fast as possible),
/// the viewer's spectrum panel shows its line within its first 60 frames: the frames the
/// simulation dropped while it ran ahead of the window keep their samples (the stream holds
/// back the scene's whole history), so the spectrum's window is full when the slow pace begins.
/// (A release build showed "filling the window…" for about a minute in two runs of three: at
/// 50× a 1 s window takes 50 s. This test's build steps slower and drops fewer frames; the
/// stall itself is forced in `physics::sim::after_a_long_stall_the_next_frame_refills_…`.)
#[test]
fn at_its_default_pace_the_viewer_shows_the_spectrum_from_its_first_frames() {
    let d = display();
    let (stdout, shot) = last_frame(
        &d,
        "spectrum",
        &["--size", "1280x720", "--exit-after", "60"],
    );
    let (w, h) = shot.dimensions();
    // The spectrum's line (linear [0.45, 0.90, 0.95], sRGB about (177, 243, 249)) in the
    // lower part of the spectrum panel, bottom right; no other drawing there has that colour.
    let cyan = shot
        .enumerate_pixels()
        .filter(|(x, y, p)| {
            *x >= w * 72 / 100
                && *y >= h * 3 / 4
                && (150..=210).contains(&p[0])
                && p[1] > 225
                && p[2] > 230
        })
        .count();
    assert!(cyan > 300, "{cyan} pixels of the spectrum's line\n{stdout}");
}

/// `view --mode 2` animates paper-study's mode 2 alone (the simulation waits), and the exit
/// report says so; `--mode 0` is refused.
#[test]
fn the_viewer_animates_a_mode_alone() {
    let d = display();
    let (stdout, _) = last_frame(
        &d,
        "mode",
        &["--mode", "2", "--size", "960x600", "--exit-after", "10"],
    );
    assert!(
        stdout.contains("animated alone: mode 2, forward on HP, 30.3 Hz"),
        "{stdout}"
    );
    let bad = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(["view", "--mode", "0"])
        .env("DISPLAY", &d.name)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--mode 0: give a mode number"));
}

/// `view --bench 1 --json` reports where its frames went: every stage of a redraw, the
/// rasteriser apart from the hand-over to X, and stages that add up to the measured frame
/// period (1000 / fps ms) — the table docs/performance.md quotes.
#[test]
fn the_viewer_bench_reports_where_a_frame_goes() {
    let d = display();
    let out = d
        .viewer()
        .args(["view", "--size", "640x400", "--bench", "1", "--json"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "viewer failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&stdout[stdout.find('{').unwrap()..]).unwrap();
    let fps = v["fps"].as_f64().unwrap();
    // The frames dropped at the chosen pace and those skipped while the start-up ran ahead
    // are reported apart (`bench --viewer` reads the first).
    for k in ["dropped", "dropped_settling"] {
        assert!(v[k].as_u64().is_some(), "no {k} in {v}");
    }
    let p = &v["profile"];
    assert!(p["frames"].as_u64().unwrap() > 5, "{p}");
    let stages = [
        "drain",
        "scene",
        "ui",
        "tessellate",
        "acquire",
        "encode",
        "raster",
        "present",
        "between",
    ];
    let mut total = 0.0;
    for s in stages {
        let ms = p[format!("{s}_ms")]
            .as_f64()
            .unwrap_or_else(|| panic!("no {s}_ms in {p}"));
        assert!(ms.is_finite() && ms >= 0.0, "{s}: {ms}");
        total += ms;
    }
    // Under --bench the redraw waits for the device before presenting: the software
    // rasteriser's time shows in its own row.
    assert!(p["raster_ms"].as_f64().unwrap() > 0.0, "{p}");
    let period = 1000.0 / fps;
    assert!(
        (total - period).abs() <= 0.1 * period,
        "stages add up to {total:.2} ms, the frame period is {period:.2} ms: {p}"
    );
}
