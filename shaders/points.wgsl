// Point clouds as screen-space round splats: one instance per point, six
// vertices (two triangles) per instance. Prepended: colormap.wgsl, common.wgsl.

struct PointIn {
    @builtin(vertex_index) corner: u32,
    @location(0) position: vec3<f32>,
    @location(1) value: f32,
    @location(2) rgba: vec4<f32>,
};

struct PointOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
    @location(1) uv: vec2<f32>,
};

const CORNERS = array<vec2<f32>, 6>(
    vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
    vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
);

@vertex
fn vs(v: PointIn) -> PointOut {
    var out: PointOut;
    var corners = CORNERS;
    let uv = corners[v.corner % 6u];
    let clip = frame.view_proj * layer.model * vec4<f32>(v.position, 1.0);
    // The frame's point size, times the layer's factor (flags.w, 0 = 1).
    let half_px = 0.5 * frame.viewport.z * select(1.0, layer.flags.w, layer.flags.w > 0.0);
    let ndc_offset = uv * half_px * 2.0 / frame.viewport.xy;
    out.clip = vec4<f32>(clip.xy + ndc_offset * clip.w, clip.z, clip.w);
    out.colour = layer_colour(v.rgba, v.value);
    out.uv = uv;
    return out;
}

@fragment
fn fs(v: PointOut) -> @location(0) vec4<f32> {
    if (dot(v.uv, v.uv) > 1.0) {
        discard;
    }
    return v.colour;
}
