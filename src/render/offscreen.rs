//! Offscreen rendering: a colour target read back to RGBA (rows padded to 256 bytes for the
//! copy, unpadded on the way out), and a [`Headless`] renderer that draws a
//! [`Drawing`] into it with its own egui context for the text — what the export renders
//! with, and what the viewer's screenshots and its offscreen twin use.
//!
//! [`Headless`] has two targets, so that a frame can be submitted while the one before is
//! still being drawn ([`Headless::submit`], then [`Headless::read_oldest`]): the export builds
//! and records frame k while the device (a software rasteriser's threads, or a GPU) draws
//! frame k − 1. Its frames are read back into a small pool of buffers; the export takes each
//! one as [`FramePixels`] ([`Headless::read_oldest_pixels`]), the mapped buffer itself where
//! the rows need no padding, so that its writers encode straight from it and the buffer comes
//! back when they are done: a 1280 × 720 frame is then copied once (target to buffer) instead
//! of twice.

use std::collections::VecDeque;
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender, bounded};

use super::gpu::{Gpu, GpuError};
use super::{Camera, Layout, Overlay, Rect, Renderer, StillText, Target};
use crate::scene::Drawing;

/// The offscreen colour format (sRGB, like a window's).
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// Why an offscreen frame could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No device.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// Reading the frame back failed.
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
    /// Bad request.
    #[error("{0}")]
    Invalid(String),
}

/// Where the offscreen frames' time went, summed over the frames rendered (s): the stages of
/// [`Headless::render`] in order.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct RenderTimes {
    /// Frames submitted.
    pub frames: u64,
    /// Frames read back.
    pub reads: u64,
    /// egui: laying out the text and tessellating it, s.
    pub ui_s: f64,
    /// Building the vertex data and recording the commands, s.
    pub encode_s: f64,
    /// Submitting them: a software adapter (lavapipe) executes a submission before it
    /// returns, so the rasteriser's time shows here, s.
    pub submit_s: f64,
    /// Waiting for the device to have executed them (on a software adapter, the rasteriser):
    /// with a frame submitted behind the one read, the part of its drawing that the work on
    /// the next frame did not cover, s.
    pub raster_s: f64,
    /// Mapping the readback buffer, removing the row padding (and swizzling BGRA), s.
    pub readback_s: f64,
}

impl RenderTimes {
    /// The times of `self` not in `earlier` (a snapshot taken before; a later one gives
    /// zeros).
    pub fn since(&self, earlier: &RenderTimes) -> RenderTimes {
        let d = |a: f64, b: f64| (a - b).max(0.0);
        RenderTimes {
            frames: self.frames.saturating_sub(earlier.frames),
            reads: self.reads.saturating_sub(earlier.reads),
            ui_s: d(self.ui_s, earlier.ui_s),
            encode_s: d(self.encode_s, earlier.encode_s),
            submit_s: d(self.submit_s, earlier.submit_s),
            raster_s: d(self.raster_s, earlier.raster_s),
            readback_s: d(self.readback_s, earlier.readback_s),
        }
    }
}

/// "simulate 0.40, scene 1.20, …": a frame profile's stages (ms) on one line, for the
/// export's and the viewer's summaries.
pub fn stage_list(stages: &[(&str, f64)]) -> String {
    let parts: Vec<String> = stages
        .iter()
        .map(|(name, ms)| format!("{name} {ms:.2}"))
        .collect();
    parts.join(", ")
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
        let (texture, view) = target_texture(device, size, format);
        let (buffer, padded_row) = readback_buffer(device, size);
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
        record_readback(encoder, texture, &self.buffer, self.size, self.padded_row);
    }

    /// Maps the readback buffer and copies the unpadded rows into `out` as RGBA.
    /// Returns the seconds spent waiting for the device (the work submitted before it).
    pub fn read(&self, device: &wgpu::Device, out: &mut Vec<u8>) -> Result<f64, RenderError> {
        self.read_after(device, None, out)
    }

    /// [`Offscreen::read`] waiting only for `submission` (the one that drew and copied this
    /// target; `None`: everything submitted so far), so that later work keeps the device busy.
    pub fn read_after(
        &self,
        device: &wgpu::Device,
        submission: Option<wgpu::SubmissionIndex>,
        out: &mut Vec<u8>,
    ) -> Result<f64, RenderError> {
        let waited = map_after(device, &self.buffer, submission)?;
        {
            let data = self
                .buffer
                .slice(..)
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            unpad_into(&data, self.size, self.padded_row, self.format, out);
        }
        self.buffer.unmap();
        Ok(waited)
    }
}

