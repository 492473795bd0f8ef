//! The wgpu renderer: turns a [`Drawing`] (plain geometry from [`crate::scene`]) into pixels,
//! in a window's surface or in an offscreen texture read back to PNG: one [`Renderer::render`]
//! serves both.
//!
//! A frame is one pass into its colour target: the 3D scene (lit triangles with a depth
//! buffer; see-through spools drawn after the opaque parts without depth writes), then the 2D
//! panels (orbits, spectrum, Campbell diagram, scale bar; pixel-space triangles) with egui's
//! text and widgets on top (`egui_paint`). Where the panels' still parts are handed over
//! apart ([`Overlay::backdrop`], the export), a frame starts from a copy of them drawn once
//! (`backdrop`) instead of the background colour, and draws the rest on top. Shaders live
//! in `shaders/*.wgsl` and are embedded at build time ([`SHADERS`]).

mod backdrop;
mod egui_paint;
pub mod gpu;
mod layer_cache;
pub mod mesh;
mod offscreen;
mod panels;

use std::f32::consts::PI;

use glam::{Mat4, Vec3, Vec4};
use wgpu::util::DeviceExt;

use crate::scene::Drawing;
use mesh::{Mesh2, Mesh3, Vertex2, Vertex3};

pub use backdrop::BackdropStats;
pub use egui_paint::EGUI_SHADER;
pub use layer_cache::{BLIT_SHADER, LayerCache};
pub use offscreen::{
    FORMAT, FramePixels, Headless, Offscreen, RenderError, RenderTimes, stage_list, text_scale,
};
pub use panels::Layout;

/// The 3D scene's shader.
pub const SCENE_SHADER: &str = include_str!("../../shaders/scene.wgsl");
/// The 2D panels' shader.
pub const FLAT_SHADER: &str = include_str!("../../shaders/flat.wgsl");
/// Every shader, by file name.
pub const SHADERS: [(&str, &str); 4] = [
    ("scene.wgsl", SCENE_SHADER),
    ("flat.wgsl", FLAT_SHADER),
    ("blit.wgsl", BLIT_SHADER),
    ("egui.wgsl", EGUI_SHADER),
];

/// Background colour (linear RGB), of the 3D view and the panels alike: the panels are
/// framed, not filled, since large blended fills cost a software rasteriser dearly.
pub const BACKGROUND: [f64; 3] = [0.016, 0.019, 0.027];

/// A rectangle in pixels (origin top left).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rect {
    /// Left, px.
    pub x: f32,
    /// Top, px.
    pub y: f32,
    /// Width, px.
    pub w: f32,
    /// Height, px.
    pub h: f32,
}

impl Rect {
    /// A rectangle from its corner and size.
    pub fn new(x: f32, y: f32, w: f32, h: f32) -> Self {
        Self { x, y, w, h }
    }

    /// `[x0, y0, x1, y1]`.
    pub fn corners(&self) -> [f32; 4] {
        [self.x, self.y, self.x + self.w, self.y + self.h]
    }

    /// Whether `p` (px) lies inside.
    pub fn contains(&self, p: [f32; 2]) -> bool {
        p[0] >= self.x && p[0] <= self.x + self.w && p[1] >= self.y && p[1] <= self.y + self.h
    }
}

/// An orbiting camera around the scene's centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Rotation about the vertical axis, rad (0: looking along −Z, the rotor axis across).
    pub yaw: f32,
    /// Elevation, rad.
    pub pitch: f32,
    /// Zoom factor (1: the whole machine fits).
    pub zoom: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            yaw: -0.38,
            pitch: 0.30,
            zoom: 1.0,
        }
    }
}

/// Vertical field of view, rad.
const FOV_Y: f32 = 28.0 * PI / 180.0;

