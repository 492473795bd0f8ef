//! Headless rendering: an offscreen target read back to RGBA (rows padded to 256 bytes for
//! the copy, unpadded on the way out), and the export of a run to a PNG sequence and an
//! animated GIF.
//!
//! The simulation thread streams frames losslessly (it waits for the export, so an export
//! is deterministic); the main thread renders and reads back; PNG encoding runs on writer
//! threads in parallel (fast compression) and the GIF on its own thread. Every PNG is
//! written to a temporary name and renamed, so a failed run leaves whole frames only.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender, bounded};

use super::gpu::{Gpu, GpuError};
use super::{Camera, Layout, Overlay, Rect, Renderer, Target};
use crate::model::Model;
use crate::scene::{Drawing, Scene, SceneError, SceneOptions};
use crate::sim::{Delivery, Pace, SimConfig, SimError, SimMessage, spawn};
use crate::solver::newmark::{SolverError, SpeedProfile};

/// The offscreen colour format (sRGB, like a window's).
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// Why a render or an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// No device.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// Bad scene options.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The simulation could not start.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The simulation failed during the export.
    #[error("the simulation failed after {written} frames were written: {source}")]
    Solver {
        /// Frames written before the failure (they are kept).
        written: u64,
        /// The solver's error.
        source: SolverError,
    },
    /// Reading the frame back failed.
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An image could not be encoded.
    #[error("cannot encode {path}: {source}")]
    Image {
        /// The file.
        path: PathBuf,
        /// Why.
        source: image::ImageError,
    },
    /// Bad request.
    #[error("{0}")]
    Invalid(String),
}

/// An offscreen colour target and its readback buffer.
pub struct Offscreen {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    buffer: wgpu::Buffer,
    size: [u32; 2],
    padded_row: u32,
    format: wgpu::TextureFormat,
}

impl Offscreen {
    /// A `w × h` target of [`FORMAT`].
    pub fn new(device: &wgpu::Device, size: [u32; 2]) -> Self {
        Self::with_format(device, size, FORMAT)
    }

    /// A `w × h` target of `format` (an 8-bit RGBA or BGRA format).
    pub fn with_format(device: &wgpu::Device, size: [u32; 2], format: wgpu::TextureFormat) -> Self {
        let [w, h] = size;
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("offscreen"),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let padded_row = (4 * w).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded_row as u64 * h as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Self {
            texture,
            view,
            buffer,
            size,
            padded_row,
            format,
        }
    }

    /// The target's view.
    pub fn view(&self) -> &wgpu::TextureView {
        &self.view
    }

    /// Size, px.
    pub fn size(&self) -> [u32; 2] {
        self.size
    }

    /// Bytes per row in the readback buffer (a multiple of 256).
    pub fn padded_row(&self) -> u32 {
        self.padded_row
    }

    /// Records the copy of the target into the readback buffer.
    pub fn copy(&self, encoder: &mut wgpu::CommandEncoder) {
        self.copy_from(encoder, &self.texture);
    }

    /// Records the copy of another texture of the same size and format (a window's surface
    /// texture) into the readback buffer.
    pub fn copy_from(&self, encoder: &mut wgpu::CommandEncoder, texture: &wgpu::Texture) {
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: Some(self.size[1]),
                },
            },
            wgpu::Extent3d {
                width: self.size[0],
                height: self.size[1],
                depth_or_array_layers: 1,
            },
        );
    }

    /// Maps the readback buffer and copies the unpadded rows into `out` as RGBA.
    pub fn read(&self, device: &wgpu::Device, out: &mut Vec<u8>) -> Result<(), ExportError> {
        let slice = self.buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| ExportError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| ExportError::Readback(e.to_string()))?
            .map_err(|e| ExportError::Readback(e.to_string()))?;
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| ExportError::Readback(e.to_string()))?;
            let row = 4 * self.size[0] as usize;
            out.clear();
            out.reserve(row * self.size[1] as usize);
            for chunk in data.chunks(self.padded_row as usize) {
                out.extend_from_slice(&chunk[..row]);
            }
        }
        if matches!(
            self.format,
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        ) {
            for px in out.chunks_exact_mut(4) {
                px.swap(0, 2);
            }
        }
        self.buffer.unmap();
        Ok(())
    }
}

/// A renderer drawing into an offscreen target, with its own egui context for the text.
pub struct Headless {
    /// The device.
    pub gpu: Gpu,
    /// The renderer.
    pub renderer: Renderer,
    /// The camera.
    pub camera: Camera,
    target: Offscreen,
    ctx: egui::Context,
}