/// A `size` px colour target of `format` that can be drawn into, copied into and read back,
/// and its view.
fn target_texture(
    device: &wgpu::Device,
    size: [u32; 2],
    format: wgpu::TextureFormat,
) -> (wgpu::Texture, wgpu::TextureView) {
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("offscreen"),
        size: wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::COPY_SRC
            | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let view = texture.create_view(&Default::default());
    (texture, view)
}

/// Bytes per row of a readback of a target `width` px wide at 4 bytes a pixel: a multiple of
/// 256, as copies need.
fn padded_row(width: u32) -> u32 {
    (4 * width).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// A readback buffer for a `size` px target of 4 bytes a pixel, and its bytes per row (a
/// multiple of 256, as copies need).
fn readback_buffer(device: &wgpu::Device, size: [u32; 2]) -> (wgpu::Buffer, u32) {
    let padded_row = padded_row(size[0]);
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: padded_row as u64 * size[1] as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    (buffer, padded_row)
}

/// Records the copy of `texture` (`size` px) into `buffer`, rows `padded_row` bytes apart.
fn record_readback(
    encoder: &mut wgpu::CommandEncoder,
    texture: &wgpu::Texture,
    buffer: &wgpu::Buffer,
    size: [u32; 2],
    padded_row: u32,
) {
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded_row),
                rows_per_image: Some(size[1]),
            },
        },
        wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        },
    );
}

/// Maps `buffer` for reading once `submission` (`None`: everything submitted) has run;
/// returns the seconds spent waiting for the device.
fn map_after(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    submission: Option<wgpu::SubmissionIndex>,
) -> Result<f64, RenderError> {
    let (tx, rx) = bounded(1);
    buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    let wait = Instant::now();
    device
        .poll(wgpu::PollType::Wait {
            submission_index: submission,
            timeout: None,
        })
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let waited = wait.elapsed().as_secs_f64();
    rx.recv()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    Ok(waited)
}

/// Whether a target of `format` is read back with red and blue swapped.
fn is_bgra(format: wgpu::TextureFormat) -> bool {
    matches!(
        format,
        wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
    )
}

/// Copies the rows of `data` (a readback of a `size` px target of `format`, rows
/// `padded_row` bytes apart) into `out` as RGBA without padding.
fn unpad_into(
    data: &[u8],
    size: [u32; 2],
    padded_row: u32,
    format: wgpu::TextureFormat,
    out: &mut Vec<u8>,
) {
    let row = 4 * size[0] as usize;
    out.clear();
    out.reserve(row * size[1] as usize);
    for chunk in data.chunks(padded_row as usize) {
        out.extend_from_slice(&chunk[..row]);
    }
    if is_bgra(format) {
        for px in out.chunks_exact_mut(4) {
            px.swap(0, 2);
        }
    }
}

/// A frame read back by [`Headless::read_oldest_pixels`]: RGBA bytes, rows top to bottom (it
/// dereferences to them). Where the target's rows need no padding for the copy (a width that
/// is a multiple of 64 px) and no swizzle, it is the readback buffer itself, still mapped:
/// the frame goes to the writers without a copy, and the buffer goes back to the renderer's
/// pool when the last of them drops it. Otherwise it holds a copy.
pub struct FramePixels {
    inner: PixelStore,
}

/// Where the bytes of [`FramePixels`] are.
enum PixelStore {
    /// The mapped readback buffer (`view` is `None` only while it is being dropped), and
    /// where it goes back to.
    Mapped {
        view: Option<wgpu::BufferView>,
        buffer: wgpu::Buffer,
        home: Sender<wgpu::Buffer>,
    },
    /// A copy.
    Owned(Vec<u8>),
}

