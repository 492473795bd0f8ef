//! Offscreen rendering: a colour target read back to RGBA (rows padded to 256 bytes for the
//! copy, unpadded on the way out), and a [`Headless`] renderer that draws a
//! [`Drawing`] into it with its own egui context for the text — what the export renders
//! with, and what the viewer's screenshots and its offscreen twin use.

use std::time::Instant;

use crossbeam_channel::bounded;

use super::gpu::{Gpu, GpuError};
use super::{Camera, Layout, Overlay, Rect, Renderer, Target};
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
    /// Frames rendered.
    pub frames: u64,
    /// egui: laying out the text and tessellating it, s.
    pub ui_s: f64,
    /// Building the vertex data, recording the commands and submitting them, s.
    pub encode_s: f64,
    /// Waiting for the device to execute them: on a software adapter, the rasteriser, s.
    pub raster_s: f64,
    /// Mapping the readback buffer, removing the row padding (and swizzling BGRA), s.
    pub readback_s: f64,
}

impl RenderTimes {
    /// The times of `self` not in `earlier` (a snapshot taken before).
    pub fn since(&self, earlier: &RenderTimes) -> RenderTimes {
        RenderTimes {
            frames: self.frames - earlier.frames,
            ui_s: self.ui_s - earlier.ui_s,
            encode_s: self.encode_s - earlier.encode_s,
            raster_s: self.raster_s - earlier.raster_s,
            readback_s: self.readback_s - earlier.readback_s,
        }
    }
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
    /// Returns the seconds spent waiting for the device (the work submitted before it).
    pub fn read(&self, device: &wgpu::Device, out: &mut Vec<u8>) -> Result<f64, RenderError> {
        let slice = self.buffer.slice(..);
        let (tx, rx) = bounded(1);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        let wait = Instant::now();
        device
            .poll(wgpu::PollType::wait_indefinitely())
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
    target: Offscreen,
    ctx: egui::Context,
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
        let target = Offscreen::new(&gpu.device, size);
        let ctx = egui::Context::default();
        Ok(Self {
            gpu,
            renderer,
            camera: Camera::default(),
            target,
            ctx,
            times: RenderTimes::default(),
        })
    }

    /// Size, px.
    pub fn size(&self) -> [u32; 2] {
        self.target.size()
    }

    /// Renders `drawing` and reads it back into `rgba` (`w·h·4` bytes, rows top to bottom).
    pub fn render(&mut self, drawing: &Drawing, rgba: &mut Vec<u8>) -> Result<(), RenderError> {
        let t0 = Instant::now();
        let [w, h] = self.target.size();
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
        let out = self.ctx.run_ui(raw, |ui| {
            renderer.paint_text(ui.painter(), drawing, &layout, &camera, ppp);
        });
        let prims = self.ctx.tessellate(out.shapes, out.pixels_per_point);
        let t1 = Instant::now();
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
        let t2 = Instant::now();
        let waited = self.target.read(device, rgba)?;
        let read = t2.elapsed().as_secs_f64();
        self.times.frames += 1;
        self.times.ui_s += (t1 - t0).as_secs_f64();
        self.times.encode_s += (t2 - t1).as_secs_f64();
        self.times.raster_s += waited;
        self.times.readback_s += read - waited;
        Ok(())
    }
}

/// Pixels per egui point for a picture of `size`: 1 at 720 rows, within 0.6 to 3.
pub fn text_scale(size: [u32; 2]) -> f32 {
    (size[1] as f32 / 720.0)
        .min(size[0] as f32 / 1280.0 * 1.25)
        .clamp(0.6, 3.0)
}
