//! wgpu renderers for the layer model: points, meshes, lines, drawn into an
//! offscreen colour + depth target (own depth buffer, usable headless), and
//! a blit that copies the result into egui's render pass. Pipelines are
//! built once; data is uploaded when a layer's version or colour mode
//! changes; a frame writes only uniforms, and a frame whose inputs (target
//! size, camera, draws, uploaded data) equal the last one's draws nothing:
//! the offscreen image is reused and only blitted (UI-only frames).
//!
//! Point layers are uploaded in a shuffled order ([`lod_order`]), so that
//! any prefix of a layer is an even subsample of it: while the camera
//! moves, the view draws a prefix within a point budget (a level of detail,
//! as Potree and CloudCompare do) and the whole cloud once it stops.

use super::camera::Camera;
use super::layers::{Colours, Geometry, Layer};
use eframe::egui_wgpu::wgpu;
use std::collections::HashMap;
use wgpu::util::DeviceExt;

/// The offscreen colour format: it holds sRGB-encoded colours (the shaders
/// output sRGB values; blending happens in that space).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The point budget of a frame while the camera moves (the view's level of
/// detail; `deburr bench render` measures it).
pub const LOD_POINTS: u32 = 150_000;
/// The value a point without one (NaN, infinite) is uploaded with, drawn
/// grey: WGSL compilers may assume no NaN, so `v != v` is not a test there
/// (on llvmpipe a NaN came out as the bottom of the map). Keep in sync:
/// `layer_colour` in shaders/common.wgsl.
pub const NO_VALUE: f32 = -3.0e38;
/// Background of the 3D view (sRGB).
pub const BACKGROUND: [u8; 3] = [38, 41, 46];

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

/// A 2D texture of `size` px, one mip level, one sample.
pub fn texture_2d(
    device: &wgpu::Device,
    label: &str,
    size: [u32; 2],
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// WGSL sources, assembled: the colour maps and shared uniforms first.
pub fn shader_source(name: &str) -> Option<String> {
    const COLORMAP: &str = include_str!("../../shaders/colormap.wgsl");
    const COMMON: &str = include_str!("../../shaders/common.wgsl");
    let body = match name {
        "points" => include_str!("../../shaders/points.wgsl"),
        "mesh" => include_str!("../../shaders/mesh.wgsl"),
        "lines" => include_str!("../../shaders/lines.wgsl"),
        "blit" => {
            return Some(format!(
                "{COLORMAP}\n{}",
                include_str!("../../shaders/blit.wgsl")
            ))
        }
        _ => return None,
    };
    Some(format!("{COLORMAP}\n{COMMON}\n{body}"))
}

/// Every renderer's shader, by name.
pub const SHADERS: [&str; 4] = ["points", "mesh", "lines", "blit"];

/// Per-element colour attributes: value (f32) and sRGB rgba (u8 x 4).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Attr {
    value: f32,
    rgba: [u8; 4],
}

fn attrs(layer: &Layer) -> Vec<Attr> {
    let n = layer.geometry.len();
    match layer.mode().map(|m| &m.colours) {
        Some(Colours::PerElement(c)) => (0..n)
            .map(|i| {
                let c = c.get(i).copied().unwrap_or([0, 0, 0]);
                Attr {
                    value: 0.0,
                    rgba: [c[0], c[1], c[2], 255],
                }
            })
            .collect(),
        Some(Colours::Scalar { values, .. }) => (0..n)
            .map(|i| Attr {
                value: values
                    .get(i)
                    .copied()
                    .filter(|v| v.is_finite())
                    .unwrap_or(NO_VALUE),
                rgba: [255; 4],
            })
            .collect(),
        _ => vec![
            Attr {
                value: 0.0,
                rgba: [255; 4],
            };
            n
        ],
    }
}

struct GpuLayer {
    kind: Kind,
    /// (layer version, active mode) the buffers were made from.
    made_from: (u64, usize),
    geometry: wgpu::Buffer,
    attrs: wgpu::Buffer,
    count: u32,
    uniform: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

struct Target {
    size: [u32; 2],
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
}

struct Blit {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    bind: Option<wgpu::BindGroup>,
}

/// The renderers and the GPU copies of the layers. Lives in egui-wgpu's
/// `callback_resources` in the app, or on its own headless.
pub struct SceneRenderer {
    layer_layout: wgpu::BindGroupLayout,
    frame_buf: wgpu::Buffer,
    frame_bind: wgpu::BindGroup,
    points: wgpu::RenderPipeline,
    mesh_opaque: wgpu::RenderPipeline,
    mesh_translucent: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    layers: HashMap<String, GpuLayer>,
    target: Option<Target>,
    blit: Option<Blit>,
    /// Bumped whenever a layer is uploaded or dropped.
    generation: u64,
    /// What the image in the target was drawn from.
    last: Option<FrameKey>,
    /// Frames drawn and frames whose image was reused.
    pub frames: FrameCounts,
}

/// A frame's inputs: equal inputs draw the same image.
#[derive(Debug, Clone, PartialEq)]
struct FrameKey {
    size: [u32; 2],
    frame: FrameUniform,
    draws: Vec<Draw>,
    generation: u64,
}

/// How many frames [`SceneRenderer::render`] drew and how many reused the
/// last image (nothing in the scene, the camera or the view's size changed).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameCounts {
    pub drawn: u64,
    pub reused: u64,
}

