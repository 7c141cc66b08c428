//! The layer model: what each pipeline stage can show, independent of how it
//! is drawn. A stage fills [`Layer`]s (geometry + colour modes + legend);
//! the renderer draws any layer, so later stages add layers without touching
//! it. Geometry is f32, converted from the planner's f64 in `app::scene`.

use super::colormap::Colormap;
use std::sync::Arc;

/// What a layer draws.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// Round splats.
    Points { positions: Vec<[f32; 3]> },
    /// Triangles (expanded: three vertices each) with vertex normals.
    Mesh {
        positions: Vec<[f32; 3]>,
        normals: Vec<[f32; 3]>,
    },
    /// Segments with a width in pixels (polylines, arrows, axes).
    Lines {
        segments: Vec<[[f32; 3]; 2]>,
        width_px: f32,
    },
}

impl Geometry {
    /// Number of colourable elements (points, vertices, segments).
    pub fn len(&self) -> usize {
        match self {
            Geometry::Points { positions } | Geometry::Mesh { positions, .. } => positions.len(),
            Geometry::Lines { segments, .. } => segments.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Positions to pick from or to frame (segment end points for lines).
    pub fn positions(&self) -> Vec<[f32; 3]> {
        match self {
            Geometry::Points { positions } | Geometry::Mesh { positions, .. } => positions.clone(),
            Geometry::Lines { segments, .. } => segments.iter().flatten().copied().collect(),
        }
    }
}

/// Where a colour comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Colours {
    /// One colour (8-bit sRGB).
    Uniform([u8; 3]),
    /// One colour per element (RGB of a scan, categories).
    PerElement(Vec<[u8; 3]>),
    /// A value per element through a colour map; NaN = no value (grey).
    Scalar {
        values: Vec<f32>,
        range: [f32; 2],
        map: Colormap,
    },
}

/// What a legend shows for a colour mode.
#[derive(Debug, Clone, PartialEq)]
pub enum Legend {
    None,
    /// A colour bar from `range[0]` to `range[1]` in `unit`.
    Bar {
        map: Colormap,
        range: [f32; 2],
        unit: String,
    },
    /// Swatches with labels.
    Categories(Vec<([u8; 3], String)>),
}

/// One way to colour a layer, e.g. "height" or "distance to CAD".
#[derive(Debug, Clone, PartialEq)]
pub struct ColourMode {
    pub name: String,
    pub colours: Colours,
    pub legend: Legend,
    /// The value the hover read-out shows per element, with its unit.
    pub readout: Option<(Arc<Vec<f32>>, String)>,
}

impl ColourMode {
    pub fn uniform(name: &str, rgb: [u8; 3]) -> Self {
        ColourMode {
            name: name.into(),
            colours: Colours::Uniform(rgb),
            legend: Legend::None,
            readout: None,
        }
    }

    /// A scalar mode; the range is the 2nd..98th percentile of the finite
    /// values (robust to a few outliers), or `range` when given.
    pub fn scalar(
        name: &str,
        values: Vec<f32>,
        unit: &str,
        map: Colormap,
        range: Option<[f32; 2]>,
    ) -> Self {
        let range = range.unwrap_or_else(|| robust_range(&values));
        let shared = Arc::new(values.clone());
        ColourMode {
            name: name.into(),
            colours: Colours::Scalar { values, range, map },
            legend: Legend::Bar {
                map,
                range,
                unit: unit.into(),
            },
            readout: Some((shared, unit.into())),
        }
    }

    /// Per-element categories (e.g. view index) with a palette and labels.
    pub fn categories(name: &str, index: &[u32], labels: &[String]) -> Self {
        let colours = index
            .iter()
            .map(|&i| super::colormap::categorical(i as usize))
            .collect();
        let legend = labels
            .iter()
            .enumerate()
            .map(|(i, l)| (super::colormap::categorical(i), l.clone()))
            .collect();
        ColourMode {
            name: name.into(),
            colours: Colours::PerElement(colours),
            legend: Legend::Categories(legend),
            readout: Some((
                Arc::new(index.iter().map(|&i| i as f32).collect()),
                String::new(),
            )),
        }
    }