impl std::ops::Deref for FramePixels {
    type Target = [u8];

    fn deref(&self) -> &[u8] {
        match &self.inner {
            PixelStore::Mapped { view: Some(v), .. } => v,
            PixelStore::Mapped { view: None, .. } => &[],
            PixelStore::Owned(v) => v,
        }
    }
}

impl Drop for FramePixels {
    fn drop(&mut self) {
        if let PixelStore::Mapped { view, buffer, home } = &mut self.inner {
            // The view first: a buffer is unmapped with no view left.
            drop(view.take());
            buffer.unmap();
            // A renderer already gone keeps no pool.
            let _ = home.send(buffer.clone());
        }
    }
}

/// The most readback buffers a [`Headless`] renderer makes: the frames in flight and those
/// its caller's writers still hold (two being encoded, four queued). A frame submitted when
/// all are out waits for one to come back.
const READBACK_BUFFERS: usize = 8;

/// How long a frame to be submitted waits for a readback buffer to come back from the frames
/// read before it (their writers), at most.
const READBACK_WAIT: std::time::Duration = std::time::Duration::from_secs(120);

/// Readback buffers of one size: handed to the frames submitted and returned by the
/// [`FramePixels`]s that hold them, or at once after a copy.
struct ReadbackPool {
    free_tx: Sender<wgpu::Buffer>,
    free_rx: Receiver<wgpu::Buffer>,
    made: usize,
    size: [u32; 2],
    padded_row: u32,
}

impl ReadbackPool {
    fn new(size: [u32; 2]) -> Self {
        let (free_tx, free_rx) = bounded(READBACK_BUFFERS);
        Self {
            free_tx,
            free_rx,
            made: 0,
            size,
            padded_row: padded_row(size[0]),
        }
    }

    /// A free buffer: one returned, else a new one while fewer than [`READBACK_BUFFERS`]
    /// exist, else the next one returned (the writers holding them finish their frames);
    /// an error if none comes back within [`READBACK_WAIT`].
    fn take(&mut self, device: &wgpu::Device) -> Result<wgpu::Buffer, RenderError> {
        if let Ok(b) = self.free_rx.try_recv() {
            return Ok(b);
        }
        if self.made < READBACK_BUFFERS {
            self.made += 1;
            return Ok(readback_buffer(device, self.size).0);
        }
        self.free_rx.recv_timeout(READBACK_WAIT).map_err(|_| {
            RenderError::Readback(format!(
                "all {READBACK_BUFFERS} readback buffers are held by frames read earlier, and \
                 none came back within {} s",
                READBACK_WAIT.as_secs()
            ))
        })
    }

    /// Hands `buffer` back, unmapped.
    fn give(&self, buffer: wgpu::Buffer) {
        // The pool holds its own receiver, with room for every buffer it made.
        let _ = self.free_tx.send(buffer);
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
    /// Two targets (texture and view, [`FORMAT`]): one being drawn while the other is
    /// recorded or read.
    targets: [(wgpu::Texture, wgpu::TextureView); 2],
    /// The targets' size, px.
    size: [u32; 2],
    /// The buffers the frames are read back into.
    readback: ReadbackPool,
    /// The target the next frame goes to.
    next: usize,
    /// Frames submitted and not read yet, oldest first: their target, readback buffer and
    /// submission.
    in_flight: VecDeque<(usize, wgpu::Buffer, wgpu::SubmissionIndex)>,
    ctx: egui::Context,
    /// The context of the picture's still text (the backdrop's), when it is kept apart.
    still: egui::Context,
    /// Whether the still parts are kept in a backdrop copied into each frame (the default)
    /// or every frame is drawn whole.
    pub backdrop: bool,
    /// Where the frames' time went so far.
    pub times: RenderTimes,
}

impl Headless {
    /// A headless renderer of `size` px on the best adapter.
    pub fn new(size: [u32; 2]) -> Result<Self, RenderError> {
        if size[0] == 0 || size[1] == 0 || size[0] > 8192 || size[1] > 8192 {
            return Err(RenderError::Invalid(format!(
                "size {}x{}: width and height must be 1 to 8192 px",
                size[0], size[1]
            )));
        }
        let gpu = Gpu::headless()?;
        let renderer = Renderer::new(&gpu.device, FORMAT);
        let targets = [
            target_texture(&gpu.device, size, FORMAT),
            target_texture(&gpu.device, size, FORMAT),
        ];
        let ctx = egui::Context::default();
        Ok(Self {
            gpu,
            renderer,
            camera: Camera::default(),
            targets,
            size,
            readback: ReadbackPool::new(size),
            next: 0,
            in_flight: VecDeque::with_capacity(2),
            ctx,
            still: egui::Context::default(),
            backdrop: true,
            times: RenderTimes::default(),
        })
    }