fn uniform_layout(device: &wgpu::Device, label: &str) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    })
}

fn module(device: &wgpu::Device, name: &str) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(shader_source(name).unwrap_or_default().into()),
    })
}

const ATTR_ATTRS: [wgpu::VertexAttribute; 2] = [
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32,
        offset: 0,
        shader_location: 0,
    },
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Unorm8x4,
        offset: 4,
        shader_location: 0,
    },
];

fn attr_layout(first_location: u32) -> [wgpu::VertexAttribute; 2] {
    let mut a = ATTR_ATTRS;
    a[0].shader_location = first_location;
    a[1].shader_location = first_location + 1;
    a
}

/// One scene pipeline: shader `name` (entry points `vs` and `fs`), depth
/// tested, alpha blended into the colour target.
fn scene_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    name: &str,
    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
    depth_write: bool,
) -> wgpu::RenderPipeline {
    let m = module(device, name);
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(name),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: &m,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers,
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(depth_write),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &m,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// A geometry buffer (`stride` bytes) and the per-item attribute buffer
/// (8 bytes: value and colour) beside it.
fn two_buffers<'a>(
    stride: u64,
    step_mode: wgpu::VertexStepMode,
    geo: &'a [wgpu::VertexAttribute],
    attr: &'a [wgpu::VertexAttribute],
) -> [Option<wgpu::VertexBufferLayout<'a>>; 2] {
    [
        Some(wgpu::VertexBufferLayout {
            array_stride: stride,
            step_mode,
            attributes: geo,
        }),
        Some(wgpu::VertexBufferLayout {
            array_stride: 8,
            step_mode,
            attributes: attr,
        }),
    ]
}

fn pos3(loc: u32, offset: u64) -> wgpu::VertexAttribute {
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x3,
        offset,
        shader_location: loc,
    }
}

impl Blit {
    /// The pipeline that copies the scene texture into egui's pass
    /// (format `fmt`; converted to linear when that is sRGB).
    fn new(device: &wgpu::Device, fmt: wgpu::TextureFormat) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("deburr blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("deburr blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let m = module(device, "blit");
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("deburr blit"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &m,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &m,
                entry_point: Some(if fmt.is_srgb() { "fs_linear" } else { "fs" }),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: fmt,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("deburr blit"),
            ..Default::default()
        });
        Blit {
            pipeline,
            layout,
            sampler,
            bind: None,
        }
    }
}

