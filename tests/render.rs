//! Headless wgpu rendering (software adapters such as lavapipe work): the
//! pixels at the projected positions of known points carry the colours the
//! layers give them, depth testing hides what is behind, and the GPU colour
//! maps agree with their CPU mirror. A blank or wrong frame fails.
//!
//! Needs a Vulkan/GL driver: on Debian `apt install mesa-vulkan-drivers
//! libvulkan1` (the CI script does). `DEBURR_SKIP_GPU_TESTS=1` skips them
//! where no driver can be installed.
#![cfg(feature = "gui")]

use deburr::render::camera::Camera;
use deburr::render::colormap::Colormap;
use deburr::render::gpu::{self, Draw, FrameUniform, SceneRenderer, BACKGROUND};
use deburr::render::layers::{ColourMode, Geometry, Layer};
use glam::{Vec2, Vec3};

fn device() -> Option<(eframe::wgpu::Device, eframe::wgpu::Queue)> {
    match gpu::headless_device() {
        Ok((d, q, name)) => {
            eprintln!("adapter: {name}");
            Some((d, q))
        }
        Err(e) if std::env::var("DEBURR_SKIP_GPU_TESTS").is_ok_and(|v| v == "1") => {
            eprintln!("skipped: {e}");
            None
        }
        Err(e) => panic!("{e} (set DEBURR_SKIP_GPU_TESTS=1 to skip the GPU tests)"),
    }
}

const W: u32 = 320;
const H: u32 = 240;

fn render(layers: &[Layer], cam: &Camera, point_px: f32) -> Option<Vec<u8>> {
    let (device, queue) = device()?;
    let mut r = SceneRenderer::new(&device, None);
    r.sync(&device, layers);
    let frame = FrameUniform::new(cam, [W, H], point_px);
    let draws: Vec<Draw> = layers.iter().filter(|l| l.visible).map(Draw::of).collect();
    let mut enc = device.create_command_encoder(&Default::default());
    r.render(&device, &queue, &mut enc, [W, H], &frame, &draws);
    queue.submit([enc.finish()]);
    Some(gpu::read_back(&device, &queue, r.color_texture().unwrap()).unwrap())
}

fn px(img: &[u8], p: Vec2) -> [u8; 3] {
    let (x, y) = (p.x.floor() as usize, p.y.floor() as usize);
    let i = (y * W as usize + x) * 4;
    [img[i], img[i + 1], img[i + 2]]
}

fn close(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    a.iter()
        .zip(&b)
        .all(|(x, y)| (*x as i32 - *y as i32).abs() <= tol)
}

fn camera() -> Camera {
    let mut cam = Camera::default();
    cam.fit(Vec3::new(700.0, -100.0, 100.0), 60.0);
    cam
}

