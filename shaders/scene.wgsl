// rotorscope 3D scene: shafts, disks, bearing races and balls, lit per vertex (Gouraud) by
// one key light, a sky/ground ambient term and a specular highlight: cheap per pixel, which
// matters on software rasterisers. Positions are world metres; colours are linear RGB
// written to an sRGB target.

struct Camera {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,
};

@group(0) @binding(0) var<uniform> camera: Camera;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = camera.view_proj * vec4<f32>(v.position, 1.0);
    var n = normalize(v.normal);
    let to_eye = normalize(camera.eye.xyz - v.position);
    // Light both faces of thin or see-through parts.
    if (dot(n, to_eye) < 0.0) {
        n = -n;
    }
    let l = normalize(camera.light_dir.xyz);
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + to_eye);
    let specular = pow(max(dot(n, h), 0.0), 40.0) * 0.35;
    let ambient = mix(0.18, 0.32, 0.5 + 0.5 * n.y);
    out.color = vec4<f32>(v.color.rgb * (ambient + 0.75 * diffuse) + vec3<f32>(specular), v.color.a);
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    return v.color;
}
