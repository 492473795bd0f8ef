//! A layer of egui's primitives drawn into a texture of its own only when it changes, and
//! copied into every frame: the viewer's control panel.
//!
//! The panel's widgets are a few thousand small triangles that a software rasteriser pays for
//! in every frame (about a third of a viewer frame on lavapipe), although they change only
//! when the user touches them. [`LayerCache::update`] hashes the layer's tessellated primitives
//! (positions, texture coordinates, colours, indices, clip rectangles, textures) and draws them
//! over the background into its texture only when the hash or the target's size changes; the
//! frame then copies the texture inside the layer's rectangle, where egui would otherwise have
//! drawn the same triangles over the same background. A frame that starts from the picture's
//! backdrop (copied into a target that takes copies, see `backdrop`) copies the layer in the
//! same way before its pass ([`LayerCache::copy_into`]: a memory copy, where a software
//! rasteriser would shade every pixel of the rectangle); a frame that clears its target draws
//! it in the pass, one texel per pixel (`shaders/blit.wgsl`). The live part of egui (anything
//! that reaches outside the layer's rectangle: popups, windows, the picture's text) is drawn
//! on top as before.

use std::hash::{Hash, Hasher};

use super::egui_paint::{EguiBatch, EguiPipeline};
use super::{BACKGROUND, DEPTH};

/// The blit shader.
pub const BLIT_SHADER: &str = include_str!("../../shaders/blit.wgsl");

/// The cached texture of a layer at one target size.
struct Layer {
    size: [u32; 2],
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
}

/// A layer of egui primitives kept in a texture (see the module's documentation).
pub struct LayerCache {
    format: wgpu::TextureFormat,
    egui_pipe: EguiPipeline,
    /// The layer's meshes and textures (egui's font atlas).
    batch: EguiBatch,
    pipeline: wgpu::RenderPipeline,
    bind_layout: wgpu::BindGroupLayout,
    layer: Option<Layer>,
    key: Option<u64>,
    /// The layer's rectangle in pixels, `[x, y, w, h]`, clipped to the target.
    rect: [u32; 4],
    /// Frames that drew the layer into its texture.
    pub redrawn: u64,
    /// Frames that reused the layer's texture.
    pub reused: u64,
}

impl std::fmt::Debug for LayerCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LayerCache")
            .field("rect", &self.rect)
            .field("redrawn", &self.redrawn)
            .field("reused", &self.reused)
            .finish_non_exhaustive()
    }
}

