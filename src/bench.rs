//! `deburr bench register`: the registration steps timed on the data of
//! `../shared/bench/make_data.py`, in the shape `../shared/bench/peers.py`
//! prints, so the two tables compare line by line. Each step: one warm-up
//! call, then the median of `reps` calls.

use crate::planner::algorithms::global::{self, RansacParams};
use crate::planner::algorithms::registration::{align, Kernel, LocalParams, Source, Target};
use crate::planner::core::progress::Progress;
use crate::planner::geometry::math::{iso_from_rows, Iso3, Point3, Vec3};
use crate::planner::geometry::normals::{local_frames, Orientation};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::geometry::voxel::voxel_downsample;
use crate::planner::io::{self, Units};
use crate::planner::model::params::Cost;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub step: String,
    pub lib: String,
    pub input: String,
    pub n_in: usize,
    pub n_out: Option<usize>,
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub reps: usize,
    pub accuracy: Option<serde_json::Value>,
}

fn timed<T>(reps: usize, mut f: impl FnMut(usize) -> T) -> (f64, f64, f64, Vec<T>) {
    let _ = f(usize::MAX); // warm-up
    let mut times = Vec::new();
    let mut outs = Vec::new();
    for k in 0..reps.max(1) {
        let t0 = Instant::now();
        outs.push(f(k));
        times.push(t0.elapsed().as_secs_f64());
    }
    let mut s = times.clone();
    s.sort_by(f64::total_cmp);
    (s[s.len() / 2], s[0], s[s.len() - 1], outs)
}

fn print_row(r: &Row) {
    let acc = r
        .accuracy
        .as_ref()
        .map(|a| a.to_string())
        .unwrap_or_default();
    println!(
        "{:<34} {:<10} {:<22} {:>8} {:>8} {:>9.4} {:>2}  {}",
        r.step,
        r.lib,
        r.input,
        r.n_in,
        r.n_out.map(|n| n.to_string()).unwrap_or_default(),
        r.median_s,
        r.reps,
        acc
    );
}

/// Rotation (deg) and translation (mm) error of a scan -> model estimate,
/// as peers.py computes it: `E = T_est · T_scan_from_model`.
fn pose_err(est: &Iso3, t_scan_from_model: &Iso3) -> (f64, f64) {
    let e = est * t_scan_from_model;
    (e.rotation.angle().to_degrees(), e.translation.vector.norm())
}

fn rows4(v: &serde_json::Value) -> Result<[[f64; 4]; 4]> {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = v[i][j].as_f64().context("ground_truth.json: bad 4x4")?;
        }
    }
    Ok(m)
}

