//! Colour maps on the CPU, mirroring `shaders/colormap.wgsl` stop for stop
//! (legends, swatches and tests use these; the GPU colours points and
//! meshes). Keep in sync: a test parses the WGSL tables and compares, and the
//! headless render test compares pixels.

/// Which colour map a scalar layer uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Colormap {
    #[default]
    Viridis,
    Turbo,
}

impl Colormap {
    /// The index the shaders take (`colormap(map, t)`).
    pub fn shader_index(self) -> u32 {
        match self {
            Colormap::Viridis => 1,
            Colormap::Turbo => 2,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Colormap::Viridis => "viridis",
            Colormap::Turbo => "turbo",
        }
    }
    pub fn stops(self) -> &'static [[f32; 3]; 9] {
        match self {
            Colormap::Viridis => &VIRIDIS,
            Colormap::Turbo => &TURBO,
        }
    }
    /// sRGB colour (0..1) at `t` (clamped to 0..1), as the shader computes it.
    pub fn eval(self, t: f32) -> [f32; 3] {
        let s = self.stops();
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * 8.0;
        let i = (t.floor() as usize).min(7);
        let f = t - i as f32;
        let (a, b) = (s[i], s[i + 1]);
        [
            a[0] + (b[0] - a[0]) * f,
            a[1] + (b[1] - a[1]) * f,
            a[2] + (b[2] - a[2]) * f,
        ]
    }
    /// 8-bit sRGB at `t`.
    pub fn eval_u8(self, t: f32) -> [u8; 3] {
        let c = self.eval(t);
        c.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8)
    }
}

/// Keep in sync: `VIRIDIS` in shaders/colormap.wgsl.
pub const VIRIDIS: [[f32; 3]; 9] = [
    [0.267, 0.005, 0.329],
    [0.275, 0.194, 0.497],
    [0.213, 0.359, 0.552],
    [0.153, 0.498, 0.558],
    [0.122, 0.633, 0.530],
    [0.288, 0.761, 0.428],
    [0.626, 0.854, 0.223],
    [0.815, 0.882, 0.110],
    [0.993, 0.906, 0.144],
];

/// Keep in sync: `TURBO` in shaders/colormap.wgsl.
pub const TURBO: [[f32; 3]; 9] = [
    [0.190, 0.072, 0.232],
    [0.270, 0.408, 0.875],
    [0.158, 0.683, 0.970],
    [0.106, 0.897, 0.710],
    [0.643, 0.988, 0.235],
    [0.942, 0.800, 0.227],
    [0.981, 0.510, 0.133],
    [0.823, 0.192, 0.020],
    [0.478, 0.016, 0.012],
];

/// Distinct colours for categories (view indices, methods), 8-bit sRGB.
pub const CATEGORICAL: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

pub fn categorical(i: usize) -> [u8; 3] {
    CATEGORICAL[i % CATEGORICAL.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The nine `vec3<f32>(r, g, b)` of `name` in the WGSL source.
    fn wgsl_table(src: &str, name: &str) -> Vec<[f32; 3]> {
        let start = src
            .find(&format!("const {name} = array<vec3<f32>, 9>("))
            .unwrap_or_else(|| panic!("{name} table not found in colormap.wgsl"));
        let body = &src[start..];
        let end = body.find(");").unwrap();
        let mut out = Vec::new();
        // The first piece ends in the array type `array<vec3<f32>, 9>(`.
        for part in body[..end].split("vec3<f32>(").skip(1) {
            let inner = part.split(')').next().unwrap();
            let v: Vec<f32> = inner
                .split(',')
                .filter_map(|t| t.trim().parse().ok())
                .collect();
            if v.len() == 3 {
                out.push([v[0], v[1], v[2]]);
            }
        }
        out
    }

    #[test]
    fn cpu_tables_match_the_wgsl_source() {
        let src = include_str!("../../shaders/colormap.wgsl");
        for map in [Colormap::Viridis, Colormap::Turbo] {
            let name = map.name().to_uppercase();
            let t = wgsl_table(src, &name);
            assert_eq!(t.len(), 9, "{name}");
            for (a, b) in t.iter().zip(map.stops()) {
                assert_eq!(a, b, "{name}");
            }
        }
    }

    #[test]
    fn maps_interpolate_between_stops_and_clamp() {
        let m = Colormap::Viridis;
        assert_eq!(m.eval(0.0), VIRIDIS[0]);
        assert_eq!(m.eval(1.0), VIRIDIS[8]);
        assert_eq!(m.eval(-3.0), VIRIDIS[0]);
        assert_eq!(m.eval(7.0), VIRIDIS[8]);
        let mid = m.eval(1.0 / 16.0);
        for k in 0..3 {
            assert!((mid[k] - 0.5 * (VIRIDIS[0][k] + VIRIDIS[1][k])).abs() < 1e-6);
        }
        // Viridis brightens monotonically; turbo runs blue to red.
        let lum = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        assert!(VIRIDIS.windows(2).all(|w| lum(w[1]) > lum(w[0])));
        assert!(TURBO[1][2] > TURBO[1][0] && TURBO[7][0] > TURBO[7][2]);
    }
}
