// Per-frame and per-layer uniforms shared by the renderers.
// Keep in sync: FrameUniform / LayerUniform in src/render/gpu.rs.

struct Frame {
    view_proj: mat4x4<f32>,
    // xyz: eye position (perspective) or view direction (orthographic); w: 1 or 0.
    eye: vec4<f32>,
    // x, y: viewport size in pixels; z: point size in pixels; w: line width scale.
    viewport: vec4<f32>,
};

struct Layer {
    model: mat4x4<f32>,
    // Uniform colour (sRGB, alpha = opacity).
    tint: vec4<f32>,
    // x: value at the low end, y: at the high end, z: colour source
    // (0 uniform tint, 1 per-vertex rgba, 2 value through the map), w: map (1 viridis, 2 turbo).
    range: vec4<f32>,
    // x: 1 = wireframe overlay (meshes), y: 1 = lit (meshes), z: line width in
    // pixels (lines), w: point size factor (points; 0 = 1).
    flags: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;
@group(1) @binding(0) var<uniform> layer: Layer;

// The colour of a vertex: tint, its rgba, or its value through the map.
// Points without a value (uploaded as -3e38: NO_VALUE in gpu.rs; a NaN
// test is not reliable in WGSL) are grey.
fn layer_colour(rgba: vec4<f32>, value: f32) -> vec4<f32> {
    let src = u32(layer.range.z + 0.5);
    if (src == 1u) {
        return vec4<f32>(rgba.rgb, rgba.a * layer.tint.a);
    }
    if (src == 2u) {
        if (value < -1.0e38) {
            return vec4<f32>(0.55, 0.55, 0.55, layer.tint.a);
        }
        let span = layer.range.y - layer.range.x;
        let t = select(0.5, (value - layer.range.x) / span, abs(span) > 1e-30);
        return vec4<f32>(colormap(u32(layer.range.w + 0.5), t), layer.tint.a);
    }
    return layer.tint;
}
