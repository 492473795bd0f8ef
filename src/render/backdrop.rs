//! The still part of a frame (panel frames, grids, axes and their text, excitation lines and
//! labels, the Campbell diagram) drawn into a texture of its own when it changes, and copied
//! into every frame in place of clearing it: the export's backdrop.
//!
//! At a constant speed these parts are the same in every frame, yet a software rasteriser
//! drew them every frame (with the Campbell panel, about a sixth of an export frame on
//! lavapipe: its text is the costly part, each glyph a blended quad). The panels
//! ([`super::panels::build`], [`super::panels::paint_text`]) hand them over apart from the
//! moving parts, and nothing moving lies under them, so the frame can start from a copy of
//! them instead of the background colour and draw only the 3D view and the moving parts on
//! top. [`Backdrop::key`] hashes what they are made of; a frame uses the copy only when the
//! key is the one of the frame before (a run-up, where the Campbell panel's current speed
//! moves every frame, draws every frame whole as before and pays only for the hash), draws
//! the texture again when it holds another key, and counts how often each happened.

use std::hash::{Hash, Hasher};

use super::layer_cache::layer_key;
use super::mesh::Vertex2;

/// How often the backdrop was drawn, copied, or left out (the frame drawn whole).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct BackdropStats {
    /// Frames that drew the backdrop into its texture (then copied it).
    pub drawn: u64,
    /// Frames that copied the backdrop drawn for an earlier frame.
    pub reused: u64,
    /// Frames drawn whole: the still parts had changed since the frame before.
    pub whole: u64,
}

/// The still parts' texture (their text is laid out by an egui context of its own, whose
/// textures the renderer's still-text batch keeps).
pub(super) struct Backdrop {
    texture: Option<(wgpu::Texture, wgpu::TextureView, [u32; 2])>,
    /// The key of the frame before.
    last: Option<u64>,
    /// The key of what the texture holds.
    held: Option<u64>,
    pub(super) stats: BackdropStats,
}

/// What a frame does with the backdrop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Use {
    /// Draw the still parts into the texture, then copy it.
    Draw,
    /// Copy the texture as it is.
    Copy,
    /// Draw the frame whole.
    Whole,
}

impl Backdrop {
    pub(super) fn new() -> Self {
        Self {
            texture: None,
            last: None,
            held: None,
            stats: BackdropStats::default(),
        }
    }

    /// The key of a frame's still parts: the panels' still triangles, the still text's
    /// primitives, the scale and the size; `None` when it cannot be trusted (a paint
    /// callback, or a texture replaced whole this frame).
    pub(super) fn key(
        flat: &[Vertex2],
        primitives: &[egui::ClippedPrimitive],
        textures: &egui::TexturesDelta,
        pixels_per_point: f32,
        size: [u32; 2],
    ) -> Option<u64> {
        if textures.set.values().flatten().any(|d| d.pos.is_none()) {
            return None;
        }
        let text = layer_key(primitives, pixels_per_point, size)?;
        let mut h = std::collections::hash_map::DefaultHasher::new();
        text.hash(&mut h);
        bytemuck::cast_slice::<Vertex2, u8>(flat).hash(&mut h);
        Some(h.finish())
    }

    /// What a frame of `size` with the still parts' `key` does (`copyable`: its target can
    /// be copied into); counts it.
    pub(super) fn decide(&mut self, key: Option<u64>, size: [u32; 2], copyable: bool) -> Use {
        let steady = copyable && key.is_some() && key == self.last;
        self.last = key;
        let use_ = if !steady {
            Use::Whole
        } else if self.held == key && self.texture.as_ref().is_some_and(|t| t.2 == size) {
            Use::Copy
        } else {
            Use::Draw
        };
        match use_ {
            Use::Whole => self.stats.whole += 1,
            Use::Copy => self.stats.reused += 1,
            Use::Draw => {
                self.stats.drawn += 1;
                self.held = key;
            }
        }
        use_
    }

    /// The texture (made anew when the size changed), to draw the still parts into.
    pub(super) fn view(
        &mut self,
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        size: [u32; 2],
    ) -> &wgpu::TextureView {
        if self.texture.as_ref().is_some_and(|t| t.2 != size) {
            self.texture = None;
        }
        let (_, view, _) = self.texture.get_or_insert_with(|| {
            let texture = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("backdrop"),
                size: extent(size),
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            let view = texture.create_view(&Default::default());
            (texture, view, size)
        });
        view
    }

    /// Records the copy of the texture into `target` (of the same size and format).
    pub(super) fn copy(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::Texture) {
        let Some((texture, _, size)) = &self.texture else {
            return;
        };
        encoder.copy_texture_to_texture(
            texture.as_image_copy(),
            target.as_image_copy(),
            extent(*size),
        );
    }
}

fn extent([w, h]: [u32; 2]) -> wgpu::Extent3d {
    wgpu::Extent3d {
        width: w.max(1),
        height: h.max(1),
        depth_or_array_layers: 1,
    }
}