impl Headless {
    /// A headless renderer of `size` px on the best adapter.
    pub fn new(size: [u32; 2]) -> Result<Self, ExportError> {
        if size[0] == 0 || size[1] == 0 || size[0] > 8192 || size[1] > 8192 {
            return Err(ExportError::Invalid(format!(
                "size {}x{}: width and height must be 1 to 8192 px",
                size[0], size[1]
            )));
        }
        let gpu = Gpu::headless()?;
        let renderer = Renderer::new(&gpu.device, FORMAT);
        let target = Offscreen::new(&gpu.device, size);
        let ctx = egui::Context::default();
        Ok(Self {
            gpu,
            renderer,
            camera: Camera::default(),
            target,
            ctx,
        })
    }

    /// Size, px.
    pub fn size(&self) -> [u32; 2] {
        self.target.size()
    }

    /// Renders `drawing` and reads it back into `rgba` (`w·h·4` bytes, rows top to bottom).
    pub fn render(&mut self, drawing: &Drawing, rgba: &mut Vec<u8>) -> Result<(), ExportError> {
        let [w, h] = self.target.size();
        // Text scales with the picture: 1 px per point at 720 rows.
        let ppp = text_scale([w, h]);
        let layout = Layout::new(
            Rect::new(0.0, 0.0, w as f32, h as f32),
            drawing.orbits.len(),
            ppp,
        );
        let mut raw = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(w as f32 / ppp, h as f32 / ppp),
            )),
            ..Default::default()
        };
        if let Some(v) = raw.viewports.get_mut(&egui::ViewportId::ROOT) {
            v.native_pixels_per_point = Some(ppp);
        } else {
            raw.viewports.insert(
                egui::ViewportId::ROOT,
                egui::ViewportInfo {
                    native_pixels_per_point: Some(ppp),
                    ..Default::default()
                },
            );
        }
        let renderer = &self.renderer;
        let camera = self.camera;
        let out = self.ctx.run_ui(raw, |ui| {
            renderer.paint_text(ui.painter(), drawing, &layout, &camera, ppp);
        });
        let prims = self.ctx.tessellate(out.shapes, out.pixels_per_point);
        let device = &self.gpu.device;
        let queue = &self.gpu.queue;
        let mut encoder = device.create_command_encoder(&Default::default());
        self.renderer.render(
            device,
            queue,
            &mut encoder,
            Target {
                view: &self.target.view,
                size: [w, h],
            },
            &layout,
            drawing,
            &self.camera,
            Overlay {
                primitives: &prims,
                textures: &out.textures_delta,
                pixels_per_point: out.pixels_per_point,
            },
        );
        self.target.copy(&mut encoder);
        queue.submit([encoder.finish()]);
        self.target.read(device, rgba)
    }
}

/// Pixels per egui point for a picture of `size`: 1 at 720 rows, within 0.6 to 3.
pub fn text_scale(size: [u32; 2]) -> f32 {
    (size[1] as f32 / 720.0)
        .min(size[0] as f32 / 1280.0 * 1.25)
        .clamp(0.6, 3.0)
}

/// Writes an RGBA image as PNG (fast compression), to a temporary name then renamed.
pub fn write_png(path: &Path, rgba: &[u8], size: [u32; 2]) -> Result<(), ExportError> {
    use image::ImageEncoder;
    let tmp = path.with_extension("png.tmp");
    let io = |source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(&tmp).map_err(io)?;
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        std::io::BufWriter::new(file),
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    enc.write_image(rgba, size[0], size[1], image::ExtendedColorType::Rgba8)
        .map_err(|source| ExportError::Image {
            path: path.to_path_buf(),
            source,
        })?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// What to export.
#[derive(Debug, Clone)]
pub struct ExportSpec {
    /// Speed profile.
    pub profile: SpeedProfile,
    /// Frames to write.
    pub frames: u64,
    /// Video frame rate, frames/s (sets the GIF's delay).
    pub fps: f64,
    /// Simulated time per video frame, s (rounded to whole integration steps).
    pub sim_time_per_frame: f64,
    /// Simulated time run before the first written frame, s (lets the start-up transient
    /// die out and fills the spectrum's window).
    pub settle: f64,
    /// Image size, px.
    pub size: [u32; 2],
    /// Folder for `frame_00001.png`, ...; `None` writes no PNG.
    pub out_dir: Option<PathBuf>,
    /// Animated GIF to write, at half the frame size.
    pub gif: Option<PathBuf>,
    /// What the scene shows.
    pub scene: SceneOptions,
    /// Name the parts (teaching labels).
    pub labels: bool,
    /// Extra overlay lines (e.g. the preset name).
    pub info: Vec<String>,
}

/// What an export did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportReport {
    /// Frames written.
    pub frames: u64,
    /// Adapter used.
    pub adapter: String,
    /// Integration steps per frame.
    pub steps_per_frame: usize,
    /// Slow-motion factor: video time over simulated time.
    pub slow_motion: f64,
    /// Wall time of the written frames (render, readback, encode, write), s.
    pub seconds: f64,
    /// Frames per second end to end after the first frame (which compiles the pipelines).
    pub fps: f64,
    /// Wall time of the first frame, s.
    pub first_frame_seconds: f64,
    /// Wall time of the settling run, s.
    pub settle_seconds: f64,
}

