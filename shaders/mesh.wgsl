// Triangle meshes (also translucent planes and grid cells): expanded
// triangles, headlight Lambert shading (two-sided), optional wireframe
// overlay from barycentric coordinates. Prepended: colormap.wgsl, common.wgsl.

struct MeshIn {
    @builtin(vertex_index) index: u32,
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) value: f32,
    @location(3) rgba: vec4<f32>,
};

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) world: vec3<f32>,
    @location(3) bary: vec3<f32>,
};

@vertex
fn vs(v: MeshIn) -> MeshOut {
    var out: MeshOut;
    let world = layer.model * vec4<f32>(v.position, 1.0);
    out.clip = frame.view_proj * world;
    out.world = world.xyz;
    out.normal = (layer.model * vec4<f32>(v.normal, 0.0)).xyz;
    out.colour = layer_colour(v.rgba, v.value);
    let k = v.index % 3u;
    out.bary = vec3<f32>(f32(k == 0u), f32(k == 1u), f32(k == 2u));
    return out;
}

@fragment
fn fs(v: MeshOut) -> @location(0) vec4<f32> {
    var c = v.colour.rgb;
    if (layer.flags.y > 0.5) {
        var to_eye = -frame.eye.xyz;
        if (frame.eye.w > 0.5) {
            to_eye = frame.eye.xyz - v.world;
        }
        let n = normalize(v.normal);
        let l = abs(dot(n, normalize(to_eye)));
        c = c * (0.3 + 0.7 * l);
    }
    if (layer.flags.x > 0.5) {
        let d = fwidth(v.bary);
        let e = smoothstep(vec3<f32>(0.0), d * 1.2, v.bary);
        let edge = 1.0 - min(min(e.x, e.y), e.z);
        c = mix(c, vec3<f32>(0.08, 0.08, 0.1), edge * 0.8);
    }
    return vec4<f32>(c, v.colour.a);
}