impl SceneRenderer {
    /// Builds the pipelines; `egui_target` (the format of egui's render
    /// pass) adds the blit into it.
    pub fn new(device: &wgpu::Device, egui_target: Option<wgpu::TextureFormat>) -> Self {
        let frame_layout = uniform_layout(device, "deburr frame");
        let layer_layout = uniform_layout(device, "deburr layer");
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("deburr scene"),
            bind_group_layouts: &[Some(&frame_layout), Some(&layer_layout)],
            immediate_size: 0,
        });
        let frame_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("deburr frame"),
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let frame_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("deburr frame"),
            layout: &frame_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_buf.as_entire_binding(),
            }],
        });
        use wgpu::VertexStepMode::{Instance, Vertex};
        let (point_geo, point_attr) = ([pos3(0, 0)], attr_layout(1));
        let point_buffers = two_buffers(12, Instance, &point_geo, &point_attr);
        let (edge_geo, edge_attr) = ([pos3(0, 0), pos3(1, 12)], attr_layout(2));
        let mesh_buffers = two_buffers(24, Vertex, &edge_geo, &edge_attr);
        let line_buffers = two_buffers(24, Instance, &edge_geo, &edge_attr);
        SceneRenderer {
            layer_layout,
            frame_buf,
            frame_bind,
            points: scene_pipeline(device, &layout, "points", &point_buffers, true),
            mesh_opaque: scene_pipeline(device, &layout, "mesh", &mesh_buffers, true),
            mesh_translucent: scene_pipeline(device, &layout, "mesh", &mesh_buffers, false),
            lines: scene_pipeline(device, &layout, "lines", &line_buffers, true),
            layers: HashMap::new(),
            target: None,
            blit: egui_target.map(|fmt| Blit::new(device, fmt)),
            generation: 0,
            last: None,
            frames: FrameCounts::default(),
        }
    }

    /// Uploads what changed: new layers, a new version or colour mode;
    /// drops GPU copies of layers that are gone.
    pub fn sync(&mut self, device: &wgpu::Device, layers: &[Layer]) {
        let before = self.layers.len();
        self.layers
            .retain(|k, _| layers.iter().any(|l| &l.key == k));
        if self.layers.len() != before {
            self.generation += 1;
        }
        for l in layers {
            let want = (l.version, l.active_mode);
            if self.layers.get(&l.key).is_some_and(|g| g.made_from == want) {
                continue;
            }
            self.generation += 1;
            let mut a = attrs(l);
            let (kind, geo): (Kind, Vec<u8>) = match &*l.geometry {
                Geometry::Points { positions } => {
                    // Shuffled: every prefix is an even subsample (the
                    // level of detail of a moving camera).
                    let order = lod_order(positions.len());
                    let shuffled: Vec<[f32; 3]> =
                        order.iter().map(|&i| positions[i as usize]).collect();
                    a = order.iter().map(|&i| a[i as usize]).collect();
                    (Kind::Points, bytemuck::cast_slice(&shuffled).to_vec())
                }
                Geometry::Mesh { positions, normals } => {
                    let mut v = Vec::with_capacity(positions.len() * 24);
                    for (p, n) in positions.iter().zip(normals) {
                        v.extend_from_slice(bytemuck::cast_slice(p));
                        v.extend_from_slice(bytemuck::cast_slice(n));
                    }
                    (Kind::Mesh, v)
                }
                Geometry::Lines { segments, .. } => {
                    (Kind::Lines, bytemuck::cast_slice(segments).to_vec())
                }
            };
            let count = l.geometry.len() as u32;
            // wgpu does not take empty buffers for binding; keep 1 element.
            let pad = |mut b: Vec<u8>, n: usize| {
                if b.is_empty() {
                    b.resize(n, 0);
                }
                b
            };
            let geometry = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(&l.key),
                contents: &pad(geo, 24),
                usage: wgpu::BufferUsages::VERTEX,
            });
            let attrs = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(&l.key),
                contents: &pad(bytemuck::cast_slice(&a).to_vec(), 8),
                usage: wgpu::BufferUsages::VERTEX,
            });
            let uniform = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&l.key),
                size: std::mem::size_of::<LayerUniform>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(&l.key),
                layout: &self.layer_layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                }],
            });
            self.layers.insert(
                l.key.clone(),
                GpuLayer {
                    kind,
                    made_from: want,
                    geometry,
                    attrs,
                    count,
                    uniform,
                    bind,
                },
            );
        }
    }

    fn ensure_target(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        let size = [size[0].clamp(1, 8192), size[1].clamp(1, 8192)];
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let tex = |format, usage| texture_2d(device, "deburr view", size, format, usage);
        let color = tex(
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = tex(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let color_view = color.create_view(&Default::default());
        let depth_view = depth.create_view(&Default::default());
        if let Some(b) = self.blit.as_mut() {
            b.bind = Some(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("deburr blit"),
                layout: &b.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&color_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&b.sampler),
                    },
                ],
            }));
        }
        self.target = Some(Target {
            size,
            color,
            color_view,
            depth_view,
        });
    }

    /// Draws the layers into the offscreen target (resized to `size`):
    /// opaque layers first, translucent meshes last without depth writes.
    /// Returns false, drawing nothing, where the target already holds this
    /// frame (same size, camera, draws and uploaded data as the last one).
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        size: [u32; 2],
        frame: &FrameUniform,
        draws: &[Draw],
    ) -> bool {
        self.ensure_target(device, size);
        let Some(t) = self.target.as_ref() else {
            return false;
        };
        let key = FrameKey {
            size: t.size,
            frame: *frame,
            draws: draws.to_vec(),
            generation: self.generation,
        };
        if self.last.as_ref() == Some(&key) {
            self.frames.reused += 1;
            return false;
        }
        self.last = Some(key);
        self.frames.drawn += 1;
        queue.write_buffer(&self.frame_buf, 0, bytemuck::bytes_of(frame));
        for d in draws {
            if let Some(g) = self.layers.get(&d.key) {
                queue.write_buffer(&g.uniform, 0, bytemuck::bytes_of(&d.uniform));
            }
        }
        let Some(t) = self.target.as_ref() else {
            return false;
        };
        let bg = BACKGROUND.map(|c| c as f64 / 255.0);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("deburr view"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &t.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: bg[0],
                        g: bg[1],
                        b: bg[2],
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.frame_bind, &[]);
        for translucent in [false, true] {
            for d in draws.iter().filter(|d| d.translucent == translucent) {
                let Some(g) = self.layers.get(&d.key) else {
                    continue;
                };
                let count = d.count.map_or(g.count, |c| c.min(g.count));
                if count == 0 {
                    continue;
                }
                let pipeline = match (g.kind, translucent) {
                    (Kind::Points, _) => &self.points,
                    (Kind::Lines, _) => &self.lines,
                    (Kind::Mesh, false) => &self.mesh_opaque,
                    (Kind::Mesh, true) => &self.mesh_translucent,
                };
                pass.set_pipeline(pipeline);
                pass.set_bind_group(1, &g.bind, &[]);
                pass.set_vertex_buffer(0, g.geometry.slice(..));
                pass.set_vertex_buffer(1, g.attrs.slice(..));
                match g.kind {
                    Kind::Mesh => pass.draw(0..count, 0..1),
                    Kind::Points | Kind::Lines => pass.draw(0..6, 0..count),
                }
            }
        }
        true
    }

    /// Copies the offscreen view into egui's pass (its viewport is the
    /// widget's rectangle).
    pub fn blit(&self, pass: &mut wgpu::RenderPass<'static>) {
        if let Some(Blit {
            pipeline,
            bind: Some(bind),
            ..
        }) = &self.blit
        {
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.draw(0..3, 0..1);
        }
    }

    /// The blit into a pass of its own on `view` (a texture of the format
    /// given to [`SceneRenderer::new`]): what a UI-only frame costs the view
    /// (benchmarks, tests).
    pub fn blit_into(&self, encoder: &mut wgpu::CommandEncoder, view: &wgpu::TextureView) {
        let mut pass = encoder
            .begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("deburr blit"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            })
            .forget_lifetime();
        self.blit(&mut pass);
    }

    /// The offscreen colour texture (for read-back in tests and benchmarks).
    pub fn color_texture(&self) -> Option<&wgpu::Texture> {
        self.target.as_ref().map(|t| &t.color)
    }

    /// Number of layers with GPU copies.
    pub fn uploaded(&self) -> usize {
        self.layers.len()
    }
}

