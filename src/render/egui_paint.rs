//! egui's meshes drawn in the frame's pass with the renderer's own pipeline
//! (`shaders/egui.wgsl`), their textures (the font atlas) kept by an `egui_wgpu::Renderer`.
//!
//! egui-wgpu's pipeline runs a shader holding two texture paths behind a uniform `if`: the
//! hardware-filtered one and a manual bilinear one for snapshot tests. A software rasteriser
//! (llvmpipe, lavapipe) runs both sides of such an `if` in every block of pixels, and the
//! manual side's integer wrap arithmetic made each glyph triangle cost about 7 µs: 3 – 4 ms of
//! a 1280 × 720 frame for the live text's ~560 triangles. [`EguiPipeline`] draws the same
//! vertices with only the hardware path, the same blending, clip rectangles and arithmetic, so
//! the pixels are the same (a unit test compares them with egui-wgpu's own, to the byte).
//!
//! [`EguiBatch`] holds one egui context's textures and its primitives' buffers, written once
//! before the pass and reused from frame to frame (they grow, never shrink).

use std::ops::Range;

use super::{GrowBuffer, PipelineSpec, pipeline, uniform};

/// egui's shader, only its hardware-filtered path (see the module's doc).
pub const EGUI_SHADER: &str = include_str!("../../shaders/egui.wgsl");

/// The pipeline drawing egui meshes into targets of one format, and the screen's size.
pub(crate) struct EguiPipeline {
    pipeline: wgpu::RenderPipeline,
    locals_buf: wgpu::Buffer,
    locals_bg: wgpu::BindGroup,
    /// The size in points last written to `locals_buf`.
    locals: [f32; 2],
}

/// The uniform of `shaders/egui.wgsl`: the target's size in points and padding to 16 bytes.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Locals {
    screen_size: [f32; 2],
    pad: [u32; 2],
}

/// The layout egui-wgpu gives its texture bind groups: the texture, its sampler and the
/// texture's flags (unused here). wgpu treats layouts with the same entries as one, so the
/// bind groups `egui_wgpu::Renderer::texture` hands out fit this pipeline.
fn texture_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("egui texture"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    multisampled: false,
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: wgpu::TextureViewDimension::D2,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 2,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    has_dynamic_offset: false,
                    min_binding_size: std::num::NonZeroU64::new(16),
                    ty: wgpu::BufferBindingType::Uniform,
                },
                count: None,
            },
        ],
    })
}

impl EguiPipeline {
    /// The pipeline for targets of `format` (an sRGB format, as all the renderer's are: the
    /// shader writes linear colours), blending premultiplied colours as egui-wgpu
    /// does, in a pass with the depth buffer attached (neither tested nor written) where
    /// `depth`, else in one without.
    pub(crate) fn new(device: &wgpu::Device, format: wgpu::TextureFormat, depth: bool) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("egui.wgsl"),
            source: wgpu::ShaderSource::Wgsl(EGUI_SHADER.into()),
        });
        let (locals_layout, locals_buf, locals_bg) = uniform(
            device,
            "egui locals",
            bytemuck::bytes_of(&Locals {
                screen_size: [1.0, 1.0],
                pad: [0; 2],
            }),
        );
        let textures = texture_layout(device);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("egui"),
            bind_group_layouts: &[Some(&locals_layout), Some(&textures)],
            immediate_size: 0,
        });
        let attributes = wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Uint32];
        let premultiplied = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::OneMinusDstAlpha,
                dst_factor: wgpu::BlendFactor::One,
                operation: wgpu::BlendOperation::Add,
            },
        };
        let pipeline = pipeline(
            device,
            format,
            PipelineSpec {
                label: "egui",
                layout: &layout,
                module: &module,
                vb: wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<egui::epaint::Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attributes,
                },
                blend: Some(premultiplied),
                depth: depth.then_some((false, wgpu::CompareFunction::Always)),
                cull: None,
            },
        );
        Self {
            pipeline,
            locals_buf,
            locals_bg,
            locals: [1.0, 1.0],
        }
    }

    /// Writes the target's size in points, where it changed.
    pub(crate) fn set_screen(&mut self, queue: &wgpu::Queue, screen: &egui_wgpu::ScreenDescriptor) {
        let size = [
            screen.size_in_pixels[0] as f32 / screen.pixels_per_point,
            screen.size_in_pixels[1] as f32 / screen.pixels_per_point,
        ];
        if size != self.locals {
            queue.write_buffer(
                &self.locals_buf,
                0,
                bytemuck::bytes_of(&Locals {
                    screen_size: size,
                    pad: [0; 2],
                }),
            );
            self.locals = size;
        }
    }
}

/// One mesh of a batch: its clip rectangle in pixels (x, y, width, height), texture and
/// index range; its indices count from `base_vertex`.
struct Draw {
    scissor: [u32; 4],
    texture: egui::TextureId,
    indices: Range<u32>,
    base_vertex: i32,
}