impl Camera {
    /// View-projection matrix and eye position for a scene with `bounds` (world m) seen in a
    /// viewport of the given aspect ratio (width / height).
    pub fn matrices(&self, bounds: [[f32; 3]; 2], aspect: f32) -> (Mat4, Vec3) {
        let lo = Vec3::from_array(bounds[0]);
        let hi = Vec3::from_array(bounds[1]);
        let (lo, hi) = if lo.x.is_finite() && hi.x.is_finite() {
            (lo, hi)
        } else {
            (Vec3::splat(-1.0), Vec3::splat(1.0))
        };
        let centre = 0.5 * (lo + hi);
        let half_len = 0.5 * (hi.x - lo.x).max(1e-3);
        let radius = (hi.y - lo.y).max(hi.z - lo.z).max(1e-3) * 0.5;
        let pitch = self.pitch.clamp(-1.5, 1.5);
        let dir = Vec3::new(
            self.yaw.sin() * pitch.cos(),
            pitch.sin(),
            self.yaw.cos() * pitch.cos(),
        );
        let aspect = aspect.max(0.1);
        let tan_y = (0.5 * FOV_Y).tan();
        let tan_x = tan_y * aspect;
        // Fit the length across, allowing for the yaw, and the height.
        let across = half_len * self.yaw.cos().abs() + radius * self.yaw.sin().abs();
        let dist_w = 1.08 * across / tan_x + half_len * self.yaw.sin().abs() + radius;
        let dist_h = 1.4 * radius / tan_y + radius;
        let dist = dist_w.max(dist_h) / self.zoom.max(0.05);
        let eye = centre + dir * dist;
        let view = glam::camera::rh::view::look_at_mat4(eye, centre, Vec3::Y);
        let proj = glam::camera::rh::proj::directx::perspective(
            FOV_Y,
            aspect,
            dist * 0.02,
            dist * 4.0 + 4.0 * half_len,
        );
        (proj * view, eye)
    }
}

/// Projects a world point into a viewport, px; `None` behind the camera.
pub fn project(view_proj: Mat4, viewport: Rect, p: [f32; 3]) -> Option<[f32; 2]> {
    let c = view_proj * Vec4::new(p[0], p[1], p[2], 1.0);
    if c.w <= 1e-6 {
        return None;
    }
    let (x, y) = (c.x / c.w, c.y / c.w);
    Some([
        viewport.x + 0.5 * (x + 1.0) * viewport.w,
        viewport.y + 0.5 * (1.0 - y) * viewport.h,
    ])
}

/// Where a frame goes: a texture view (a surface's or an offscreen one) and its size, px.
#[derive(Debug, Clone, Copy)]
pub struct Target<'a> {
    /// Colour target; its format is the renderer's.
    pub view: &'a wgpu::TextureView,
    /// Size, px.
    pub size: [u32; 2],
    /// The target's texture when it can be copied into (`COPY_DST`): a frame may then start
    /// from a copy of its backdrop ([`Overlay::backdrop`]).
    pub texture: Option<&'a wgpu::Texture>,
}

/// How [`Renderer::render`] started a frame: from copies of what earlier frames drew, or
/// drawing everything (the default).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStart {
    /// The frame started from a copy of the still panels' backdrop instead of a clear.
    pub backdrop: bool,
    /// The cached layer ([`Overlay::cached`]) was copied into its rectangle before the
    /// frame's pass instead of being drawn in it.
    pub layer: bool,
}

/// egui's part of a frame: tessellated shapes, texture changes, scale.
#[derive(Debug, Clone, Copy)]
pub struct Overlay<'a> {
    /// Tessellated shapes.
    pub primitives: &'a [egui::ClippedPrimitive],
    /// Texture updates.
    pub textures: &'a egui::TexturesDelta,
    /// Pixels per point.
    pub pixels_per_point: f32,
    /// A layer of egui drawn earlier into its own texture ([`LayerCache::update`]), copied
    /// under `primitives` (the viewer's control panel).
    pub cached: Option<&'a LayerCache>,
    /// The picture's still text, laid out apart by an egui context of its own (its
    /// primitives and texture changes): the panels' still parts are then kept in a backdrop
    /// copied into every frame while they stay the same ([`backdrop`]). `None`: the text is
    /// all in `primitives` and every frame is drawn whole.
    pub backdrop: Option<StillText<'a>>,
}

/// Keeps the output of the still text's egui pass `out` in `slot`: the latest pass's shapes,
/// every pass's texture changes. A frame's passes may run more than once (egui runs a pass
/// again when a widget asks for it); a texture change of an earlier run left out would leave
/// the backdrop's renderer without the font atlas the later changes update.
fn keep_still_output(slot: &mut Option<egui::FullOutput>, out: egui::FullOutput) {
    match slot {
        Some(prev) => {
            let mut textures = std::mem::take(&mut prev.textures_delta);
            textures.append(out.textures_delta);
            *prev = egui::FullOutput {
                textures_delta: textures,
                ..out
            };
        }
        None => *slot = Some(out),
    }
}