impl LayerCache {
    /// A cache for targets of `format`, copied in the renderer's frame pass.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT_SHADER.into()),
        });
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("cached layer"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("blit"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("blit"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Always),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState::default(),
            multiview_mask: None,
            cache: None,
        });
        Self {
            format,
            egui_pipe: EguiPipeline::new(device, format, false),
            batch: EguiBatch::new(device, format, "cached layer"),
            pipeline,
            bind_layout,
            layer: None,
            key: None,
            rect: [0; 4],
            redrawn: 0,
            reused: 0,
        }
    }

    /// Brings the layer up to date for a frame of `size` px: `primitives` are the layer's,
    /// each clipped inside `rect` (egui points; the frame draws nothing else there), and
    /// `textures` the frame's texture changes (the layer's batch keeps its own copy of
    /// egui's textures). Draws the layer into its texture through `encoder` only if something
    /// changed.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        size: [u32; 2],
        primitives: &[egui::ClippedPrimitive],
        textures: &egui::TexturesDelta,
        pixels_per_point: f32,
        rect: egui::Rect,
    ) {
        self.batch.update_textures(device, queue, textures);
        // Rounded as egui rounds a clip rectangle to its scissor, so that the copy covers
        // exactly the pixels the layer's primitives may paint.
        let [w, h] = size;
        let px = |v: f32, max: u32| (v * pixels_per_point).clamp(0.0, max as f32).round() as u32;
        let (x0, y0) = (px(rect.min.x, w), px(rect.min.y, h));
        let (x1, y1) = (px(rect.max.x, w).max(x0), px(rect.max.y, h).max(y0));
        self.rect = [x0, y0, x1 - x0, y1 - y0];
        let key = layer_key(primitives, pixels_per_point, size);
        // A texture replaced whole this frame may change the picture under the same
        // primitives; a partial update (egui's font atlas adding glyphs, often) writes only
        // texels nothing drew yet.
        let replaced = textures.set.values().flatten().any(|d| d.pos.is_none());
        let fresh = !replaced
            && key.is_some()
            && self.layer.as_ref().is_some_and(|l| l.size == size)
            && self.key == key;
        if fresh {
            self.reused += 1;
            return;
        }
        if self.layer.as_ref().is_none_or(|l| l.size != size) {
            self.layer = Some(self.make_layer(device, size));
        }
        let Some(layer) = &self.layer else {
            return;
        };
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: size,
            pixels_per_point,
        };
        self.egui_pipe.set_screen(queue, &screen);
        self.batch.prepare(device, queue, primitives, &screen);
        let [r, g, b] = BACKGROUND;
        let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("cached layer"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &layer.view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a: 1.0 }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            ..Default::default()
        });
        let mut pass = pass.forget_lifetime();
        self.batch.draw(&mut pass, &self.egui_pipe, size);
        drop(pass);
        self.key = key;
        self.redrawn += 1;
    }

    /// Frees the textures egui freed this frame (after the frame's passes are recorded).
    pub fn free(&mut self, textures: &egui::TexturesDelta) {
        self.batch.free_textures(textures);
    }

    /// Records the copy of the layer's rectangle into `target` (of the frame's size and
    /// format, `COPY_DST`) before the frame's pass, which then draws the rest over it and
    /// leaves the rectangle to the copy ([`LayerCache::draw`] is then not called): the same
    /// pixels as the blit, without a fragment for each of them. False (nothing recorded)
    /// before the first update or where the layer is empty.
    pub(crate) fn copy_into(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::Texture,
    ) -> bool {
        let (Some(layer), [x, y, w, h]) = (&self.layer, self.rect) else {
            return false;
        };
        if w == 0 || h == 0 {
            return false;
        }
        let at = wgpu::Origin3d { x, y, z: 0 };
        encoder.copy_texture_to_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &layer.texture,
                mip_level: 0,
                origin: at,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyTextureInfo {
                texture: target,
                mip_level: 0,
                origin: at,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        true
    }

    /// Copies the layer into `pass` inside its rectangle (nothing before the first update).
    pub(crate) fn draw(&self, pass: &mut wgpu::RenderPass<'static>) {
        let (Some(layer), [x, y, w, h]) = (&self.layer, self.rect) else {
            return;
        };
        if w == 0 || h == 0 {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &layer.bind_group, &[]);
        pass.set_scissor_rect(x, y, w, h);
        pass.draw(0..3, 0..1);
    }

    fn make_layer(&self, device: &wgpu::Device, size: [u32; 2]) -> Layer {
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("cached layer"),
            size: wgpu::Extent3d {
                width: size[0].max(1),
                height: size[1].max(1),
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: self.format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("cached layer"),
            layout: &self.bind_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            }],
        });
        Layer {
            size,
            texture,
            view,
            bind_group,
        }
    }
}

/// What the layer's picture depends on besides egui's textures (a frame that replaces one
/// redraws the layer), hashed: every primitive's clip rectangle, texture, indices and vertices
/// (bytes), the scale and the target's size. `None` if a primitive is a paint callback, which
/// draws whatever it likes: such a layer is drawn every frame.
pub(super) fn layer_key(
    primitives: &[egui::ClippedPrimitive],
    pixels_per_point: f32,
    size: [u32; 2],
) -> Option<u64> {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    pixels_per_point.to_bits().hash(&mut h);
    size.hash(&mut h);
    primitives.len().hash(&mut h);
    for p in primitives {
        let r = p.clip_rect;
        for v in [r.min.x, r.min.y, r.max.x, r.max.y] {
            v.to_bits().hash(&mut h);
        }
        let egui::epaint::Primitive::Mesh(m) = &p.primitive else {
            return None;
        };
        m.texture_id.hash(&mut h);
        m.indices.hash(&mut h);
        bytemuck::cast_slice::<egui::epaint::Vertex, u8>(&m.vertices).hash(&mut h);
    }
    Some(h.finish())
}
