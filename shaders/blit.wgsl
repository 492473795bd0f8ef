// Copies a cached layer into the frame, texel for pixel, inside the scissor rectangle that the
// draw sets: the viewer's control panel, drawn by egui into its own texture only when it
// changes (render/layer_cache.rs). Both textures have the frame's format, so a texel loads
// (decoded from sRGB) and stores (encoded again) as the value egui wrote.

@group(0) @binding(0) var layer: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    // One triangle over the whole target: (-1, -1), (3, -1), (-1, 3).
    let x = f32((i << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(i & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 0.0, 1.0);
}

@fragment
fn fs_main(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    return textureLoad(layer, vec2<i32>(p.xy), 0);
}