/// A frame for a PNG writer: where it goes and its RGBA bytes.
type Job = (PathBuf, Arc<Vec<u8>>);

/// The PNG writers: their job queue, their results, their threads.
type Writers = (
    Sender<Job>,
    Receiver<Result<(), ExportError>>,
    Vec<std::thread::JoinHandle<()>>,
);

/// The GIF writer: its frame queue (`None` ends the file) and its thread.
type GifWriter = (
    Sender<Option<Arc<Vec<u8>>>>,
    std::thread::JoinHandle<Result<(), ExportError>>,
);

fn writers(n: usize, size: [u32; 2]) -> Writers {
    let (tx, rx) = bounded::<Job>(2 * n);
    let (etx, erx) = bounded::<Result<(), ExportError>>(1024);
    let mut handles = Vec::new();
    for i in 0..n {
        let rx = rx.clone();
        let etx = etx.clone();
        if let Ok(h) = std::thread::Builder::new()
            .name(format!("rotorscope-png-{i}"))
            .spawn(move || {
                // The queue closing (the sender dropped) ends the writer.
                while let Ok((path, data)) = rx.recv() {
                    let r = write_png(&path, &data, size);
                    if etx.send(r).is_err() {
                        return;
                    }
                }
            })
        {
            handles.push(h);
        }
    }
    (tx, erx, handles)
}

fn gif_writer(path: PathBuf, size: [u32; 2], fps: f64) -> Result<GifWriter, ExportError> {
    let (tx, rx) = bounded::<Option<Arc<Vec<u8>>>>(4);
    let tmp = path.with_extension("gif.tmp");
    let io = {
        let path = path.clone();
        move |source| ExportError::Io {
            path: path.clone(),
            source,
        }
    };
    let file = std::fs::File::create(&tmp).map_err(io.clone())?;
    let h = std::thread::Builder::new()
        .name("rotorscope-gif".into())
        .spawn(move || {
            let img_err = |source| ExportError::Image {
                path: path.clone(),
                source,
            };
            let mut enc =
                image::codecs::gif::GifEncoder::new_with_speed(std::io::BufWriter::new(file), 20);
            enc.set_repeat(image::codecs::gif::Repeat::Infinite)
                .map_err(img_err)?;
            let delay = image::Delay::from_numer_denom_ms(1000, fps.round().max(1.0) as u32);
            let (gw, gh) = ((size[0] / 2).max(1), (size[1] / 2).max(1));
            while let Ok(Some(data)) = rx.recv() {
                let Some(img) = image::RgbaImage::from_raw(size[0], size[1], data.to_vec()) else {
                    continue;
                };
                let small =
                    image::imageops::resize(&img, gw, gh, image::imageops::FilterType::Triangle);
                enc.encode_frame(image::Frame::from_parts(small, 0, 0, delay))
                    .map_err(img_err)?;
            }
            drop(enc);
            std::fs::rename(&tmp, &path).map_err(io)
        })
        .map_err(|source| ExportError::Io {
            path: PathBuf::from("<gif thread>"),
            source,
        })?;
    Ok((tx, h))
}

