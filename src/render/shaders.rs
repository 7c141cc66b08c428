//! The renderers' WGSL: each shader assembled from its file and the common
//! part (`shaders/`), and compiled into a module.

use eframe::egui_wgpu::wgpu;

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

pub(crate) fn module(device: &wgpu::Device, name: &str) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(shader_source(name).unwrap_or_default().into()),
    })
}