/// The still text of a frame (see [`Overlay::backdrop`]), at the overlay's scale.
#[derive(Debug, Clone, Copy)]
pub struct StillText<'a> {
    /// Tessellated shapes.
    pub primitives: &'a [egui::ClippedPrimitive],
    /// Texture updates of its context.
    pub textures: &'a egui::TexturesDelta,
}

/// How the picture is drawn (as opposed to what it shows).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Style {
    /// Name the parts in the 3D view (teaching mode).
    pub labels: bool,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct CameraUniform {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light_dir: [f32; 4],
}

/// A vertex or index buffer that grows when a frame needs more.
struct GrowBuffer {
    buffer: wgpu::Buffer,
    usage: wgpu::BufferUsages,
    label: &'static str,
}

impl GrowBuffer {
    fn new(device: &wgpu::Device, label: &'static str, usage: wgpu::BufferUsages) -> Self {
        let usage = usage | wgpu::BufferUsages::COPY_DST;
        Self {
            buffer: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 1 << 16,
                usage,
                mapped_at_creation: false,
            }),
            usage,
            label,
        }
    }

    fn write(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, data: &[u8]) {
        let need = (data.len() as u64).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
        if need > self.buffer.size() {
            self.buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(self.label),
                size: need.next_power_of_two(),
                usage: self.usage,
                mapped_at_creation: false,
            });
        }
        // Vertex and index data are f32/u32 arrays: multiples of 4 bytes, as wgpu requires.
        if !data.is_empty() {
            queue.write_buffer(&self.buffer, 0, data);
        }
    }
}

/// The renderer: pipelines, buffers and egui's renderer for one target format.
pub struct Renderer {
    format: wgpu::TextureFormat,
    opaque: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
    flat: wgpu::RenderPipeline,
    camera_buf: wgpu::Buffer,
    camera_bg: wgpu::BindGroup,
    screen_buf: wgpu::Buffer,
    screen_bg: wgpu::BindGroup,
    v_opaque: GrowBuffer,
    i_opaque: GrowBuffer,
    v_trans: GrowBuffer,
    i_trans: GrowBuffer,
    v_flat: GrowBuffer,
    mesh_opaque: Mesh3,
    mesh_trans: Mesh3,
    /// A tube's centreline on screen (`[x, y, radius]`, px) and the points given a ring
    /// (`mesh::tube_rings`), kept between frames.
    tube_screen: Vec<[f32; 3]>,
    tube_rings: Vec<usize>,
    /// The panels' triangles: the still ones (`..flat_still`) first, then the live ones.
    mesh_flat: Mesh2,
    mesh_live: Mesh2,
    flat_still: u32,
    depth: Option<(wgpu::TextureView, [u32; 2])>,
    egui_pipe: egui_paint::EguiPipeline,
    /// The overlay's (live) text and the still text (the backdrop's), each with its own
    /// textures, in buffers for this frame's pass.
    live_text: egui_paint::EguiBatch,
    still_text: egui_paint::EguiBatch,
    backdrop: Option<backdrop::Backdrop>,
    /// How the picture is drawn.
    pub style: Style,
}

pub(crate) const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

fn uniform_layout(device: &wgpu::Device, label: &str) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    })
}

/// A uniform buffer named `label` holding `contents`, its bind group layout and bind group
/// (binding 0).
fn uniform(
    device: &wgpu::Device,
    label: &str,
    contents: &[u8],
) -> (wgpu::BindGroupLayout, wgpu::Buffer, wgpu::BindGroup) {
    let layout = uniform_layout(device, label);
    let buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    });
    let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout: &layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: buf.as_entire_binding(),
        }],
    });
    (layout, buf, bg)
}

/// One of the renderer's pipelines: its shader (`vs_main`, `fs_main`), vertex layout,
/// blending and depth test.
struct PipelineSpec<'a> {
    label: &'a str,
    layout: &'a wgpu::PipelineLayout,
    module: &'a wgpu::ShaderModule,
    vb: wgpu::VertexBufferLayout<'a>,
    blend: Option<wgpu::BlendState>,
    /// Whether it writes the depth buffer and how it tests against it, in a pass with the
    /// depth buffer attached; `None` for a pass without one.
    depth: Option<(bool, wgpu::CompareFunction)>,
    /// The faces left out: the opaque solids' back faces, which their front faces always
    /// hide (they are closed and wound counter-clockwise seen from outside, see
    /// `mesh::Mesh3`): a software rasteriser then fills about half the triangles.
    cull: Option<wgpu::Face>,
}

