//! Golden images: a picture is compared with its committed reference within a measured
//! tolerance; `ROTORSCOPE_UPDATE_GOLDEN=1` rewrites the references, a failure leaves the new
//! image and a diff image in `target/golden-failures/`.

use std::path::{Path, PathBuf};

use image::RgbaImage;

/// Pixels whose largest channel difference exceeds this count as different.
const CHANNEL_TOLERANCE: u8 = 48;
/// Share of pixels allowed to differ. Lavapipe (Vulkan) and llvmpipe (GL) rasterise edges
/// differently; see docs/performance.md for the measured difference between the two.
const ALLOWED_SHARE: f64 = 0.005;

/// Compares `img` with `tests/golden/NAME.png`.
pub(crate) fn golden(name: &str, img: &RgbaImage) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("tests/golden").join(format!("{name}.png"));
    if std::env::var_os("ROTORSCOPE_UPDATE_GOLDEN").is_some() {
        img.save(&path).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let fail_dir: PathBuf = root.join("target/golden-failures");
    let keep = |why: String| -> ! {
        std::fs::create_dir_all(&fail_dir).unwrap();
        let new = fail_dir.join(format!("{name}.png"));
        img.save(&new).unwrap();
        panic!("{why}; the new image is {}", new.display());
    };
    let Ok(want) = image::open(&path) else {
        keep(format!(
            "no golden image {}: run with ROTORSCOPE_UPDATE_GOLDEN=1",
            path.display()
        ));
    };
    let want = want.to_rgba8();
    if want.dimensions() != img.dimensions() {
        keep(format!(
            "size {:?} differs from the golden's {:?}",
            img.dimensions(),
            want.dimensions()
        ));
    }
    let mut diff = RgbaImage::new(img.width(), img.height());
    let mut differing = 0usize;
    let mut worst = 0u8;
    for (x, y, p) in img.enumerate_pixels() {
        let q = want.get_pixel(x, y);
        let d = (0..3).map(|c| p[c].abs_diff(q[c])).max().unwrap();
        worst = worst.max(d);
        if d > CHANNEL_TOLERANCE {
            differing += 1;
            diff.put_pixel(x, y, image::Rgba([255, 0, 0, 255]));
        } else {
            let g = p[1] / 3;
            diff.put_pixel(x, y, image::Rgba([g, g, g, 255]));
        }
    }
    let share = differing as f64 / (img.width() * img.height()) as f64;
    eprintln!(
        "{name}: {differing} pixels ({:.3}%) differ by more than {CHANNEL_TOLERANCE}; largest \
         difference {worst}",
        100.0 * share
    );
    if share > ALLOWED_SHARE {
        std::fs::create_dir_all(&fail_dir).unwrap();
        diff.save(fail_dir.join(format!("{name}.diff.png")))
            .unwrap();
        keep(format!(
            "{name}: {:.3}% of pixels differ (allowed {:.1}%); diff image in {}",
            100.0 * share,
            100.0 * ALLOWED_SHARE,
            fail_dir.display()
        ));
    }
}
