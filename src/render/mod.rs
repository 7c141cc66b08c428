//! GPU rendering of the layer model (wgpu through egui-wgpu) and the camera.
//! f32 (glam) lives here; the planner's f64 is converted once, in
//! `app::scene`. One WGSL file per renderer in `shaders/`.

mod blit;
pub mod camera;
pub mod colormap;
pub mod draw;
pub mod gpu;
pub mod headless;
pub mod layers;
pub mod pick;
mod shaders;

pub use camera::{Camera, ViewPreset};
pub use colormap::Colormap;
pub use layers::{ColourMode, Colours, Geometry, Layer, Legend};

#[cfg(test)]
mod tests {
    /// Every renderer's assembled WGSL parses and validates (naga, on the CPU).
    #[test]
    fn all_wgsl_validates() {
        for name in super::gpu::SHADERS {
            let src = super::gpu::shader_source(name).unwrap();
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
        }
        assert!(super::gpu::shader_source("nope").is_none());
    }

    /// The uniform structs match the WGSL layout sizes (keep in sync).
    #[test]
    fn uniform_sizes_match_wgsl() {
        assert_eq!(
            std::mem::size_of::<super::gpu::FrameUniform>(),
            64 + 16 + 16
        );
        assert_eq!(std::mem::size_of::<super::gpu::LayerUniform>(), 64 + 3 * 16);
    }
}
