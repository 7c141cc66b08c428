// Copies the offscreen 3D view into egui's render pass: one full-screen
// triangle sampling the colour target. The offscreen target holds
// sRGB-encoded colours; `fs_linear` decodes them for an sRGB target.
// Prepended: colormap.wgsl (srgb_to_linear).

@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var scene_sampler: sampler;

struct BlitOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs(@builtin(vertex_index) i: u32) -> BlitOut {
    var out: BlitOut;
    let x = f32((i << 1u) & 2u);
    let y = f32(i & 2u);
    out.clip = vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, 0.0, 1.0);
    out.uv = vec2<f32>(x, y);
    return out;
}

@fragment
fn fs(v: BlitOut) -> @location(0) vec4<f32> {
    return textureSample(scene, scene_sampler, v.uv);
}

@fragment
fn fs_linear(v: BlitOut) -> @location(0) vec4<f32> {
    let c = textureSample(scene, scene_sampler, v.uv);
    return vec4<f32>(srgb_to_linear(c.rgb), c.a);
}
