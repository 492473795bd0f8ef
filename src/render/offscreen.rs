//! Offscreen rendering: a colour target read back to RGBA (rows padded to 256 bytes for the
//! copy, unpadded on the way out), and a [`Headless`] renderer that draws a
//! [`Drawing`] into it with its own egui context for the text — what the export renders
//! with, and what the viewer's screenshots and its offscreen twin use.
//!
//! [`Headless`] has two targets, so that a frame can be submitted while the one before is
//! still being drawn ([`Headless::submit`], then [`Headless::read_oldest`]): the export builds
//! and records frame k while the device (a software rasteriser's threads, or a GPU) draws
//! frame k − 1.

use std::collections::VecDeque;
use std::time::Instant;

use crossbeam_channel::bounded;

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
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::COPY_DST,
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
        let slice = self.buffer.slice(..);
        let (tx, rx) = bounded(1);
        slice.map_async(wgpu::MapMode::Read, move |r| {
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
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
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
        Ok(waited)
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
    /// Two targets: one being drawn while the other is recorded or read.
    targets: [Offscreen; 2],
    /// The target the next frame goes to.
    next: usize,
    /// Frames submitted and not read yet, oldest first: their target and submission.
    in_flight: VecDeque<(usize, wgpu::SubmissionIndex)>,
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
            Offscreen::new(&gpu.device, size),
            Offscreen::new(&gpu.device, size),
        ];
        let ctx = egui::Context::default();
        Ok(Self {
            gpu,
            renderer,
            camera: Camera::default(),
            targets,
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
        self.targets[0].size()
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
        let Some((slot, submission)) = self.in_flight.pop_front() else {
            return Ok(false);
        };
        let t = Instant::now();
        let waited = self.targets[slot].read_after(&self.gpu.device, Some(submission), rgba)?;
        let read = t.elapsed().as_secs_f64();
        self.times.reads += 1;
        self.times.raster_s += waited;
        self.times.readback_s += read - waited;
        Ok(true)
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
        let slot = self.next;
        self.next = 1 - slot;
        let t0 = Instant::now();
        let [w, h] = self.targets[slot].size();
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
                view: &self.targets[slot].view,
                size: [w, h],
                texture: Some(&self.targets[slot].texture),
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
        self.targets[slot].copy(&mut encoder);
        let t2 = Instant::now();
        let submission = queue.submit([encoder.finish()]);
        self.in_flight.push_back((slot, submission));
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
