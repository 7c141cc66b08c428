//! Frame times of the renderers on generated clouds.

use anyhow::Result;
use std::time::Instant;

/// The app's point budget of a moving camera's frame (the default of
/// `--lod-points`).
#[cfg(feature = "gui")]
pub const LOD_POINTS: u32 = crate::render::gpu::LOD_POINTS;

/// `deburr bench render`: the 3D view's frame times with `n` points (a
/// noisy dome, coloured by height through a colour map, 3 px splats), one
/// upload, then `frames` frames of each kind, each submitted and waited
/// for, the offscreen image blitted into a window-sized texture as the app
/// does into egui's pass:
///
/// - `full`: the camera moved and the whole cloud drawn (a still view after
///   a change, the cost before level of detail);
/// - `ui`: nothing in the scene or camera changed (a UI-only frame: the
///   last image reused, only the blit);
/// - `moving`: the camera moving, drawn within the point budget
///   (`lod_points`, the prefix of the shuffled upload).
///
/// Prints the adapter, the upload time and each kind's median frame time
/// (and the full frame's min / max).
#[cfg(feature = "gui")]
pub fn render(counts: &[usize], size: [u32; 2], frames: usize, lod_points: u32) -> Result<()> {
    use crate::render::gpu;
    use eframe::wgpu;
    let (device, queue, name) = gpu::headless_device().map_err(anyhow::Error::msg)?;
    println!(
        "# adapter: {name}; frame {} x {} px; moving-camera budget {lod_points} points",
        size[0], size[1]
    );
    println!(
        "{:>10} {:>10} {:>12} {:>10} {:>10} {:>10} {:>12}",
        "points", "upload_s", "full_ms", "min_ms", "max_ms", "ui_ms", "moving_ms"
    );
    let screen = gpu::texture_2d(
        &device,
        "bench screen",
        size,
        gpu::COLOR_FORMAT,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let screen_view = screen.create_view(&Default::default());
    for &n in counts {
        let gpu = (&device, &queue, &screen_view);
        frame_times(gpu, n, size, frames, lod_points)?;
    }
    Ok(())
}

/// One cloud of `n` points: its upload, then `frames` frames of each kind,
/// printed (see [`render`]).
#[cfg(feature = "gui")]
fn frame_times(
    (device, queue, screen_view): (
        &eframe::wgpu::Device,
        &eframe::wgpu::Queue,
        &eframe::wgpu::TextureView,
    ),
    n: usize,
    size: [u32; 2],
    frames: usize,
    lod_points: u32,
) -> Result<()> {
    use crate::render::camera::Camera;
    use crate::render::gpu::{self, Draw, FrameUniform, SceneRenderer};
    use eframe::wgpu;
    let mut rng = crate::planner::core::rng::Rng::new(n as u64);
    let positions: Vec<[f32; 3]> = (0..n)
        .map(|_| {
            let (x, y) = (rng.range(-100.0, 100.0), rng.range(-60.0, 60.0));
            let z = 40.0 * (1.0 - (x * x / 1e4 + y * y / 3600.0) * 0.5) + rng.normal() * 0.05;
            [x as f32, y as f32, z as f32]
        })
        .collect();
    let layer = dome_layer(positions);
    let mut cam = Camera::default();
    if let Some((c, r)) = layer.bounds() {
        cam.fit(c, r);
    }
    let mut r = SceneRenderer::new(device, Some(gpu::COLOR_FORMAT));
    let t0 = Instant::now();
    r.sync(device, std::slice::from_ref(&layer));
    let wait = || {
        device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map(|_| ())
            .map_err(|e| anyhow::anyhow!("wgpu poll: {e}"))
    };
    wait()?;
    let upload = t0.elapsed().as_secs_f64();
    let full = [Draw::of(&layer)];
    let mut moving = full.clone();
    gpu::level_of_detail(&mut moving, &[layer.geometry.len() as u32], lod_points);
    // One kind of frame: `orbit` moves the camera first.
    let run = |r: &mut SceneRenderer,
               cam: &mut Camera,
               draws: &[Draw],
               orbit: bool|
     -> Result<Vec<f64>> {
        let mut times = Vec::new();
        for k in 0..frames + 2 {
            if orbit {
                cam.orbit(glam::Vec2::new(3.0, 0.0));
            }
            let f = FrameUniform::new(cam, size, 3.0);
            let t = Instant::now();
            let mut enc = device.create_command_encoder(&Default::default());
            r.render(device, queue, &mut enc, size, &f, draws);
            r.blit_into(&mut enc, screen_view);
            queue.submit([enc.finish()]);
            wait()?;
            if k >= 2 {
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        times.sort_by(f64::total_cmp);
        Ok(times)
    };
    let full_t = run(&mut r, &mut cam, &full, true)?;
    let drawn = r.frames.drawn;
    let ui_t = run(&mut r, &mut cam, &full, false)?;
    // The UI-only frames after the first drew nothing.
    let ui_drawn = r.frames.drawn - drawn;
    let moving_t = run(&mut r, &mut cam, &moving, true)?;
    let med = |t: &[f64]| t[t.len() / 2];
    println!(
        "{:>10} {:>10.3} {:>12.1} {:>10.1} {:>10.1} {:>10.1} {:>12.1}",
        n,
        upload,
        med(&full_t),
        full_t[0],
        full_t[full_t.len() - 1],
        med(&ui_t),
        med(&moving_t),
    );
    if ui_drawn > 1 {
        anyhow::bail!("UI-only frames re-rendered the scene {ui_drawn} times");
    }
    Ok(())
}

/// The cloud as a layer coloured by height through a colour map.
#[cfg(feature = "gui")]
fn dome_layer(positions: Vec<[f32; 3]>) -> crate::render::layers::Layer {
    use crate::render::colormap::Colormap;
    use crate::render::layers::{ColourMode, Geometry, Layer};
    let z: Vec<f32> = positions.iter().map(|p| p[2]).collect();
    Layer::new(
        "bench",
        "bench",
        Geometry::Points { positions },
        vec![ColourMode::scalar(
            "height",
            z,
            "mm",
            Colormap::Viridis,
            None,
        )],
    )
}