/// One egui context's textures and a list of its primitives in GPU buffers, ready to be
/// drawn in a pass.
pub(crate) struct EguiBatch {
    /// The textures; its own pipeline is not used.
    textures: egui_wgpu::Renderer,
    vertices: GrowBuffer,
    indices: GrowBuffer,
    draws: Vec<Draw>,
    v_scratch: Vec<egui::epaint::Vertex>,
    i_scratch: Vec<u32>,
}

/// egui-wgpu's clip rectangle in pixels: `clip` (points) scaled, rounded and clamped to the
/// target.
fn scissor(clip: &egui::Rect, pixels_per_point: f32, size: [u32; 2]) -> [u32; 4] {
    let x0 = ((pixels_per_point * clip.min.x).round() as u32).clamp(0, size[0]);
    let y0 = ((pixels_per_point * clip.min.y).round() as u32).clamp(0, size[1]);
    let x1 = ((pixels_per_point * clip.max.x).round() as u32).clamp(x0, size[0]);
    let y1 = ((pixels_per_point * clip.max.y).round() as u32).clamp(y0, size[1]);
    [x0, y0, x1 - x0, y1 - y0]
}

impl EguiBatch {
    /// An empty batch named `label`, for targets of `format`.
    pub(crate) fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        label: &'static str,
    ) -> Self {
        Self {
            textures: egui_wgpu::Renderer::new(device, format, Default::default()),
            vertices: GrowBuffer::new(device, label, wgpu::BufferUsages::VERTEX),
            indices: GrowBuffer::new(device, label, wgpu::BufferUsages::INDEX),
            draws: Vec::new(),
            v_scratch: Vec::new(),
            i_scratch: Vec::new(),
        }
    }

    /// Applies a frame's texture changes that egui asks to set (before drawing).
    pub(crate) fn update_textures(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        delta: &egui::TexturesDelta,
    ) {
        for (id, deltas) in &delta.set {
            for d in deltas {
                self.textures.update_texture(device, queue, *id, d);
            }
        }
    }

    /// Frees the textures egui freed this frame (after the frame's passes are recorded).
    pub(crate) fn free_textures(&mut self, delta: &egui::TexturesDelta) {
        for id in &delta.free {
            self.textures.free_texture(id);
        }
    }

    /// Writes `primitives`' meshes into the batch's buffers (before the pass that draws
    /// them). Meshes clipped to nothing are left out; paint callbacks are not used by
    /// rotorscope and are skipped.
    pub(crate) fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        primitives: &[egui::ClippedPrimitive],
        screen: &egui_wgpu::ScreenDescriptor,
    ) {
        self.draws.clear();
        self.v_scratch.clear();
        self.i_scratch.clear();
        for p in primitives {
            let egui::epaint::Primitive::Mesh(mesh) = &p.primitive else {
                continue;
            };
            let rect = scissor(&p.clip_rect, screen.pixels_per_point, screen.size_in_pixels);
            if rect[2] == 0 || rect[3] == 0 || mesh.indices.is_empty() {
                continue;
            }
            let first = self.i_scratch.len() as u32;
            let base_vertex = self.v_scratch.len() as i32;
            self.v_scratch.extend_from_slice(&mesh.vertices);
            self.i_scratch.extend_from_slice(&mesh.indices);
            self.draws.push(Draw {
                scissor: rect,
                texture: mesh.texture_id,
                indices: first..self.i_scratch.len() as u32,
                base_vertex,
            });
        }
        self.vertices
            .write(device, queue, bytemuck::cast_slice(&self.v_scratch));
        self.indices
            .write(device, queue, bytemuck::cast_slice(&self.i_scratch));
    }

    /// Draws the batch in `pass` with `pipe`, then resets the clip rectangle to the whole
    /// `size`. A mesh whose texture the batch does not hold is left out.
    pub(crate) fn draw(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        pipe: &EguiPipeline,
        size: [u32; 2],
    ) {
        if self.draws.is_empty() {
            return;
        }
        pass.set_viewport(0.0, 0.0, size[0] as f32, size[1] as f32, 0.0, 1.0);
        pass.set_pipeline(&pipe.pipeline);
        pass.set_bind_group(0, &pipe.locals_bg, &[]);
        pass.set_vertex_buffer(0, self.vertices.buffer.slice(..));
        pass.set_index_buffer(self.indices.buffer.slice(..), wgpu::IndexFormat::Uint32);
        for d in &self.draws {
            let Some(t) = self.textures.texture(&d.texture) else {
                continue;
            };
            let [x, y, w, h] = d.scissor;
            pass.set_scissor_rect(x, y, w, h);
            pass.set_bind_group(1, &t.bind_group, &[]);
            pass.draw_indexed(d.indices.clone(), d.base_vertex, 0..1);
        }
        pass.set_scissor_rect(0, 0, size[0], size[1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{FORMAT, Offscreen, gpu::Gpu};

    #[test]
    fn clip_rectangles_are_scaled_rounded_and_clamped_to_the_target() {
        let r = |x0, y0, x1, y1| egui::Rect::from_min_max(egui::pos2(x0, y0), egui::pos2(x1, y1));
        // 1.5 px a point: 10.2 → 15.3 → 15, 20.5 → 30.75 → 31.
        assert_eq!(
            scissor(&r(10.2, 3.0, 20.5, 7.0), 1.5, [100, 100]),
            [15, 5, 16, 6]
        );
        // Beyond the target: clamped to it; a rectangle left of it is empty.
        assert_eq!(
            scissor(&r(-5.0, -5.0, 500.0, 50.0), 1.0, [100, 40]),
            [0, 0, 100, 40]
        );
        assert_eq!(scissor(&r(120.0, 0.0, 130.0, 10.0), 1.0, [100, 40])[2], 0);
    }

    /// Draws `primitives` (with the texture changes `deltas`) into a cleared `size` target
    /// of [`FORMAT`], with egui-wgpu's own pipeline (`stock`) or with [`EguiBatch`], and
    /// reads the pixels back.
    fn draw(
        gpu: &Gpu,
        deltas: &[egui::TexturesDelta],
        primitives: &[egui::ClippedPrimitive],
        screen: &egui_wgpu::ScreenDescriptor,
        stock: bool,
    ) -> Vec<u8> {
        let (device, queue) = (&gpu.device, &gpu.queue);
        let target = Offscreen::new(device, screen.size_in_pixels);
        let mut egui = egui_wgpu::Renderer::new(
            device,
            FORMAT,
            egui_wgpu::RendererOptions {
                dithering: false,
                ..Default::default()
            },
        );
        let mut pipe = EguiPipeline::new(device, FORMAT, false);
        let mut batch = EguiBatch::new(device, FORMAT, "test");
        let mut encoder = device.create_command_encoder(&Default::default());
        if stock {
            for (id, delta) in deltas.iter().flat_map(|d| d.set.iter()) {
                for delta in delta {
                    egui.update_texture(device, queue, *id, delta);
                }
            }
            let extra = egui.update_buffers(device, queue, &mut encoder, primitives, screen);
            assert!(extra.is_empty());
        } else {
            for delta in deltas {
                batch.update_textures(device, queue, delta);
            }
            pipe.set_screen(queue, screen);
            batch.prepare(device, queue, primitives, screen);
        }
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("test"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target.view(),
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: 0.02,
                            g: 0.03,
                            b: 0.05,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            let mut pass = pass.forget_lifetime();
            if stock {
                egui.render(&mut pass, primitives, screen);
            } else {
                batch.draw(&mut pass, &pipe, screen.size_in_pixels);
            }
        }
        target.copy(&mut encoder);
        queue.submit([encoder.finish()]);
        let mut rgba = Vec::new();
        target.read(device, &mut rgba).expect("readback");
        rgba
    }

    /// The pixels are egui-wgpu's own, to the byte: text at several sizes, widgets (filled
    /// and rounded shapes, untextured), a clipped label, at a fractional scale.
    #[test]
    fn egui_meshes_are_drawn_as_egui_wgpu_draws_them() {
        let gpu = Gpu::headless().expect("an adapter (lavapipe or llvmpipe in CI)");
        let ctx = egui::Context::default();
        let ppp = 1.25;
        let size = [360u32, 220];
        let raw = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(size[0] as f32 / ppp, size[1] as f32 / ppp),
            )),
            ..Default::default()
        };
        ctx.set_pixels_per_point(ppp);
        let mut value = 1530.0;
        // egui sizes its widgets in the first pass and draws them in the next; each pass's
        // texture changes are kept (the font atlas comes in the first).
        let mut deltas = Vec::new();
        let mut out = ctx.run_ui(raw.clone(), |_| {});
        for _ in 0..2 {
            deltas.push(std::mem::take(&mut out.textures_delta));
            out = ctx.run_ui(raw.clone(), |ui| {
                egui::CentralPanel::default().show(ui, |ui| {
                    ui.heading("Campbell diagram");
                    ui.label("ωH = 1530 rpm, amplitude 5.21 µm");
                    ui.small("fL  fH  ball pass");
                    let _ = ui.button("Run up");
                    ui.add(egui::Slider::new(&mut value, 900.0..=6000.0).text("rpm"));
                    let clip = egui::Rect::from_min_size(ui.cursor().min, egui::vec2(60.0, 8.0));
                    ui.set_clip_rect(clip);
                    ui.label("a label clipped to half its height");
                });
            });
        }
        let primitives = ctx.tessellate(out.shapes, ppp);
        deltas.push(std::mem::take(&mut out.textures_delta));
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: size,
            pixels_per_point: ppp,
        };
        let stock = draw(&gpu, &deltas, &primitives, &screen, true);
        let ours = draw(&gpu, &deltas, &primitives, &screen, false);
        // Something was drawn: many pixels differ from the clear colour.
        let background = &stock[..4];
        let drawn = stock.chunks(4).filter(|p| *p != background).count();
        assert!(drawn > 2000, "only {drawn} pixels drawn");
        let differ = stock
            .chunks(4)
            .zip(ours.chunks(4))
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(differ, 0, "{differ} of {} pixels differ", stock.len() / 4);
    }
}