/// The egui paint callback: renders the scene offscreen in `prepare`, blits
/// it in `paint`. Carries only uniforms.
pub struct ViewCallback {
    pub size: [u32; 2],
    pub frame: FrameUniform,
    pub draws: Vec<Draw>,
}

impl eframe::egui_wgpu::CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &eframe::egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut eframe::egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(s) = resources.get_mut::<SceneRenderer>() {
            s.render(device, queue, encoder, self.size, &self.frame, &self.draws);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &eframe::egui_wgpu::CallbackResources,
    ) {
        if let Some(s) = resources.get::<SceneRenderer>() {
            s.blit(pass);
        }
    }
}

/// A device for rendering without a window (tests, benchmarks): any
/// adapter, software ones (lavapipe, llvmpipe) included.
pub fn headless_device() -> Result<(wgpu::Device, wgpu::Queue, String), String> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
    let adapter = pollster_block(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::LowPower,
        ..Default::default()
    }))
    .map_err(|e| {
        format!("no wgpu adapter ({e}); on Debian: apt install mesa-vulkan-drivers libvulkan1")
    })?;
    let info = adapter.get_info();
    let (device, queue) = pollster_block(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("deburr headless"),
        ..Default::default()
    }))
    .map_err(|e| format!("wgpu device: {e}"))?;
    Ok((device, queue, format!("{} ({:?})", info.name, info.backend)))
}

/// Blocks on a future (wgpu's requests resolve at once on native).
fn pollster_block<F: std::future::Future>(f: F) -> F::Output {
    use std::task::{Context, Poll, Waker};
    let mut cx = Context::from_waker(Waker::noop());
    let mut f = std::pin::pin!(f);
    loop {
        if let Poll::Ready(v) = f.as_mut().poll(&mut cx) {
            return v;
        }
        std::thread::yield_now();
    }
}

/// Reads an RGBA8 texture back (tests, benchmarks).
pub fn read_back(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    tex: &wgpu::Texture,
) -> Result<Vec<u8>, String> {
    let (w, h) = (tex.width(), tex.height());
    let row = (w * 4).div_ceil(256) * 256;
    let buf = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("deburr read-back"),
        size: (row * h) as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&Default::default());
    enc.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: tex,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &buf,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: Some(h),
            },
        },
        tex.size(),
    );
    queue.submit([enc.finish()]);
    let slice = buf.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(|e| format!("wgpu poll: {e}"))?;
    rx.recv()
        .map_err(|e| e.to_string())?
        .map_err(|e| format!("map: {e}"))?;
    let data = slice
        .get_mapped_range()
        .map_err(|e| format!("map range: {e:?}"))?;
    let mut out = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        let s = (y * row) as usize;
        out.extend_from_slice(&data[s..s + (w * 4) as usize]);
    }
    Ok(out)
}
