// Colour maps, prepended to every shader that colours by value.
// Keep in sync: src/render/colormap.rs holds the same stops (a test parses
// this file and compares, and a GPU test compares rendered pixels).
// Nine stops each, t = 0, 1/8, ..., 1 (sRGB-encoded values read off the
// published maps), interpolated linearly; renderers output sRGB values.

const VIRIDIS = array<vec3<f32>, 9>(
    vec3<f32>(0.267, 0.005, 0.329),
    vec3<f32>(0.275, 0.194, 0.497),
    vec3<f32>(0.213, 0.359, 0.552),
    vec3<f32>(0.153, 0.498, 0.558),
    vec3<f32>(0.122, 0.633, 0.530),
    vec3<f32>(0.288, 0.761, 0.428),
    vec3<f32>(0.626, 0.854, 0.223),
    vec3<f32>(0.815, 0.882, 0.110),
    vec3<f32>(0.993, 0.906, 0.144),
);

const TURBO = array<vec3<f32>, 9>(
    vec3<f32>(0.190, 0.072, 0.232),
    vec3<f32>(0.270, 0.408, 0.875),
    vec3<f32>(0.158, 0.683, 0.970),
    vec3<f32>(0.106, 0.897, 0.710),
    vec3<f32>(0.643, 0.988, 0.235),
    vec3<f32>(0.942, 0.800, 0.227),
    vec3<f32>(0.981, 0.510, 0.133),
    vec3<f32>(0.823, 0.192, 0.020),
    vec3<f32>(0.478, 0.016, 0.012),
);

// map: 1 viridis, 2 turbo. t is clamped to [0, 1].
fn colormap(map: u32, t_in: f32) -> vec3<f32> {
    let t = clamp(t_in, 0.0, 1.0) * 8.0;
    let i = min(u32(floor(t)), 7u);
    let f = t - f32(i);
    // Copied into function memory: indexed at run time.
    var stops = VIRIDIS;
    if (map == 2u) {
        stops = TURBO;
    }
    return mix(stops[i], stops[i + 1u], f);
}

// sRGB-encoded colour to the linear values an sRGB target expects.
fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}
