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

use super::layers::{Colours, Geometry, Layer};
use eframe::egui_wgpu::wgpu;
use std::collections::HashMap;
use wgpu::util::DeviceExt;

use super::blit::Blit;
pub use super::draw::{level_of_detail, lod_order, Draw, FrameUniform, Kind, LayerUniform};
pub use super::headless::{headless_device, read_back};
use super::shaders::module;
pub use super::shaders::{shader_source, SHADERS};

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