#[test]
fn points_mesh_and_lines_land_where_they_project_with_their_colours() {
    let cam = camera();
    let size = Vec2::new(W as f32, H as f32);
    let c = Vec3::new(700.0, -100.0, 100.0);
    let pts: Vec<Vec3> = (0..5)
        .map(|i| c + Vec3::new(-40.0 + 20.0 * i as f32, 0.0, 30.0))
        .collect();
    let rgb: Vec<[u8; 3]> = vec![
        [250, 20, 20],
        [20, 250, 20],
        [20, 20, 250],
        [250, 250, 20],
        [250, 20, 250],
    ];
    let mut scan = Layer::new(
        "scan",
        "scan",
        Geometry::Points {
            positions: pts.iter().map(|p| p.to_array()).collect(),
        },
        vec![ColourMode {
            name: "rgb".into(),
            colours: deburr::render::layers::Colours::PerElement(rgb.clone()),
            legend: deburr::render::layers::Legend::None,
            readout: None,
        }],
    );
    scan.version = 1;
    // A big quad at the centre's height, facing up, in uniform orange.
    let q = 50.0;
    let corners = [
        c + Vec3::new(-q, -q, 0.0),
        c + Vec3::new(q, -q, 0.0),
        c + Vec3::new(q, q, 0.0),
        c + Vec3::new(-q, q, 0.0),
    ];
    let tri = [0, 1, 2, 0, 2, 3];
    let quad = Layer::new(
        "quad",
        "quad",
        Geometry::Mesh {
            positions: tri.iter().map(|&i| corners[i].to_array()).collect(),
            normals: vec![[0.0, 0.0, 1.0]; 6],
        },
        vec![ColourMode::uniform("orange", [230, 140, 30])],
    );
    // A point under the quad (hidden) and a thick line above it.
    let hidden = c + Vec3::new(10.0, 10.0, -20.0);
    let under = Layer::new(
        "under",
        "under",
        Geometry::Points {
            positions: vec![hidden.to_array()],
        },
        vec![ColourMode::uniform("white", [255, 255, 255])],
    );
    let la = c + Vec3::new(-30.0, 25.0, 15.0);
    let lb = c + Vec3::new(30.0, 25.0, 15.0);
    let line = Layer::new(
        "line",
        "line",
        Geometry::Lines {
            segments: vec![[la.to_array(), lb.to_array()]],
            width_px: 6.0,
        },
        vec![ColourMode::uniform("cyan", [20, 220, 230])],
    );
    let Some(img) = render(&[quad, under, scan, line], &cam, 9.0) else {
        return;
    };
    for (p, want) in pts.iter().zip(&rgb) {
        let (s, _) = cam.project(*p, size).unwrap();
        let got = px(&img, s);
        assert!(close(got, *want, 2), "point at {s}: {got:?} vs {want:?}");
    }
    // The quad is lit by a headlight: its colour scaled by 0.3 + 0.7 |n.l|.
    let (s, _) = cam.project(c + Vec3::new(-25.0, -30.0, 0.0), size).unwrap();
    let got = px(&img, s);
    assert!(
        got[0] > got[1] && got[1] > got[2] && got[0] > 100,
        "quad {got:?}"
    );
    let (s, _) = cam.project(hidden, size).unwrap();
    let got = px(&img, s);
    assert!(
        !close(got, [255, 255, 255], 40),
        "hidden point drawn: {got:?}"
    );
    let (s, _) = cam.project((la + lb) * 0.5, size).unwrap();
    assert!(
        close(px(&img, s), [20, 220, 230], 2),
        "line {:?}",
        px(&img, s)
    );
    // A corner far from everything is background.
    assert!(close(px(&img, Vec2::new(2.0, 2.0)), BACKGROUND, 1));
}

#[test]
fn gpu_colour_maps_agree_with_the_cpu_mirror() {
    let cam = {
        let mut c = Camera::default();
        c.fit(Vec3::ZERO, 110.0);
        c.preset(deburr::render::camera::ViewPreset::Top);
        c
    };
    let size = Vec2::new(W as f32, H as f32);
    for map in [Colormap::Viridis, Colormap::Turbo] {
        let n = 17;
        let pts: Vec<[f32; 3]> = (0..n)
            .map(|i| [-96.0 + 12.0 * i as f32, 0.0, 0.0])
            .collect();
        // Values 10..30 mm over the range 10..30: t = i / 16 (some between stops).
        let values: Vec<f32> = (0..n).map(|i| 10.0 + 20.0 * i as f32 / 16.0).collect();
        let layer = Layer::new(
            "ramp",
            "ramp",
            Geometry::Points {
                positions: pts.clone(),
            },
            vec![ColourMode::scalar(
                "v",
                values,
                "mm",
                map,
                Some([10.0, 30.0]),
            )],
        );
        let Some(img) = render(std::slice::from_ref(&layer), &cam, 7.0) else {
            return;
        };
        for (i, p) in pts.iter().enumerate() {
            let (s, _) = cam.project(Vec3::from(*p), size).unwrap();
            let want = map.eval_u8(i as f32 / 16.0);
            let got = px(&img, s);
            assert!(
                close(got, want, 2),
                "{} t={}: GPU {got:?} vs CPU {want:?}",
                map.name(),
                i as f32 / 16.0
            );
            assert_eq!(layer.modes[0].colour_of(i), want);
        }
    }
}

