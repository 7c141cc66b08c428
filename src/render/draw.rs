//! What a frame draws: the frame's and each layer's uniforms, the draw
//! list (one draw per visible layer and kind), and the level of detail
//! while the camera moves (a prefix of each point layer, uploaded shuffled:
//! [`lod_order`]).

use super::camera::Camera;
use super::layers::{Colours, Geometry, Layer};

/// Keep in sync: `Frame` in shaders/common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FrameUniform {
    pub view_proj: [[f32; 4]; 4],
    pub eye: [f32; 4],
    /// Width, height (px), point size (px), line width scale.
    pub viewport: [f32; 4],
}

impl FrameUniform {
    pub fn new(camera: &Camera, size: [u32; 2], point_px: f32) -> Self {
        let s = glam::Vec2::new(size[0].max(1) as f32, size[1].max(1) as f32);
        FrameUniform {
            view_proj: camera.view_proj(s).to_cols_array_2d(),
            eye: camera.eye_uniform().to_array(),
            viewport: [s.x, s.y, point_px, 1.0],
        }
    }
}

/// Keep in sync: `Layer` in shaders/common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LayerUniform {
    pub model: [[f32; 4]; 4],
    pub tint: [f32; 4],
    /// Low, high, colour source (0 tint, 1 per element, 2 value), map.
    pub range: [f32; 4],
    /// Wireframe, lit, line width (px), point size factor.
    pub flags: [f32; 4],
}

impl LayerUniform {
    pub fn of(layer: &Layer) -> Self {
        let mode = layer.mode();
        let (tint, range) = match mode.map(|m| &m.colours) {
            Some(Colours::Uniform(c)) => (*c, [0.0, 1.0, 0.0, 0.0]),
            Some(Colours::PerElement(_)) => ([255; 3], [0.0, 1.0, 1.0, 0.0]),
            Some(Colours::Scalar { range, map, .. }) => (
                [255; 3],
                [range[0], range[1], 2.0, map.shader_index() as f32],
            ),
            None => ([200; 3], [0.0, 1.0, 0.0, 0.0]),
        };
        let width = match &*layer.geometry {
            Geometry::Lines { width_px, .. } => *width_px,
            _ => 1.0,
        };
        let lit = matches!(&*layer.geometry, Geometry::Mesh { .. });
        LayerUniform {
            model: layer.model.to_cols_array_2d(),
            tint: [
                tint[0] as f32 / 255.0,
                tint[1] as f32 / 255.0,
                tint[2] as f32 / 255.0,
                layer.opacity.clamp(0.0, 1.0),
            ],
            range,
            flags: [
                f32::from(u8::from(layer.wireframe)),
                f32::from(u8::from(lit)),
                width,
                layer.point_scale,
            ],
        }
    }
}

/// Which renderer draws a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Points,
    Mesh,
    Lines,
}

/// One layer's draw in a frame (uniforms only).
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub key: String,
    pub uniform: LayerUniform,
    pub translucent: bool,
    /// Draw only this many elements (a subsampled glyph layer, or a point
    /// layer's level of detail).
    pub count: Option<u32>,
    /// The layer is a point cloud (its prefixes are even subsamples).
    pub points: bool,
}

impl Draw {
    pub fn of(layer: &Layer) -> Self {
        Draw {
            key: layer.key.clone(),
            uniform: LayerUniform::of(layer),
            translucent: layer.opacity < 0.999,
            count: None,
            points: matches!(&*layer.geometry, Geometry::Points { .. }),
        }
    }

    /// As [`Draw::of`], thinning a subsampled layer for this view: pixels
    /// per mm at the layer's centre.
    pub fn for_view(layer: &Layer, camera: &Camera, size: glam::Vec2) -> Self {
        let mut d = Draw::of(layer);
        if let (Some(s), Some((c, _))) = (layer.subsample, layer.bounds()) {
            let t = if camera.orthographic {
                camera.distance
            } else {
                (c - camera.eye()).dot(-camera.back()).max(1e-3)
            };
            let per_px = camera.units_per_px(size.y) * t / camera.distance.max(1e-6);
            d.count = Some(s.count(layer.geometry.len() as u32, 1.0 / per_px.max(1e-9)));
        }
        d
    }
}

/// The level of detail of a moving camera: the point layers of `draws`
/// (with `totals` elements each, the layers' sizes) thinned to about
/// `budget` points in all, each in proportion (an even subsample: the
/// prefix of its shuffled upload); other layers and a scene within the
/// budget are drawn whole. `budget == 0` turns it off.
pub fn level_of_detail(draws: &mut [Draw], totals: &[u32], budget: u32) {
    let all: u64 = draws
        .iter()
        .zip(totals)
        .filter(|(d, _)| d.points)
        .map(|(d, &n)| u64::from(d.count.map_or(n, |c| c.min(n))))
        .sum();
    if budget == 0 || all <= u64::from(budget) {
        return;
    }
    let keep = budget as f64 / all as f64;
    for (d, &n) in draws.iter_mut().zip(totals) {
        if d.points {
            let c = d.count.map_or(n, |c| c.min(n));
            d.count = Some(((c as f64 * keep).ceil() as u32).clamp(c.min(1), c));
        }
    }
}

/// The order point layers are uploaded in: a fixed shuffle of `0..n` (a
/// Fisher-Yates shuffle of a seeded generator), so that every prefix is an
/// even subsample of the cloud.
pub fn lod_order(n: usize) -> Vec<u32> {
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = crate::planner::core::rng::Rng::new(0x5EED_0F1A);
    for i in (1..n).rev() {
        order.swap(i, rng.below(i + 1));
    }
    order
}