    /// The sRGB colour of element `i` as drawn (CPU mirror of the shaders).
    /// What the hover read-out says of element `i`: a category's name, a
    /// value with its unit, or that the element has none (outside the burr
    /// band, say); `None` where the mode has no read-out.
    pub fn readout_text(&self, i: usize) -> Option<String> {
        let (vals, unit) = self.readout.as_ref()?;
        let v = *vals.get(i)?;
        if let Legend::Categories(c) = &self.legend {
            return Some(match c.get(v as usize) {
                Some((_, name)) if v >= 0.0 => name.clone(),
                _ => format!("category {v}"),
            });
        }
        if !v.is_finite() {
            return Some("no value here".into());
        }
        Some(format!("{v:.3} {unit}").trim_end().to_string())
    }

    pub fn colour_of(&self, i: usize) -> [u8; 3] {
        match &self.colours {
            Colours::Uniform(c) => *c,
            Colours::PerElement(v) => v.get(i).copied().unwrap_or([0, 0, 0]),
            Colours::Scalar { values, range, map } => match values.get(i) {
                Some(v) if v.is_finite() => {
                    let span = range[1] - range[0];
                    let t = if span.abs() > 1e-30 {
                        (v - range[0]) / span
                    } else {
                        0.5
                    };
                    map.eval_u8(t)
                }
                _ => [140, 140, 140],
            },
        }
    }
}

/// 2nd and 98th percentile of the finite values ([0, 1] when there are none).
pub fn robust_range(values: &[f32]) -> [f32; 2] {
    let mut v: Vec<f32> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return [0.0, 1.0];
    }
    v.sort_by(f32::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(0.02), at(0.98));
    if hi > lo {
        [lo, hi]
    } else {
        [lo - 0.5, lo + 0.5]
    }
}

/// A drawable layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Stable key (e.g. "scan", "cad.placed"): GPU buffers are cached by it.
    pub key: String,
    pub name: String,
    pub geometry: Arc<Geometry>,
    pub modes: Vec<ColourMode>,
    pub active_mode: usize,
    pub visible: bool,
    /// 0..1; below 1 a mesh is drawn translucent (after the opaque layers).
    pub opacity: f32,
    pub wireframe: bool,
    /// Point layers: splat size relative to the view's point size.
    pub point_scale: f32,
    /// Placement in the world (row-major would be the planner's; this is
    /// glam's column-major).
    pub model: glam::Mat4,
    /// Whether clicks pick from this layer.
    pub pickable: bool,
    /// Dense glyphs (arrows) thinned with the zoom: see [`Subsample`].
    pub subsample: Option<Subsample>,
    /// Bumped whenever geometry or colours change (GPU re-upload).
    pub version: u64,
}

impl Layer {
    pub fn new(key: &str, name: &str, geometry: Geometry, modes: Vec<ColourMode>) -> Self {
        Layer {
            key: key.into(),
            name: name.into(),
            geometry: Arc::new(geometry),
            modes,
            active_mode: 0,
            visible: true,
            opacity: 1.0,
            wireframe: false,
            point_scale: 1.0,
            model: glam::Mat4::IDENTITY,
            pickable: false,
            subsample: None,
            version: 0,
        }
    }
    pub fn mode(&self) -> Option<&ColourMode> {
        self.modes.get(self.active_mode)
    }
    /// World-space bounding sphere (centre, radius) of the placed geometry.
    pub fn bounds(&self) -> Option<(glam::Vec3, f32)> {
        let pts = self.geometry.positions();
        if pts.is_empty() {
            return None;
        }
        let mut lo = glam::Vec3::splat(f32::INFINITY);
        let mut hi = glam::Vec3::splat(f32::NEG_INFINITY);
        for p in &pts {
            let w = self.model.transform_point3(glam::Vec3::from(*p));
            lo = lo.min(w);
            hi = hi.max(w);
        }
        Some(((lo + hi) * 0.5, (hi - lo).length() * 0.5))
    }
}