pub fn register(data: &Path, reps: usize, scans: &[String]) -> Result<Vec<Row>> {
    let gt: serde_json::Value = serde_json::from_slice(
        &std::fs::read(data.join("ground_truth.json")).with_context(|| {
            format!(
                "reading {}/ground_truth.json (run ../shared/bench/make_data.py first)",
                data.display()
            )
        })?,
    )?;
    let t_gt = iso_from_rows(&rows4(&gt["T_scan_from_model"])?)?;
    let t_ideal = iso_from_rows(&rows4(&gt["T_model_from_scan"])?)?;
    let axis = nalgebra::Unit::new_normalize(Vec3::new(1.0, 1.0, 0.0));
    let t_pert = Iso3::from_parts(
        Vec3::new(2.0, -1.5, 1.0).into(),
        nalgebra::UnitQuaternion::from_axis_angle(&axis, 2f64.to_radians()),
    );
    let t_init = t_pert * t_ideal;
    let mut rows = Vec::new();
    let mut add = |r: Row| {
        print_row(&r);
        rows.push(r);
    };
    println!(
        "{:<34} {:<10} {:<22} {:>8} {:>8} {:>9} {:>2}  accuracy",
        "step", "lib", "input", "n_in", "n_out", "median_s", "n"
    );

    // Target, as peers.py builds it: the CAD cloud voxelled at 1 and 2 mm.
    let cad = io::load_cloud(&data.join("cad_cloud.ply"), Units::Mm)?.data;
    let centre = cad
        .aabb()
        .map(|b| b.center())
        .unwrap_or_else(Point3::origin);
    let t1 = voxel_downsample(&cad, 1.0)?;
    let t2 = voxel_downsample(&cad, 2.0)?;
    let t1_tree = KdTree::new(&t1.points);
    let t2_tree = KdTree::new(&t2.points);
    let t1_frames = local_frames(&t1.points, 20, Orientation::AwayFrom(centre))?;
    let t2_frames = local_frames(&t2.points, 20, Orientation::AwayFrom(centre))?;
    let t2_fpfh = global::fpfh(&t2.points, &t2_frames.normals, &t2_tree, 10.0, 100)?;
    println!(
        "# target cad_cloud: {} pts -> voxel1: {}, voxel2: {}",
        cad.len(),
        t1.len(),
        t2.len()
    );

    for name in scans {
        let raw = io::load_cloud(&data.join(format!("{name}.ply")), Units::Mm)?.data;
        let n = raw.len();
        for v in [1.0, 2.0] {
            let (med, min, max, outs) = timed(reps, |_| {
                voxel_downsample(&raw, v).map(|c| c.len()).unwrap_or(0)
            });
            add(Row {
                step: format!("voxel_down_sample {v}mm"),
                lib: "deburr".into(),
                input: name.clone(),
                n_in: n,
                n_out: outs.last().copied(),
                median_s: med,
                min_s: min,
                max_s: max,
                reps,
                accuracy: None,
            });
        }
        let d1 = voxel_downsample(&raw, 1.0)?;
        let d2 = voxel_downsample(&raw, 2.0)?;
        let sc = d1.aabb().map(|b| b.center()).unwrap_or_else(Point3::origin);
        let (med, min, max, _) = timed(reps, |_| {
            local_frames(&d1.points, 20, Orientation::AwayFrom(sc))
                .map(|f| f.normals.len())
                .unwrap_or(0)
        });
        add(Row {
            step: "normals+covariances KNN20".into(),
            lib: "deburr".into(),
            input: format!("{name} v1"),
            n_in: d1.len(),
            n_out: None,
            median_s: med,
            min_s: min,
            max_s: max,
            reps,
            accuracy: None,
        });
        let d1_frames = local_frames(&d1.points, 20, Orientation::AwayFrom(sc))?;
        let d2_tree = KdTree::new(&d2.points);
        let d2_frames = local_frames(&d2.points, 20, Orientation::AwayFrom(sc))?;
        let (med, min, max, outs) = timed(reps, |_| {
            global::fpfh(&d2.points, &d2_frames.normals, &d2_tree, 10.0, 100).unwrap_or_default()
        });
        add(Row {
            step: "compute_fpfh_feature r10 nn100".into(),
            lib: "deburr".into(),
            input: format!("{name} v2"),
            n_in: d2.len(),
            n_out: None,
            median_s: med,
            min_s: min,
            max_s: max,
            reps,
            accuracy: None,
        });
        let s_fpfh = outs.into_iter().last().unwrap_or_default();
        // RANSAC as peers.py configures Open3D's, one seed per run.
        let (med, min, max, outs) = timed(reps, |k| {
            let corr = global::feature_correspondences(&s_fpfh, &t2_fpfh, true);
            let p = RansacParams {
                distance_mm: 3.0,
                edge_ratio: 0.9,
                max_iterations: 100_000,
                confidence: 0.999,
                mutual: true,
                seed: k as u64,
                ..Default::default()
            };
            global::ransac(
                &d2.points,
                &t2.points,
                &corr,
                &t2_tree,
                &p,
                &Progress::none(),
            )
            .map(|r| r.t_target_from_source)
            .ok()
        });
        let errs: Vec<(f64, f64)> = outs
            .iter()
            .map(|t| t.map_or((180.0, 1e9), |t| pose_err(&t, &t_gt)))
            .collect();
        let ok = errs.iter().filter(|e| e.0 < 3.0 && e.1 < 5.0).count();
        let mut er = errs.clone();
        er.sort_by(|a, b| a.0.total_cmp(&b.0));
        add(Row {
            step: "ransac_on_fpfh (tutorial cfg)".into(),
            lib: "deburr".into(),
            input: format!("{name} v2"),
            n_in: d2.len(),
            n_out: None,
            median_s: med,
            min_s: min,
            max_s: max,
            reps,
            accuracy: Some(
                serde_json::json!({"success_rate": ok as f64 / errs.len() as f64, "rot_err_deg_median": er[er.len() / 2].0, "runs_rot_trans_err": errs}),
            ),
        });
        let target = Target {
            points: &t1.points,
            tree: &t1_tree,
            grid: None,
            normals: Some(&t1_frames.normals),
            covariances: Some(&t1_frames.covariances),
        };
        let source = Source {
            points: &d1.points,
            normals: Some(&d1_frames.normals),
            covariances: Some(&d1_frames.covariances),
        };
        for (label, cost, forced) in [
            ("icp point-to-plane", Cost::Plane, true),
            ("generalized_icp (cov KNN20)", Cost::Gicp, true),
            ("icp point-to-plane, to convergence", Cost::Plane, false),
            ("gicp, to convergence", Cost::Gicp, false),
        ] {
            let lp = LocalParams {
                cost,
                kernel: Kernel::None,
                max_correspondence_mm: 5.0,
                max_iterations: 30,
                relative_tolerance: if forced { -1.0 } else { 1e-6 },
                ..Default::default()
            };
            let (med, min, max, outs) = timed(reps, |_| {
                align(&source, &target, &t_init, &lp, &Progress::none()).ok()
            });
            let acc = outs.last().and_then(|r| r.as_ref()).map(|r| {
                let (a, t) = pose_err(&r.t_target_from_source, &t_gt);
                serde_json::json!({"rot_err_deg": a, "trans_err_mm": t, "fitness": r.fitness, "inlier_rmse_mm": r.inlier_rmse_mm, "iterations": r.iterations})
            });
            add(Row {
                step: label.into(),
                lib: "deburr".into(),
                input: format!("{name} v1"),
                n_in: d1.len(),
                n_out: None,
                median_s: med,
                min_s: min,
                max_s: max,
                reps,
                accuracy: acc,
            });
        }
    }
    Ok(rows)
}