    /// Size, px.
    pub fn size(&self) -> [u32; 2] {
        self.size
    }

    /// Renders `drawing` and reads it back into `rgba` (`w·h·4` bytes, rows top to bottom):
    /// [`Headless::submit`] then [`Headless::read_oldest`], with nothing else in flight.
    pub fn render(&mut self, drawing: &Drawing, rgba: &mut Vec<u8>) -> Result<(), RenderError> {
        if !self.in_flight.is_empty() {
            return Err(RenderError::Invalid(format!(
                "{} submitted frame(s) not read yet: read them before rendering another",
                self.in_flight.len()
            )));
        }
        self.submit(drawing)?;
        self.read_oldest(rgba)?;
        Ok(())
    }

    /// Reads the oldest frame in flight into `rgba` (waiting for the device to have drawn it,
    /// not for later frames); `false` when none is in flight.
    pub fn read_oldest(&mut self, rgba: &mut Vec<u8>) -> Result<bool, RenderError> {
        let Some((buffer, view)) = self.read_oldest_mapped()? else {
            return Ok(false);
        };
        let t = Instant::now();
        self.copy_back(buffer, view, rgba);
        self.times.readback_s += t.elapsed().as_secs_f64();
        Ok(true)
    }

    /// The oldest frame in flight (waiting for the device to have drawn it, not for later
    /// frames) as [`FramePixels`]: its readback buffer handed over as it is where its rows
    /// need no padding, else a copy; `None` when none is in flight. What the export hands its
    /// writers: the buffer comes back to this renderer when they drop the frame.
    pub fn read_oldest_pixels(&mut self) -> Result<Option<FramePixels>, RenderError> {
        let Some((buffer, view)) = self.read_oldest_mapped()? else {
            return Ok(None);
        };
        let t = Instant::now();
        let inner = if self.readback.padded_row == 4 * self.size[0] && !is_bgra(FORMAT) {
            PixelStore::Mapped {
                view: Some(view),
                buffer,
                home: self.readback.free_tx.clone(),
            }
        } else {
            let mut rgba = Vec::new();
            self.copy_back(buffer, view, &mut rgba);
            PixelStore::Owned(rgba)
        };
        self.times.readback_s += t.elapsed().as_secs_f64();
        Ok(Some(FramePixels { inner }))
    }

    /// Waits for the oldest frame in flight and maps its readback buffer: the buffer and its
    /// view; `None` when none is in flight. Counts the wait as the rasteriser's and the
    /// mapping as the readback's. A buffer that cannot be mapped goes back to the pool.
    fn read_oldest_mapped(
        &mut self,
    ) -> Result<Option<(wgpu::Buffer, wgpu::BufferView)>, RenderError> {
        let Some((_, buffer, submission)) = self.in_flight.pop_front() else {
            return Ok(None);
        };
        let t = Instant::now();
        let waited = match map_after(&self.gpu.device, &buffer, Some(submission)) {
            Ok(w) => w,
            Err(e) => {
                self.readback.give(buffer);
                return Err(e);
            }
        };
        let view = match buffer.slice(..).get_mapped_range() {
            Ok(v) => v,
            Err(e) => {
                buffer.unmap();
                self.readback.give(buffer);
                return Err(RenderError::Readback(e.to_string()));
            }
        };
        let read = t.elapsed().as_secs_f64();
        self.times.reads += 1;
        self.times.raster_s += waited;
        self.times.readback_s += read - waited;
        Ok(Some((buffer, view)))
    }

