// Line segments of a given width in pixels (polylines, arrows, axes): one
// instance per segment, a screen-space quad with square caps. Prepended: colormap.wgsl,
// common.wgsl.

struct LineIn {
    @builtin(vertex_index) corner: u32,
    @location(0) a: vec3<f32>,
    @location(1) b: vec3<f32>,
    @location(2) value: f32,
    @location(3) rgba: vec4<f32>,
};

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
};

@vertex
fn vs(v: LineIn) -> LineOut {
    var out: LineOut;
    var ca = frame.view_proj * layer.model * vec4<f32>(v.a, 1.0);
    var cb = frame.view_proj * layer.model * vec4<f32>(v.b, 1.0);
    // Clip against the near plane (w small) so the quad stays finite.
    let eps = 1e-4;
    if (ca.w < eps && cb.w < eps) {
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
        out.colour = vec4<f32>(0.0);
        return out;
    }
    if (ca.w < eps) {
        ca = mix(ca, cb, (eps - ca.w) / (cb.w - ca.w));
    }
    if (cb.w < eps) {
        cb = mix(cb, ca, (eps - cb.w) / (ca.w - cb.w));
    }
    let px = frame.viewport.xy;
    let sa = ca.xy / ca.w * px * 0.5;
    let sb = cb.xy / cb.w * px * 0.5;
    var dir = sb - sa;
    let len = length(dir);
    dir = select(vec2<f32>(1.0, 0.0), dir / len, len > 1e-6);
    let side = vec2<f32>(-dir.y, dir.x);
    let k = v.corner % 6u;
    // Corners: (end, side) for two triangles.
    var ends = array<f32, 6>(0.0, 1.0, 1.0, 0.0, 1.0, 0.0);
    var sides = array<f32, 6>(-1.0, -1.0, 1.0, -1.0, 1.0, 1.0);
    // Width in pixels: the layer's (flags.z) times the frame's scale.
    let w = 0.5 * layer.flags.z * frame.viewport.w;
    let at_b = ends[k] > 0.5;
    let c = select(ca, cb, at_b);
    let extra = side * sides[k] * w + dir * select(-w, w, at_b);
    let ndc = extra * 2.0 / px;
    out.clip = vec4<f32>(c.xy + ndc * c.w, c.z, c.w);
    out.colour = layer_colour(v.rgba, v.value);
    return out;
}

@fragment
fn fs(v: LineOut) -> @location(0) vec4<f32> {
    return v.colour;
}