/// Runs the simulation of `model` and writes `spec.frames` frames. `progress` is called
/// after each written frame with the count so far. The frames written before a failure stay.
pub fn export(
    model: &Model,
    spec: &ExportSpec,
    progress: &mut dyn FnMut(u64),
    adapter: &mut dyn FnMut(&str),
) -> Result<ExportReport, ExportError> {
    let dt = model.integrator.dt;
    if !spec.fps.is_finite() || spec.fps <= 0.0 {
        return Err(ExportError::Invalid(format!(
            "fps {}: must be a positive number",
            spec.fps
        )));
    }
    if spec.sim_time_per_frame.is_nan()
        || spec.sim_time_per_frame <= 0.0
        || spec.sim_time_per_frame.is_infinite()
    {
        return Err(ExportError::Invalid(format!(
            "simulated time per frame {} s: must be > 0",
            spec.sim_time_per_frame
        )));
    }
    if !spec.settle.is_finite() || spec.settle < 0.0 {
        return Err(ExportError::Invalid(format!(
            "settle {} s: must be ≥ 0",
            spec.settle
        )));
    }
    let steps = ((spec.sim_time_per_frame / dt).round() as usize).max(1);
    let frame_time = steps as f64 * dt;
    let settle_frames = (spec.settle / frame_time).ceil() as u64;
    let mut scene = Scene::new(model, spec.scene.clone())?;
    let mut hl = Headless::new(spec.size)?;
    hl.renderer.style.labels = spec.labels;
    adapter(&hl.gpu.summary.to_string());
    if let Some(dir) = &spec.out_dir {
        std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
            path: dir.clone(),
            source,
        })?;
    }
    let sim = spawn(
        model.clone(),
        SimConfig {
            profile: spec.profile,
            steps_per_frame: steps,
            frames: Some(settle_frames + spec.frames),
            capacity: 16,
            delivery: Delivery::Lossless,
            trace_dofs: scene.trace_dofs().to_vec(),
            pace: Pace::Max,
        },
    )?;
    let slow_motion = 1.0 / (spec.fps * frame_time);
    let mut info = spec.info.clone();
    info.push(format!("slow motion ×{:.0}", slow_motion));
    let (png_tx, png_err, png_threads) = writers(2, spec.size);
    let mut gif = match &spec.gif {
        Some(p) => Some(gif_writer(p.clone(), spec.size, spec.fps)?),
        None => None,
    };
    let mut drawing = Drawing::default();
    let mut rgba = Vec::new();
    let mut written = 0u64;
    let t_start = Instant::now();
    let mut t_first = None;
    let mut t_second = None;
    let mut failure = None;
    while let Some(msg) = sim.recv() {
        match msg {
            SimMessage::Frame(f) => {
                scene.push(&f);
                let index = f.index;
                sim.recycle(f);
                if index < settle_frames {
                    continue;
                }
                if t_first.is_none() {
                    t_first = Some(Instant::now());
                }
                scene.drawing(&mut drawing, &info);
                if let Err(e) = hl.render(&drawing, &mut rgba) {
                    failure = Some(e);
                    break;
                }
                let data = Arc::new(std::mem::take(&mut rgba));
                written += 1;
                if let Some(dir) = &spec.out_dir {
                    let path = dir.join(format!("frame_{written:05}.png"));
                    if png_tx.send((path, data.clone())).is_err() {
                        break;
                    }
                }
                if let Some((tx, _)) = &gif {
                    let _ = tx.send(Some(data));
                }
                while let Ok(r) = png_err.try_recv() {
                    if let Err(e) = r {
                        failure = Some(e);
                    }
                }
                if failure.is_some() {
                    break;
                }
                if written == 1 {
                    t_second = Some(Instant::now());
                }
                progress(written);
            }
            SimMessage::Finished(_) => break,
            SimMessage::Failed(e) => {
                failure = Some(ExportError::Solver { written, source: e });
                break;
            }
        }
    }
    // Finish what was written.
    drop(png_tx);
    for h in png_threads {
        let _ = h.join();
    }
    while let Ok(r) = png_err.try_recv() {
        if let Err(e) = r
            && failure.is_none()
        {
            failure = Some(e);
        }
    }
    if let Some((tx, h)) = gif.take() {
        let _ = tx.send(None);
        match h.join() {
            Ok(Err(e)) if failure.is_none() => failure = Some(e),
            _ => {}
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let t0 = t_first.unwrap_or(t_start);
    let t1 = t_second.unwrap_or(t0);
    let seconds = t0.elapsed().as_secs_f64();
    let steady = t1.elapsed().as_secs_f64();
    Ok(ExportReport {
        frames: written,
        adapter: hl.gpu.summary.to_string(),
        steps_per_frame: steps,
        slow_motion,
        seconds,
        fps: if written > 1 {
            (written - 1) as f64 / steady.max(1e-9)
        } else {
            1.0 / seconds.max(1e-9)
        },
        first_frame_seconds: (t1 - t0).as_secs_f64(),
        settle_seconds: (t0 - t_start).as_secs_f64(),
    })
}