/// How a layer of many glyphs thins out when zoomed out: its elements come
/// in a shuffled order (any prefix is an even subsample), `per_item`
/// elements per glyph, glyphs `spacing_mm` apart at full density; a frame
/// draws the prefix that keeps them about `min_px` apart on screen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Subsample {
    pub per_item: u32,
    pub spacing_mm: f32,
    pub min_px: f32,
}

impl Subsample {
    /// Elements to draw of `total` when one mm is `px_per_mm` pixels.
    pub fn count(&self, total: u32, px_per_mm: f32) -> u32 {
        let items = total / self.per_item.max(1);
        let spacing_px = self.spacing_mm * px_per_mm;
        let keep = if spacing_px >= self.min_px || self.min_px <= 0.0 {
            1.0
        } else {
            (spacing_px / self.min_px).powi(2)
        };
        let n = ((items as f32 * keep).ceil() as u32).clamp(items.min(1), items);
        n * self.per_item.max(1)
    }
}

/// Arrows from `starts` along `vectors` (world units), three segments each
/// (shaft and two head strokes), in a shuffled order for [`Subsample`].
/// Returns the geometry and, per segment, the arrow it belongs to (to lay
/// out per-arrow colours the same way).
pub fn arrows(
    starts: &[[f32; 3]],
    vectors: &[[f32; 3]],
    width_px: f32,
    seed: u64,
) -> (Geometry, Vec<usize>) {
    let n = starts.len().min(vectors.len());
    // Deterministic shuffle (SplitMix64 keys).
    let mut keyed: Vec<(u64, usize)> = (0..n)
        .map(|i| {
            let mut z = seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31), i)
        })
        .collect();
    keyed.sort_unstable();
    let mut segments = Vec::with_capacity(3 * n);
    let mut owner = Vec::with_capacity(3 * n);
    for &(_, i) in &keyed {
        let a = glam::Vec3::from(starts[i]);
        let v = glam::Vec3::from(vectors[i]);
        let len = v.length();
        if len <= 0.0 || !len.is_finite() {
            continue;
        }
        let tip = a + v;
        let d = v / len;
        let side = d.any_orthonormal_vector() * len * 0.12;
        let back = d * len * 0.25;
        for seg in [[a, tip], [tip, tip - back + side], [tip, tip - back - side]] {
            segments.push([seg[0].to_array(), seg[1].to_array()]);
            owner.push(i);
        }
    }
    (Geometry::Lines { segments, width_px }, owner)
}

/// Flat square cells of a grid in a plane (origin, in-plane unit axes `u`,
/// `v`, cell size), as a mesh: two triangles per cell, six vertices, cell
/// `k`'s vertices at `6k..6k+6` (for per-cell colours, repeat each 6 times).
pub fn grid_cells(
    origin: glam::Vec3,
    u: glam::Vec3,
    v: glam::Vec3,
    cell_mm: f32,
    cells: &[(i32, i32)],
) -> Geometry {
    let n = u.cross(v).normalize_or(glam::Vec3::Z).to_array();
    let mut positions = Vec::with_capacity(cells.len() * 6);
    for &(i, j) in cells {
        let p = |a: f32, b: f32| (origin + u * (a * cell_mm) + v * (b * cell_mm)).to_array();
        let (a0, b0, a1, b1) = (i as f32, j as f32, i as f32 + 1.0, j as f32 + 1.0);
        positions.extend_from_slice(&[
            p(a0, b0),
            p(a1, b0),
            p(a1, b1),
            p(a0, b0),
            p(a1, b1),
            p(a0, b1),
        ]);
    }
    let normals = vec![n; positions.len()];
    Geometry::Mesh { positions, normals }
}