/// Builds the pipeline `p` drawing triangles into a `format` target.
fn pipeline(
    device: &wgpu::Device,
    format: wgpu::TextureFormat,
    p: PipelineSpec<'_>,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(p.label),
        layout: Some(p.layout),
        vertex: wgpu::VertexState {
            module: p.module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(p.vb)],
        },
        fragment: Some(wgpu::FragmentState {
            module: p.module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: p.blend,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: p.cull,
            ..Default::default()
        },
        depth_stencil: p.depth.map(|(write, compare)| wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        multiview_mask: None,
        cache: None,
    })
}

impl Renderer {
    /// A renderer drawing into targets of `format` (an sRGB format: colours are linear).
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let scene = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SCENE_SHADER.into()),
        });
        let flat_sh = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("flat.wgsl"),
            source: wgpu::ShaderSource::Wgsl(FLAT_SHADER.into()),
        });
        let (camera_layout, camera_buf, camera_bg) = uniform(
            device,
            "camera",
            bytemuck::bytes_of(&CameraUniform {
                view_proj: Mat4::IDENTITY.to_cols_array_2d(),
                eye: [0.0; 4],
                light_dir: [0.0, 1.0, 0.0, 0.0],
            }),
        );
        let (screen_layout, screen_buf, screen_bg) =
            uniform(device, "screen", bytemuck::bytes_of(&[1.0f32; 4]));
        let layout3 = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&camera_layout)],
            immediate_size: 0,
        });
        let layout2 = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("flat"),
            bind_group_layouts: &[Some(&screen_layout)],
            immediate_size: 0,
        });
        let attrs3 = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let attrs2 = wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x4];
        let vb3 = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex3>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs3,
        };
        let vb2 = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex2>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs2,
        };
        let pipeline = |label, layout, module, vb, blend, depth, cull| {
            pipeline(
                device,
                format,
                PipelineSpec {
                    label,
                    layout,
                    module,
                    vb,
                    blend,
                    depth: Some(depth),
                    cull,
                },
            )
        };
        let less = wgpu::CompareFunction::Less;
        let opaque = pipeline(
            "scene opaque",
            &layout3,
            &scene,
            vb3.clone(),
            None,
            (true, less),
            Some(wgpu::Face::Back),
        );
        let blend = Some(wgpu::BlendState::ALPHA_BLENDING);
        let translucent = pipeline(
            "scene translucent",
            &layout3,
            &scene,
            vb3,
            blend,
            (false, less),
            // See-through parts show their far side.
            None,
        );
        // The panels are drawn in the same pass as the scene, over it: no depth test.
        let flat = pipeline(
            "flat",
            &layout2,
            &flat_sh,
            vb2,
            blend,
            (false, wgpu::CompareFunction::Always),
            None,
        );
        let vertex = wgpu::BufferUsages::VERTEX;
        let index = wgpu::BufferUsages::INDEX;
        Self {
            format,
            opaque,
            translucent,
            flat,
            camera_buf,
            camera_bg,
            screen_buf,
            screen_bg,
            v_opaque: GrowBuffer::new(device, "opaque vertices", vertex),
            i_opaque: GrowBuffer::new(device, "opaque indices", index),
            v_trans: GrowBuffer::new(device, "translucent vertices", vertex),
            i_trans: GrowBuffer::new(device, "translucent indices", index),
            v_flat: GrowBuffer::new(device, "panel vertices", vertex),
            mesh_opaque: Mesh3::default(),
            mesh_trans: Mesh3::default(),
            tube_screen: Vec::new(),
            tube_rings: Vec::new(),
            mesh_flat: Mesh2::default(),
            mesh_live: Mesh2::default(),
            flat_still: 0,
            depth: None,
            backdrop: None,
            egui_pipe: egui_paint::EguiPipeline::new(device, format, true),
            live_text: egui_paint::EguiBatch::new(device, format, "live text"),
            still_text: egui_paint::EguiBatch::new(device, format, "still text"),
            style: Style::default(),
        }
    }

    /// The target format.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Adds the picture's text (overlay, panel titles and axes, scale bar, part names) to
    /// egui painters: what stays the same at a constant speed to `still`, what moves to
    /// `live` (they may be one); `pixels_per_point` converts the layout's pixels to egui
    /// points.
    pub fn paint_text(
        &self,
        still: &egui::Painter,
        live: &egui::Painter,
        drawing: &Drawing,
        layout: &Layout,
        camera: &Camera,
        pixels_per_point: f32,
    ) {
        panels::paint_text(
            still,
            live,
            drawing,
            layout,
            camera,
            self.style,
            pixels_per_point,
        );
    }

    /// [`Renderer::paint_text`] with the still text laid out apart by the egui context
    /// `still` (for [`Overlay::backdrop`]) and the live text on `live`, inside `live`'s pass:
    /// `still` sees the same screen at the same scale and clips as `live` does. Its output
    /// is left in `out` (with the texture changes of earlier runs of this frame's pass).
    #[allow(clippy::too_many_arguments)]
    pub fn paint_text_apart(
        &self,
        still: &egui::Context,
        live: &egui::Painter,
        drawing: &Drawing,
        layout: &Layout,
        camera: &Camera,
        pixels_per_point: f32,
        out: &mut Option<egui::FullOutput>,
    ) {
        let mut raw = egui::RawInput {
            screen_rect: Some(live.ctx().viewport_rect()),
            ..Default::default()
        };
        raw.viewports.insert(
            egui::ViewportId::ROOT,
            egui::ViewportInfo {
                native_pixels_per_point: Some(pixels_per_point),
                ..Default::default()
            },
        );
        let pass = still.run_ui(raw, |s| {
            self.paint_text(
                &s.painter().with_clip_rect(live.clip_rect()),
                live,
                drawing,
                layout,
                camera,
                pixels_per_point,
            );
        });
        keep_still_output(out, pass);
    }

    /// A depth buffer of the target's `size` (px), made anew only when the size changed.
    fn ensure_depth(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        let [w, h] = size;
        if self.depth.as_ref().is_none_or(|(_, s)| *s != size) {
            let tex = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("depth"),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            });
            let view = tex.create_view(&Default::default());
            self.depth = Some((view, size));
        }
    }

    /// Tessellates the drawing's 3D parts and panels; returns the camera's view-projection
    /// matrix and eye position.
    fn build_meshes(
        &mut self,
        drawing: &Drawing,
        layout: &Layout,
        camera: &Camera,
    ) -> (Mat4, Vec3) {
        self.mesh_opaque.clear();
        self.mesh_trans.clear();
        let v3 = layout.view3d;
        let (view_proj, eye) = camera.matrices(drawing.bounds, v3.w / v3.h.max(1.0));
        // A length's size on screen: the length over its depth (the clip w of a perspective
        // projection) times the viewport's pixels per unit of tan(angle).
        let px_per_tan = 0.5 * v3.h / (0.5 * FOV_Y).tan();
        for t in drawing.tubes.iter().chain(&drawing.ghosts) {
            // Each centreline point on screen (px), for the rings it needs.
            self.tube_screen.clear();
            for (p, r) in t.points.iter().zip(&t.radius) {
                let clip = view_proj * Vec3::from_array(*p).extend(1.0);
                let px = if clip.w > 1e-6 {
                    [
                        0.5 * v3.w * clip.x / clip.w,
                        0.5 * v3.h * clip.y / clip.w,
                        r * px_per_tan / clip.w,
                    ]
                } else {
                    [f32::NAN; 3]
                };
                self.tube_screen.push(px);
            }
            mesh::tube_rings(&self.tube_screen, &mut self.tube_rings);
            let mesh = if t.translucent {
                &mut self.mesh_trans
            } else {
                &mut self.mesh_opaque
            };
            mesh.tube(t, &self.tube_rings);
        }
        for b in &drawing.bodies {
            self.mesh_opaque.annulus(b);
        }
        for b in &drawing.balls {
            let w = (view_proj * Vec3::from_array(b.center).extend(1.0)).w;
            let radius_px = b.radius * px_per_tan / w.max(1e-6);
            self.mesh_opaque.ball(b, mesh::ball_detail(radius_px));
        }
        self.mesh_flat.clear();
        self.mesh_live.clear();
        panels::build(
            &mut self.mesh_flat,
            &mut self.mesh_live,
            drawing,
            layout,
            view_proj,
        );
        self.flat_still = self.mesh_flat.vertices.len() as u32;
        self.mesh_flat
            .vertices
            .extend_from_slice(&self.mesh_live.vertices);
        (view_proj, eye)
    }

    /// Writes the uniforms and the meshes into their GPU buffers.
    fn upload(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        [w, h]: [u32; 2],
        view_proj: Mat4,
        eye: Vec3,
    ) {
        let cam = CameraUniform {
            view_proj: view_proj.to_cols_array_2d(),
            eye: [eye.x, eye.y, eye.z, 1.0],
            light_dir: Vec3::new(-0.35, 0.85, 0.55)
                .normalize()
                .extend(0.0)
                .to_array(),
        };
        queue.write_buffer(&self.camera_buf, 0, bytemuck::bytes_of(&cam));
        queue.write_buffer(
            &self.screen_buf,
            0,
            bytemuck::bytes_of(&[w as f32, h as f32, 0.0, 0.0]),
        );
        self.v_opaque.write(
            device,
            queue,
            bytemuck::cast_slice(&self.mesh_opaque.vertices),
        );
        self.i_opaque.write(
            device,
            queue,
            bytemuck::cast_slice(&self.mesh_opaque.indices),
        );
        self.v_trans.write(
            device,
            queue,
            bytemuck::cast_slice(&self.mesh_trans.vertices),
        );
        self.i_trans.write(
            device,
            queue,
            bytemuck::cast_slice(&self.mesh_trans.indices),
        );
        self.v_flat.write(
            device,
            queue,
            bytemuck::cast_slice(&self.mesh_flat.vertices),
        );
    }

    /// Draws one frame into `target` through `encoder` (the caller submits): the 3D scene
    /// in `layout.view3d`, the panels, then egui's `overlay`. With the still text apart
    /// (`overlay.backdrop`) and a target that can be copied into, the frame starts from a
    /// copy of the still panels when they are those of the frame before (see `backdrop`).
    /// Returns how the frame was started ([`FrameStart`]).
    #[allow(clippy::too_many_arguments)]
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: Target<'_>,
        layout: &Layout,
        drawing: &Drawing,
        camera: &Camera,
        overlay: Overlay<'_>,
    ) -> FrameStart {
        let [w, h] = target.size;
        if w == 0 || h == 0 {
            return FrameStart::default();
        }
        self.ensure_depth(device, target.size);
        let v3 = layout.view3d;
        let (view_proj, eye) = self.build_meshes(drawing, layout, camera);
        self.upload(device, queue, [w, h], view_proj, eye);

        // egui's textures and buffers.
        self.live_text
            .update_textures(device, queue, overlay.textures);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [w, h],
            pixels_per_point: overlay.pixels_per_point,
        };
        self.egui_pipe.set_screen(queue, &screen);
        self.live_text
            .prepare(device, queue, overlay.primitives, &screen);

        // The still parts: copied from the backdrop when they are those of the frame before
        // (drawn into it first if it holds others), else drawn with the rest.
        let flat_still = self.flat_still;
        let n_flat = self.mesh_flat.vertices.len() as u32;
        let depth_view = self.depth.as_ref().map(|(v, _)| v);
        let mut copied = false;
        if let Some(still) = overlay.backdrop {
            let bd = self.backdrop.get_or_insert_with(backdrop::Backdrop::new);
            self.still_text
                .update_textures(device, queue, still.textures);
            let key = backdrop::Backdrop::key(
                &self.mesh_flat.vertices[..flat_still as usize],
                still.primitives,
                still.textures,
                overlay.pixels_per_point,
                [w, h],
            );
            let u = bd.decide(key, [w, h], target.texture.is_some());
            // The still text's buffers, where it is drawn this frame.
            if u != backdrop::Use::Copy {
                self.still_text
                    .prepare(device, queue, still.primitives, &screen);
            }
            if u == backdrop::Use::Draw {
                let view = bd.view(device, self.format, [w, h]);
                let mut pass = begin_pass(encoder, "backdrop", view, depth_view, true);
                if flat_still > 0 {
                    pass.set_pipeline(&self.flat);
                    pass.set_bind_group(0, &self.screen_bg, &[]);
                    pass.set_vertex_buffer(0, self.v_flat.buffer.slice(..));
                    pass.draw(0..flat_still, 0..1);
                }
                self.still_text.draw(&mut pass, &self.egui_pipe, [w, h]);
            }
            if let (backdrop::Use::Draw | backdrop::Use::Copy, Some(t)) = (u, target.texture) {
                bd.copy(encoder, t);
                copied = true;
            }
        }

        // The cached layer over the backdrop's copy, copied too (the pass then loads the
        // target and leaves the layer's rectangle alone); over a cleared target it is drawn.
        let mut layer_copied = false;
        if let (true, Some(layer), Some(t)) = (copied, overlay.cached, target.texture) {
            layer_copied = layer.copy_into(encoder, t);
        }

        // One pass (a software rasteriser pays for every extra load and store of the target):
        // the 3D scene in its viewport, then the panels and egui over the whole target.
        let mut pass = begin_pass(encoder, "frame", target.view, depth_view, !copied);
        // The 3D viewport, clipped to the target.
        let x0 = v3.x.clamp(0.0, w as f32);
        let y0 = v3.y.clamp(0.0, h as f32);
        let x1 = (v3.x + v3.w).clamp(0.0, w as f32);
        let y1 = (v3.y + v3.h).clamp(0.0, h as f32);
        if x1 - x0 >= 1.0 && y1 - y0 >= 1.0 {
            pass.set_viewport(v3.x, v3.y, v3.w, v3.h, 0.0, 1.0);
            pass.set_scissor_rect(
                x0 as u32,
                y0 as u32,
                ((x1 - x0) as u32).max(1),
                ((y1 - y0) as u32).max(1),
            );
            pass.set_bind_group(0, &self.camera_bg, &[]);
            if !self.mesh_opaque.indices.is_empty() {
                pass.set_pipeline(&self.opaque);
                pass.set_vertex_buffer(0, self.v_opaque.buffer.slice(..));
                pass.set_index_buffer(self.i_opaque.buffer.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..self.mesh_opaque.indices.len() as u32, 0, 0..1);
            }
            if !self.mesh_trans.indices.is_empty() {
                pass.set_pipeline(&self.translucent);
                pass.set_vertex_buffer(0, self.v_trans.buffer.slice(..));
                pass.set_index_buffer(self.i_trans.buffer.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..self.mesh_trans.indices.len() as u32, 0, 0..1);
            }
        }
        pass.set_viewport(0.0, 0.0, w as f32, h as f32, 0.0, 1.0);
        pass.set_scissor_rect(0, 0, w, h);
        let first = if copied { flat_still } else { 0 };
        if n_flat > first {
            pass.set_pipeline(&self.flat);
            pass.set_bind_group(0, &self.screen_bg, &[]);
            pass.set_vertex_buffer(0, self.v_flat.buffer.slice(..));
            pass.draw(first..n_flat, 0..1);
        }
        if overlay.backdrop.is_some() && !copied {
            self.still_text.draw(&mut pass, &self.egui_pipe, [w, h]);
        }
        if let (Some(layer), false) = (overlay.cached, layer_copied) {
            layer.draw(&mut pass);
            pass.set_scissor_rect(0, 0, w, h);
        }
        self.live_text.draw(&mut pass, &self.egui_pipe, [w, h]);
        drop(pass);
        self.live_text.free_textures(overlay.textures);
        if let Some(still) = overlay.backdrop {
            self.still_text.free_textures(still.textures);
        }
        FrameStart {
            backdrop: copied,
            layer: layer_copied,
        }
    }

    /// How often the backdrop was drawn, copied or left out so far (zeros if no frame had
    /// one).
    pub fn backdrop_stats(&self) -> BackdropStats {
        self.backdrop.as_ref().map(|b| b.stats).unwrap_or_default()
    }
}

/// Begins a render pass into `view` (cleared to the background when `clear`, else loaded)
/// with the depth buffer `depth` cleared and discarded.
fn begin_pass(
    encoder: &mut wgpu::CommandEncoder,
    label: &'static str,
    view: &wgpu::TextureView,
    depth: Option<&wgpu::TextureView>,
    clear: bool,
) -> wgpu::RenderPass<'static> {
    let [r, g, b] = BACKGROUND;
    let load = if clear {
        wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a: 1.0 })
    } else {
        wgpu::LoadOp::Load
    };
    encoder
        .begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(label),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load,
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: depth.map(|view| wgpu::RenderPassDepthStencilAttachment {
                view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        })
        .forget_lifetime()
}