#[test]
fn grid_cells_in_a_plane_take_their_values_colours() {
    use deburr::render::layers::{grid_cells, Colours, Legend};
    let mut cam = Camera::default();
    cam.fit(Vec3::new(0.0, 0.0, 10.0), 20.0);
    cam.preset(deburr::render::camera::ViewPreset::Top);
    let size = Vec2::new(W as f32, H as f32);
    let cells = [(-3, -1), (0, 0), (2, 1)];
    let cell = 4.0;
    let geo = grid_cells(Vec3::new(0.0, 0.0, 10.0), Vec3::X, Vec3::Y, cell, &cells);
    let values: Vec<f32> = [0.0f32, 0.5, 1.0].iter().flat_map(|v| [*v; 6]).collect();
    let layer = Layer::new(
        "cells",
        "cells",
        geo,
        vec![ColourMode {
            name: "burr layer".into(),
            colours: Colours::Scalar {
                values,
                range: [0.0, 1.0],
                map: Colormap::Turbo,
            },
            legend: Legend::None,
            readout: None,
        }],
    );
    let Some(img) = render(&[layer], &cam, 3.0) else {
        return;
    };
    for (k, (i, j)) in cells.iter().enumerate() {
        let c = Vec3::new((*i as f32 + 0.5) * cell, (*j as f32 + 0.5) * cell, 10.0);
        let (s, _) = cam.project(c, size).unwrap();
        let want = Colormap::Turbo.eval_u8(k as f32 * 0.5);
        // Seen head-on the headlight gives full brightness.
        assert!(
            close(px(&img, s), want, 3),
            "cell {k}: {:?} vs {want:?}",
            px(&img, s)
        );
    }
    // An empty cell of the grid is background.
    let (s, _) = cam
        .project(Vec3::new(-1.5 * cell, 1.5 * cell, 10.0), size)
        .unwrap();
    assert!(close(px(&img, s), BACKGROUND, 1));
}

/// A dense plate of points, one colour, filling the middle of the view.
fn plate(n_side: usize) -> Layer {
    let positions: Vec<[f32; 3]> = (0..n_side * n_side)
        .map(|k| {
            let (i, j) = (k % n_side, k / n_side);
            let t = |i: usize| -40.0 + 80.0 * i as f32 / (n_side - 1) as f32;
            [700.0 + t(i), -100.0 + t(j), 100.0]
        })
        .collect();
    Layer::new(
        "plate",
        "plate",
        Geometry::Points { positions },
        vec![ColourMode::uniform("tint", [250, 30, 30])],
    )
}

fn covered(img: &[u8]) -> usize {
    img.chunks(4)
        .filter(|p| !close([p[0], p[1], p[2]], BACKGROUND, 8))
        .count()
}

#[test]
fn an_unchanged_frame_reuses_its_image_and_any_change_draws_again() {
    let Some((device, queue)) = device() else {
        return;
    };
    let mut layer = plate(60);
    let mut r = SceneRenderer::new(&device, None);
    let mut cam = camera();
    cam.preset(deburr::render::camera::ViewPreset::Top);
    let frame = |r: &mut SceneRenderer, cam: &Camera, layer: &Layer, size: [u32; 2]| {
        r.sync(&device, std::slice::from_ref(layer));
        let f = FrameUniform::new(cam, size, 4.0);
        let mut enc = device.create_command_encoder(&Default::default());
        let drew = r.render(&device, &queue, &mut enc, size, &f, &[Draw::of(layer)]);
        queue.submit([enc.finish()]);
        (
            drew,
            gpu::read_back(&device, &queue, r.color_texture().unwrap()).unwrap(),
        )
    };
    let (drew, first) = frame(&mut r, &cam, &layer, [W, H]);
    assert!(drew && covered(&first) > 1000);
    // Nothing changed: nothing drawn, the same image.
    let (drew, again) = frame(&mut r, &cam, &layer, [W, H]);
    assert!(!drew);
    assert_eq!(first, again);
    assert_eq!(
        r.frames,
        gpu::FrameCounts {
            drawn: 1,
            reused: 1
        }
    );
    // The camera, the data, a colour and the size each draw again.
    cam.orbit(Vec2::new(40.0, 0.0));
    assert!(frame(&mut r, &cam, &layer, [W, H]).0);
    layer.version += 1;
    assert!(frame(&mut r, &cam, &layer, [W, H]).0);
    layer.opacity = 0.5;
    assert!(frame(&mut r, &cam, &layer, [W, H]).0);
    assert!(frame(&mut r, &cam, &layer, [W / 2, H]).0);
    assert!(!frame(&mut r, &cam, &layer, [W / 2, H]).0);
    assert_eq!(
        r.frames,
        gpu::FrameCounts {
            drawn: 5,
            reused: 2
        }
    );
}