    /// Copies the rows of the mapped `buffer` (its `view`) into `rgba` without padding,
    /// unmaps it and hands it back to the pool.
    fn copy_back(&self, buffer: wgpu::Buffer, view: wgpu::BufferView, rgba: &mut Vec<u8>) {
        unpad_into(&view, self.size, self.readback.padded_row, FORMAT, rgba);
        drop(view);
        buffer.unmap();
        self.readback.give(buffer);
    }

    /// Records and submits the drawing of `drawing` into the next target, returning without
    /// waiting for the device; [`Headless::read_oldest`] reads it. At most two frames are in
    /// flight: a third is refused.
    pub fn submit(&mut self, drawing: &Drawing) -> Result<(), RenderError> {
        if self.in_flight.len() >= 2 {
            return Err(RenderError::Invalid(
                "two frames are in flight: read one before submitting another".into(),
            ));
        }
        // A readback buffer, waiting for one to come back if the writers hold them all.
        let buffer = self.readback.take(&self.gpu.device)?;
        let slot = self.next;
        self.next = 1 - slot;
        let t0 = Instant::now();
        let [w, h] = self.size;
        // Text scales with the picture: 1 px per point at 720 rows.
        let ppp = text_scale([w, h]);
        let layout = Layout::for_drawing(Rect::new(0.0, 0.0, w as f32, h as f32), drawing, ppp);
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
        let (still_ctx, apart) = (&self.still, self.backdrop);
        let mut still_out = None;
        let out = self.ctx.run_ui(raw, |ui| {
            if apart {
                renderer.paint_text_apart(
                    still_ctx,
                    ui.painter(),
                    drawing,
                    &layout,
                    &camera,
                    ppp,
                    &mut still_out,
                );
            } else {
                renderer.paint_text(ui.painter(), ui.painter(), drawing, &layout, &camera, ppp);
            }
        });
        let prims = self.ctx.tessellate(out.shapes, out.pixels_per_point);
        let still = still_out.map(|o| {
            let p = self.still.tessellate(o.shapes, o.pixels_per_point);
            (p, o.textures_delta)
        });
        let t1 = Instant::now();
        let device = &self.gpu.device;
        let queue = &self.gpu.queue;
        let mut encoder = device.create_command_encoder(&Default::default());
        self.renderer.render(
            device,
            queue,
            &mut encoder,
            Target {
                view: &self.targets[slot].1,
                size: [w, h],
                texture: Some(&self.targets[slot].0),
            },
            &layout,
            drawing,
            &self.camera,
            Overlay {
                primitives: &prims,
                textures: &out.textures_delta,
                pixels_per_point: out.pixels_per_point,
                cached: None,
                backdrop: still.as_ref().map(|(primitives, textures)| StillText {
                    primitives,
                    textures,
                }),
            },
        );
        record_readback(
            &mut encoder,
            &self.targets[slot].0,
            &buffer,
            self.size,
            self.readback.padded_row,
        );
        let t2 = Instant::now();
        let submission = queue.submit([encoder.finish()]);
        self.in_flight.push_back((slot, buffer, submission));
        self.times.frames += 1;
        self.times.ui_s += (t1 - t0).as_secs_f64();
        self.times.encode_s += (t2 - t1).as_secs_f64();
        self.times.submit_s += t2.elapsed().as_secs_f64();
        Ok(())
    }
}

/// Pixels per egui point for a picture of `size`: 1 at 720 rows, within 0.6 to 3.
pub fn text_scale(size: [u32; 2]) -> f32 {
    (size[1] as f32 / 720.0)
        .min(size[0] as f32 / 1280.0 * 1.25)
        .clamp(0.6, 3.0)
}