/// The union of the visible layers' bounds.
pub fn scene_bounds(layers: &[Layer]) -> Option<(glam::Vec3, f32)> {
    let mut lo = glam::Vec3::splat(f32::INFINITY);
    let mut hi = glam::Vec3::splat(f32::NEG_INFINITY);
    let mut any = false;
    for l in layers.iter().filter(|l| l.visible) {
        if let Some((c, r)) = l.bounds() {
            lo = lo.min(c - glam::Vec3::splat(r));
            hi = hi.max(c + glam::Vec3::splat(r));
            any = true;
        }
    }
    any.then(|| ((lo + hi) * 0.5, (hi - lo).length() * 0.5 / 3f32.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_modes_have_a_legend_with_range_and_unit() {
        let v: Vec<f32> = (0..1000)
            .map(|i| i as f32 * 0.01)
            .chain([f32::NAN, 1e6])
            .collect();
        let m = ColourMode::scalar("height", v, "mm", Colormap::Viridis, None);
        let Legend::Bar { range, unit, .. } = &m.legend else {
            panic!("no bar");
        };
        assert_eq!(unit, "mm");
        // The outlier does not stretch the range.
        assert!(
            range[0] < 0.3 && range[1] > 9.5 && range[1] < 10.1,
            "{range:?}"
        );
        assert_eq!(m.colour_of(1000), [140, 140, 140], "NaN is grey");
        assert_eq!(m.colour_of(0), Colormap::Viridis.eval_u8(0.0));
    }

    #[test]
    fn arrows_thin_out_with_zoom_and_any_prefix_is_spread_out() {
        let starts: Vec<[f32; 3]> = (0..10_000)
            .map(|i| [(i % 100) as f32, (i / 100) as f32, 0.0])
            .collect();
        let vecs = vec![[0.0, 0.0, 2.0]; starts.len()];
        let (g, owner) = arrows(&starts, &vecs, 1.0, 7);
        assert_eq!(g.len(), 30_000);
        assert_eq!(owner.len(), 30_000);
        let s = Subsample {
            per_item: 3,
            spacing_mm: 1.0,
            min_px: 12.0,
        };
        // Close up (20 px per mm): everything; far (1 px per mm): 1/144.
        assert_eq!(s.count(30_000, 20.0), 30_000);
        let far = s.count(30_000, 1.0);
        assert_eq!(far, 3 * (10_000f32 / 144.0).ceil() as u32);
        // The first arrows cover the grid: every quadrant has some.
        let first: Vec<usize> = owner.iter().step_by(3).take(70).copied().collect();
        for (qx, qy) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert!(first
                .iter()
                .any(|&i| (i % 100) / 50 == qx && (i / 100) / 50 == qy));
        }
    }

    #[test]
    fn grid_cells_are_squares_in_the_plane() {
        let g = grid_cells(
            glam::Vec3::new(0.0, 0.0, 5.0),
            glam::Vec3::X,
            glam::Vec3::Y,
            0.8,
            &[(0, 0), (2, -1)],
        );
        let Geometry::Mesh { positions, normals } = g else {
            panic!("not a mesh");
        };
        assert_eq!(positions.len(), 12);
        assert!(
            positions.iter().all(|p| p[2] == 5.0) && normals.iter().all(|n| *n == [0.0, 0.0, 1.0])
        );
        assert!((positions[7][0] - 2.4).abs() < 1e-6 && (positions[7][1] + 0.8).abs() < 1e-6);
    }

    #[test]
    fn bounds_follow_the_placement() {
        let mut l = Layer::new(
            "p",
            "p",
            Geometry::Points {
                positions: vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            },
            vec![ColourMode::uniform("grey", [128, 128, 128])],
        );
        l.model = glam::Mat4::from_translation(glam::Vec3::new(10.0, 0.0, 0.0));
        let (c, r) = l.bounds().unwrap();
        assert!((c - glam::Vec3::new(11.0, 0.0, 0.0)).length() < 1e-6 && (r - 1.0).abs() < 1e-6);
    }
}