/// One edit's latency in the app (`deburr bench workflow`).
#[cfg(feature = "gui")]
#[derive(Debug, Clone, serde::Serialize)]
pub struct WorkflowRow {
    pub edit: String,
    /// What was timed: "recolour" (the burr mask from the last features,
    /// as the app shows at once) or "downstream" (the pipeline re-run from
    /// the edited stage through export, cached stages reused, plus
    /// building the path layers and summary the app shows).
    pub what: String,
    pub stages_run: Vec<String>,
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub reps: usize,
}

/// `deburr bench workflow`: runs the job once, then for each edit the app
/// offers as a slider times the immediate recolour (where there is one)
/// and the background re-run, alternating the value between two settings
/// so every rep is a real change.
#[cfg(feature = "gui")]
pub fn workflow(job_path: &Path, reps: usize) -> Result<Vec<WorkflowRow>> {
    use crate::app::scene;
    use crate::app::worker::{self, Msg, Request};
    use crate::planner::model::job::Job;
    use crate::planner::pipeline::{Pipeline, StageStatus};
    let job = Job::load(job_path)?;
    let mut pipe = Pipeline::new();
    let mut sent: worker::Sent = [None; 9];
    // What the app's worker does for an edit: every stage in turn, and the
    // layers and summaries of each whose result changed.
    let failed = std::cell::RefCell::new(None);
    let sink = |m: Msg| {
        if let Msg::Status(_, st) = &m {
            if let Some((s, StageStatus::Failed { message })) = st
                .iter()
                .find(|s| matches!(s.1, StageStatus::Failed { .. }))
            {
                *failed.borrow_mut() = Some(format!("{} failed: {message}", s.name()));
            }
        }
        std::hint::black_box(&m);
    };
    let request = |j: &Job| Request {
        job: j.clone(),
        progress: Progress::none(),
        generation: 0,
        compare: false,
    };
    let t0 = Instant::now();
    let ok = worker::run(&mut pipe, &request(&job), &mut sent, &sink);
    if let Some(m) = failed.borrow_mut().take() {
        anyhow::bail!("{m} on {}", job_path.display());
    }
    anyhow::ensure!(ok, "the run on {} stopped early", job_path.display());
    let inputs = pipe
        .inputs
        .as_ref()
        .map(|x| x.1.clone())
        .context("no inputs")?;
    println!(
        "# {}: {} scan points; first full run {:.2} s",
        job_path.display(),
        inputs.scan.len(),
        t0.elapsed().as_secs_f64()
    );
    println!(
        "{:<28} {:<11} {:>9} {:>9} {:>9}  stages re-run",
        "edit", "what", "median_s", "min_s", "max_s"
    );
    let mut scan = scene::scan_layer(&inputs);
    type Edit = (&'static str, fn(&mut Job, bool), bool);
    let edits: [Edit; 5] = [
        (
            "B_thr 0.8 <-> 0.9",
            |j, f| j.params.segment.b_thr = if f { 0.9 } else { 0.8 },
            true,
        ),
        (
            "w1 1.0 <-> 1.2",
            |j, f| j.params.segment.w1 = if f { 1.2 } else { 1.0 },
            true,
        ),
        (
            "w2 2.0 <-> 2.4",
            |j, f| j.params.segment.w2 = if f { 2.4 } else { 2.0 },
            true,
        ),
        (
            "safety factor 0.8 <-> 0.7",
            |j, f| j.params.feed.safety_factor = if f { 0.7 } else { 0.8 },
            false,
        ),
        (
            "feed table row 1 19.5 <-> 18",
            |j, f| j.params.feed.table_mm_mm_s[0][1] = if f { 18.0 } else { 19.5 },
            false,
        ),
    ];
    let mut rows = Vec::new();
    for (name, apply, recolour) in edits {
        let mut add = |what: &str, stages: Vec<String>, times: &mut Vec<f64>| {
            times.sort_by(f64::total_cmp);
            let r = WorkflowRow {
                edit: name.into(),
                what: what.into(),
                stages_run: stages,
                median_s: times[times.len() / 2],
                min_s: times[0],
                max_s: times[times.len() - 1],
                reps: times.len(),
            };
            println!(
                "{:<28} {:<11} {:>9.4} {:>9.4} {:>9.4}  {}",
                r.edit,
                r.what,
                r.median_s,
                r.min_s,
                r.max_s,
                r.stages_run.join(" ")
            );
            rows.push(r);
        };
        let (mut t_rec, mut t_down) = (Vec::new(), Vec::new());
        let mut ran = Vec::new();
        for k in 0..reps.max(1) * 2 {
            let mut j = job.clone();
            apply(&mut j, k % 2 == 0);
            if recolour {
                let seg = pipe
                    .segment
                    .as_ref()
                    .map(|x| x.1.clone())
                    .context("no segmentation")?;
                let p = &j.params.segment;
                let t = Instant::now();
                let (b, label, _) = scene::burr_preview(&seg, p.w1, p.w2, p.b_thr);
                scene::add_burr_modes(&mut scan, b, &label, p.b_thr);
                t_rec.push(t.elapsed().as_secs_f64());
            }
            let statuses = std::cell::RefCell::new(Vec::new());
            let t = Instant::now();
            let ok = worker::run(&mut pipe, &request(&j), &mut sent, &|m: Msg| {
                if let Msg::Status(_, st) = &m {
                    statuses.borrow_mut().extend(
                        st.iter()
                            .filter(|s| matches!(s.1, StageStatus::Ran { .. }))
                            .map(|s| s.0.name().to_string()),
                    );
                }
                std::hint::black_box(&m);
            });
            t_down.push(t.elapsed().as_secs_f64());
            anyhow::ensure!(ok, "the run after '{name}' stopped early");
            let mut st = statuses.into_inner();
            st.dedup();
            ran = st;
        }
        if recolour {
            add("recolour", vec![], &mut t_rec);
        }
        add("downstream", ran, &mut t_down);
    }
    Ok(rows)
}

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

/// `deburr bench deform`: plain NICP and TC-NICP on peers.py's non-rigid case
/// (template_5k.ply onto scan_100k voxelled at 2 mm and moved into the model
/// frame by the ground truth, leaving the 3 % x-scale), the row trimesh's
/// `nricp_amberg` fills there; and on a generated cover (a ~5k-node template
/// against its ~50k non-burr prepared scan points).
pub fn deform(data: Option<&Path>, reps: usize) -> Result<Vec<Row>> {
    use crate::planner::algorithms::nicp::{self, Template};
    use crate::planner::model::params::DeformParams;
    use crate::planner::model::tolerance::{Dimension, ToleranceSpec};
    let mut rows = Vec::new();
    let mut add = |r: Row| {
        print_row(&r);
        rows.push(r);
    };
    println!(
        "{:<34} {:<10} {:<22} {:>8} {:>8} {:>9} {:>2}  accuracy",
        "step", "lib", "input", "n_in", "n_out", "median_s", "n"
    );
    let dp = DeformParams::default();
    if let Some(data) = data {
        let gt: serde_json::Value = serde_json::from_slice(
            &std::fs::read(data.join("ground_truth.json")).with_context(|| {
                format!(
                    "reading {}/ground_truth.json (run ../shared/bench/make_data.py first)",
                    data.display()
                )
            })?,
        )?;
        let t_ideal = iso_from_rows(&rows4(&gt["T_model_from_scan"])?)?;
        let s = rows4(&gt["S"])?;
        let scale = |p: &Point3| {
            Point3::new(
                s[0][0] * p.x + s[0][1] * p.y + s[0][2] * p.z + s[0][3],
                s[1][0] * p.x + s[1][1] * p.y + s[1][2] * p.z + s[1][3],
                s[2][0] * p.x + s[2][1] * p.y + s[2][2] * p.z + s[2][3],
            )
        };
        let tm = io::load_mesh(&data.join("template_5k.ply"), Units::Mm)?.data;
        let normals = tm.vertex_normals();
        let t = Template::new(tm.vertices.clone(), normals, dp.graph_k)?;
        let mut scan = io::load_cloud(&data.join("scan_100k.ply"), Units::Mm)?.data;
        scan.transform(&t_ideal);
        let d = voxel_downsample(&scan, 2.0)?;
        let tree = KdTree::new(&d.points);
        let centre = tm.aabb().map_or_else(Point3::origin, |b| b.center());
        let nrm = local_frames(&d.points, 20, Orientation::AwayFrom(centre))?.normals;
        let target = nicp::Target {
            points: &d.points,
            normals: &nrm,
            tree: &tree,
        };
        // TC-NICP's spec: the length along x at ±3.5 % (the data is 3 %
        // long), 0.5 mm profile.
        let b = tm.aabb().context("template_5k.ply has no vertices")?;
        let spec = ToleranceSpec {
            dimensions: vec![Dimension {
                name: "length".into(),
                direction: [1.0, 0.0, 0.0],
                extent_mm: [b.min.x, b.max.x],
                nominal_mm: b.max.x - b.min.x,
                lower_mm: -0.035 * (b.max.x - b.min.x),
                upper_mm: 0.035 * (b.max.x - b.min.x),
                levels: 5,
            }],
            profile_mm: 0.5,
        };
        let ideal: Vec<Point3> = tm.vertices.iter().map(scale).collect();
        let before: f64 = tm
            .vertices
            .iter()
            .zip(&ideal)
            .map(|(a, b)| (a - b).norm())
            .sum::<f64>()
            / ideal.len() as f64;
        for (label, bounds) in [("NICP", None), ("TC-NICP", Some(&spec))] {
            let (med, min, max, outs) = timed(reps, |_| {
                nicp::register(&t, &target, &dp, bounds, None, &Progress::none())
            });
            let r = outs.into_iter().last().context("no run")??;
            let errs: Vec<f64> = tm
                .vertices
                .iter()
                .zip(&r.displacement)
                .zip(&ideal)
                .map(|((v, u), i)| (v + u - i).norm())
                .collect();
            add(Row {
                step: format!("{label} (default schedule)"),
                lib: "deburr".into(),
                input: "template_5k -> scan v2".into(),
                n_in: t.len(),
                n_out: Some(d.len()),
                median_s: med,
                min_s: min,
                max_s: max,
                reps,
                accuracy: Some(serde_json::json!({
                    "mean_vertex_err_mm": errs.iter().sum::<f64>() / errs.len() as f64,
                    "max_vertex_err_mm": errs.iter().copied().fold(0.0, f64::max),
                    "mean_vertex_err_before_mm": before,
                    "iterations": r.report.iterations,
                    "projected_nodes": r.report.projected_nodes,
                })),
            });
        }
    }
    // A generated cover: segment it, then time the deformation alone.
    let (job, seg) = segmented_cover()?;
    let ps = &seg.part;
    for (label, bounded) in [("NICP", false), ("TC-NICP", true)] {
        let (med, min, max, outs) = timed(reps, |_| {
            crate::planner::stages::segment::deform_to(
                ps,
                &seg.data_points,
                &seg.data_normals,
                &job.params.deform,
                bounded,
                &Progress::none(),
            )
        });
        let r = outs.into_iter().last().context("no run")??;
        add(Row {
            step: format!("{label} (default schedule)"),
            lib: "deburr".into(),
            input: "cover template -> scan".into(),
            n_in: ps.template.len(),
            n_out: Some(seg.data_points.len()),
            median_s: med,
            min_s: min,
            max_s: max,
            reps,
            accuracy: Some(serde_json::json!({
                "iterations": r.report.iterations,
                "projected_nodes": r.report.projected_nodes,
                "max_displacement_mm": r.report.max_displacement_mm,
            })),
        });
    }
    // The same template against a denser target: the non-burr scan at
    // 0.75 mm voxels (about 50k points), normals from 20 neighbours.
    let (pts, nrm) = dense_non_burr(&seg)?;
    let (med, min, max, outs) = timed(reps, |_| {
        crate::planner::stages::segment::deform_to(
            ps,
            &pts,
            &nrm,
            &job.params.deform,
            true,
            &Progress::none(),
        )
    });
    let r = outs.into_iter().last().context("no run")??;
    add(Row {
        step: "TC-NICP (default schedule)".into(),
        lib: "deburr".into(),
        input: "cover template -> 50k".into(),
        n_in: ps.template.len(),
        n_out: Some(pts.len()),
        median_s: med,
        min_s: min,
        max_s: max,
        reps,
        accuracy: Some(serde_json::json!({
            "iterations": r.report.iterations,
            "projected_nodes": r.report.projected_nodes,
            "max_displacement_mm": r.report.max_displacement_mm,
        })),
    });
    Ok(rows)
}

/// A fresh folder under the temp dir (removed by the caller).
fn tempfile_dir() -> Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("deburr-bench-deform-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    Ok(d)
}

/// `deburr bench variants`: the variant method's run time against the number
/// of variants, on a generated cover's non-burr scan points at 0.75 mm
/// voxels (about 50k points).
pub fn variants(reps: usize) -> Result<Vec<Row>> {
    use crate::planner::algorithms::variants;
    let mut rows = Vec::new();
    let (job, seg) = segmented_cover()?;
    let ps = &seg.part;
    let (pts, nrm) = dense_non_burr(&seg)?;
    println!(
        "{:<34} {:<10} {:<22} {:>8} {:>8} {:>9} {:>2}  per variant",
        "step", "lib", "input", "variants", "points", "median_s", "n"
    );
    let cad = &ps.located.inputs.cad;
    let configs: [(&[&str], Option<usize>); 4] = [
        (&["length"], None),
        (&["length", "width"], None),
        (&["length", "width", "height"], Some(3)),
        (&["length", "width", "height"], None),
    ];
    for (dims, levels) in configs {
        let mut spec = job.tolerances.clone();
        if let Some(l) = levels {
            spec.dimensions.iter_mut().for_each(|d| d.levels = l);
        }
        let vp = crate::planner::model::params::VariantParams {
            dimensions: dims.iter().map(|s| s.to_string()).collect(),
            ..job.params.variants.clone()
        };
        let (med, min, max, outs) = timed(reps, |_| {
            variants::run(
                cad,
                &ps.plane.plane,
                &spec,
                (&pts, &nrm),
                &vp,
                job.seed,
                &Progress::none(),
            )
        });
        let r = outs.into_iter().last().context("no run")??;
        let row = Row {
            step: format!("variants: {}", dims.join(" x ")),
            lib: "deburr".into(),
            input: "cover -> 50k".into(),
            n_in: r.count,
            n_out: Some(pts.len()),
            median_s: med,
            min_s: min,
            max_s: max,
            reps,
            accuracy: Some(serde_json::json!({
                "s_per_variant": med / r.count.max(1) as f64,
                "chosen": r.best().map(|b| b.variant.label()),
            })),
        };
        print_row(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// The default generated cover, run up to segmentation.
fn segmented_cover() -> Result<(
    crate::planner::model::job::Job,
    std::sync::Arc<crate::planner::pipeline::SegmentOutput>,
)> {
    let case = crate::planner::synth::generate(&Default::default(), &Progress::none())?;
    let dir = tempfile_dir()?;
    crate::planner::synth::write_case(&case, &dir, "cover")?;
    let job = crate::planner::model::job::Job::load(&dir.join("cover.deburr.toml"))?;
    let mut pl = crate::planner::pipeline::Pipeline::new();
    pl.run(
        &job,
        crate::planner::core::progress::Stage::Segment,
        &Progress::none(),
    );
    let _ = std::fs::remove_dir_all(&dir);
    let (_, seg) = pl
        .segment
        .clone()
        .context("the generated cover did not segment")?;
    Ok((job, seg))
}

/// The non-burr scan at 0.75 mm voxels (about 50k points on the cover),
/// normals from 20 neighbours.
fn dense_non_burr(
    seg: &crate::planner::pipeline::SegmentOutput,
) -> Result<(Vec<Point3>, Vec<Vec3>)> {
    let ps = &seg.part;
    let burr: std::collections::HashSet<usize> = seg.burr_indices.iter().copied().collect();
    let keep: Vec<usize> = (0..ps.scan.len()).filter(|i| !burr.contains(i)).collect();
    let dense = voxel_downsample(&ps.scan.select(&keep), 0.75)?;
    let centre = dense.aabb().map_or_else(Point3::origin, |b| b.center());
    let dn = local_frames(&dense.points, 20, Orientation::AwayFrom(centre))?.normals;
    Ok(dense
        .points
        .iter()
        .zip(&dn)
        .filter(|(_, n)| n.norm_squared() > 0.0)
        .map(|(p, n)| (*p, *n))
        .unzip())
}