#[test]
fn a_moving_camera_draws_an_even_subsample_within_its_budget() {
    // Every prefix of the upload order is spread over the whole cloud.
    let n = 100_000;
    let order = gpu::lod_order(n);
    let mut seen = order.clone();
    seen.sort_unstable();
    assert!(seen.iter().enumerate().all(|(i, &k)| k as usize == i));
    let prefix = n / 20;
    let mut deciles = [0usize; 10];
    for &k in &order[..prefix] {
        deciles[k as usize * 10 / n] += 1;
    }
    for d in deciles {
        assert!(
            (d as f64 - prefix as f64 / 10.0).abs() < 0.15 * prefix as f64 / 10.0,
            "{deciles:?}"
        );
    }
    // The budget shared in proportion; meshes and small scenes whole.
    let big = plate(400);
    let small = plate(100);
    let mesh = Layer::new(
        "mesh",
        "mesh",
        Geometry::Mesh {
            positions: vec![[0.0; 3]; 3],
            normals: vec![[0.0, 0.0, 1.0]; 3],
        },
        vec![ColourMode::uniform("grey", [128; 3])],
    );
    let layers = [&big, &small, &mesh];
    let totals: Vec<u32> = layers.iter().map(|l| l.geometry.len() as u32).collect();
    let mut draws: Vec<Draw> = layers.iter().map(|l| Draw::of(l)).collect();
    gpu::level_of_detail(&mut draws, &totals, 17_000);
    assert_eq!(draws[0].count, Some(16_000));
    assert_eq!(draws[1].count, Some(1_000));
    assert_eq!(draws[2].count, None);
    let mut whole: Vec<Draw> = layers.iter().map(|l| Draw::of(l)).collect();
    gpu::level_of_detail(&mut whole, &totals, 200_000);
    assert!(whole.iter().all(|d| d.count.is_none()));
    // Drawn: a tenth of the plate still covers the same area of the view.
    let Some((device, queue)) = device() else {
        return;
    };
    let mut cam = camera();
    cam.preset(deburr::render::camera::ViewPreset::Top);
    let mut r = SceneRenderer::new(&device, None);
    r.sync(&device, std::slice::from_ref(&big));
    let f = FrameUniform::new(&cam, [W, H], 3.0);
    let mut img = |draws: &[Draw]| {
        let mut enc = device.create_command_encoder(&Default::default());
        r.render(&device, &queue, &mut enc, [W, H], &f, draws);
        queue.submit([enc.finish()]);
        gpu::read_back(&device, &queue, r.color_texture().unwrap()).unwrap()
    };
    let all = covered(&img(&[Draw::of(&big)]));
    let mut lod = vec![Draw::of(&big)];
    gpu::level_of_detail(&mut lod, &[big.geometry.len() as u32], 16_000);
    let part = covered(&img(&lod));
    assert!(all > 5000, "{all}");
    assert!(part as f64 > 0.8 * all as f64, "{part} of {all}");
}

#[test]
fn points_without_a_value_are_grey_not_the_bottom_of_the_map() {
    let mut cam = Camera::default();
    cam.fit(Vec3::ZERO, 60.0);
    cam.preset(deburr::render::camera::ViewPreset::Top);
    let size = Vec2::new(W as f32, H as f32);
    let pts = vec![[-20.0, 0.0, 0.0], [20.0, 0.0, 0.0]];
    let mode = ColourMode::scalar(
        "B",
        vec![0.0, f32::NAN],
        "",
        Colormap::Turbo,
        Some([0.0, 1.0]),
    );
    assert_eq!(mode.colour_of(1), [140, 140, 140]);
    let layer = Layer::new(
        "b",
        "b",
        Geometry::Points {
            positions: pts.clone(),
        },
        vec![mode.clone()],
    );
    let Some(img) = render(&[layer], &cam, 9.0) else {
        return;
    };
    let at = |p: [f32; 3]| px(&img, cam.project(Vec3::from(p), size).unwrap().0);
    assert!(close(at(pts[0]), Colormap::Turbo.eval_u8(0.0), 2));
    assert!(close(at(pts[1]), [140, 140, 140], 2), "{:?}", at(pts[1]));
}

#[test]
fn the_hover_read_out_names_categories_and_points_without_a_value() {
    let mask = ColourMode::categories(
        "burr mask",
        &[0, 1, 2],
        &[
            "outside the band".to_string(),
            "surface".to_string(),
            "burr (B above 0.8)".to_string(),
        ],
    );
    assert_eq!(mask.readout_text(0).as_deref(), Some("outside the band"));
    assert_eq!(mask.readout_text(2).as_deref(), Some("burr (B above 0.8)"));
    let b = ColourMode::scalar("B", vec![0.25, f32::NAN], "", Colormap::Turbo, None);
    assert_eq!(b.readout_text(0).as_deref(), Some("0.250"));
    assert_eq!(b.readout_text(1).as_deref(), Some("no value here"));
    let d = ColourMode::scalar("distance", vec![1.5], "mm", Colormap::Turbo, None);
    assert_eq!(d.readout_text(0).as_deref(), Some("1.500 mm"));
    assert_eq!(d.readout_text(7), None);
}
