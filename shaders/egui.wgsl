// rotorscope's egui meshes (text, the overlay's widgets): egui-wgpu 0.37's `egui.wgsl`
// (MIT OR Apache-2.0) with only its hardware-filtered path. egui's shader also carries a
// manual bilinear path (four `textureLoad`s and integer wrap-mode arithmetic) behind a
// uniform `if`; a software rasteriser such as llvmpipe runs both sides of that `if` for every
// block of pixels and keeps one, which made each glyph triangle cost ~7 µs. The arithmetic
// of the path kept is egui's, step by step, so the pixels are the same.
//
// Vertices: egui's, in points (`pos`), texture coordinates, colour as sRGB-gamma RGBA8 with
// premultiplied alpha. Blending (set by the pipeline): premultiplied over.

struct Locals {
    // The target's size in points (pixels / pixels per point); `pad` keeps 16 bytes.
    screen_size: vec2<f32>,
    pad: vec2<u32>,
};
@group(0) @binding(0) var<uniform> r_locals: Locals;

@group(1) @binding(0) var r_tex_color: texture_2d<f32>;
@group(1) @binding(1) var r_tex_sampler: sampler;

struct VertexOutput {
    @location(0) tex_coord: vec2<f32>,
    @location(1) color: vec4<f32>, // gamma 0-1
    @builtin(position) position: vec4<f32>,
};

// 0-1 linear from 0-1 sRGB gamma
fn linear_from_gamma_rgb(srgb: vec3<f32>) -> vec3<f32> {
    let cutoff = srgb < vec3<f32>(0.04045);
    let lower = srgb / vec3<f32>(12.92);
    let higher = pow((srgb + vec3<f32>(0.055)) / vec3<f32>(1.055), vec3<f32>(2.4));
    return select(higher, lower, cutoff);
}

// [u8; 4] sRGB as u32 -> [r, g, b, a] in 0-1
fn unpack_color(color: u32) -> vec4<f32> {
    return vec4<f32>(
        f32(color & 255u),
        f32((color >> 8u) & 255u),
        f32((color >> 16u) & 255u),
        f32((color >> 24u) & 255u),
    ) / 255.0;
}

fn position_from_screen(screen_pos: vec2<f32>) -> vec4<f32> {
    return vec4<f32>(
        2.0 * screen_pos.x / r_locals.screen_size.x - 1.0,
        1.0 - 2.0 * screen_pos.y / r_locals.screen_size.y,
        0.0,
        1.0,
    );
}

@vertex
fn vs_main(
    @location(0) a_pos: vec2<f32>,
    @location(1) a_tex_coord: vec2<f32>,
    @location(2) a_color: u32,
) -> VertexOutput {
    var out: VertexOutput;
    out.tex_coord = a_tex_coord;
    out.color = unpack_color(a_color);
    out.position = position_from_screen(a_pos);
    return out;
}

// The targets are sRGB (they convert to sRGB themselves), so the output is linear.
@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    let tex_gamma = textureSample(r_tex_color, r_tex_sampler, in.tex_coord);
    let out_color_gamma = in.color * tex_gamma;
    let out_color_linear = linear_from_gamma_rgb(out_color_gamma.rgb);
    return vec4<f32>(out_color_linear, out_color_gamma.a);
}
