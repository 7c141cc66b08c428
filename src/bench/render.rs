//! Frame times of the renderers on generated clouds.

use anyhow::Result;
use std::time::Instant;

/// `deburr bench render`: the 3D view's frame time with `n` points (a
/// noisy dome, coloured by height through a colour map, 3 px splats), one
/// upload, then `frames` frames each submitted and waited for. Prints the
/// adapter, the upload time and the median / min / max frame time.
#[cfg(feature = "gui")]
pub fn render(counts: &[usize], size: [u32; 2], frames: usize) -> Result<()> {
    use crate::render::camera::Camera;
    use crate::render::colormap::Colormap;
    use crate::render::gpu::{self, Draw, FrameUniform, SceneRenderer};
    use crate::render::layers::{ColourMode, Geometry, Layer};
    use eframe::wgpu;
    let (device, queue, name) = gpu::headless_device().map_err(anyhow::Error::msg)?;
    println!("# adapter: {name}; frame {} x {} px", size[0], size[1]);
    println!(
        "{:>10} {:>10} {:>12} {:>10} {:>10}",
        "points", "upload_s", "frame_ms", "min_ms", "max_ms"
    );
    for &n in counts {
        let mut rng = crate::planner::core::rng::Rng::new(n as u64);
        let positions: Vec<[f32; 3]> = (0..n)
            .map(|_| {
                let (x, y) = (rng.range(-100.0, 100.0), rng.range(-60.0, 60.0));
                let z = 40.0 * (1.0 - (x * x / 1e4 + y * y / 3600.0) * 0.5) + rng.normal() * 0.05;
                [x as f32, y as f32, z as f32]
            })
            .collect();
        let z: Vec<f32> = positions.iter().map(|p| p[2]).collect();
        let layer = Layer::new(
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
        );
        let mut cam = Camera::default();
        if let Some((c, r)) = layer.bounds() {
            cam.fit(c, r);
        }
        let mut r = SceneRenderer::new(&device, None);
        let t0 = Instant::now();
        r.sync(&device, std::slice::from_ref(&layer));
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
        let draws = [Draw::of(&layer)];
        let mut times = Vec::new();
        for k in 0..frames + 2 {
            cam.orbit(glam::Vec2::new(3.0, 0.0));
            let f = FrameUniform::new(&cam, size, 3.0);
            let t = Instant::now();
            let mut enc = device.create_command_encoder(&Default::default());
            r.render(&device, &queue, &mut enc, size, &f, &draws);
            queue.submit([enc.finish()]);
            wait()?;
            if k >= 2 {
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{:>10} {:>10.3} {:>12.1} {:>10.1} {:>10.1}",
            n,
            upload,
            times[times.len() / 2],
            times[0],
            times[times.len() - 1]
        );
    }
    Ok(())
}
