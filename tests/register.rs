//! Rigid registration against known answers: generated parts (exact pose),
//! the Stanford bunny (Stanford's poses), the real CAD + lidar pairs, and the
//! robust fit's resistance to flash.

mod common;
use deburr::planner::algorithms::localise::local::align_schedule;
use deburr::planner::algorithms::registration::{Kernel, LocalParams, Source, Target};
use deburr::planner::core::progress::Progress;
use deburr::planner::core::rng::Rng;
use deburr::planner::geometry::math::{Iso3, Point3, Vec3};
use deburr::planner::geometry::normals::Orientation;
use deburr::planner::geometry::spatial::KdTree;
use deburr::planner::io::{self, Units};
use deburr::planner::model::params::Cost;
use deburr::planner::model::params::{PrepParams, RigidParams};
use deburr::planner::stages::prep::{self, PrepOutput};
use deburr::planner::stages::rigid;
use deburr::planner::synth::{self, PartKind, SynthCase, SynthParams};
use nalgebra::UnitQuaternion;

fn clean_case(part: PartKind, seed: u64) -> SynthCase {
    let p = SynthParams {
        part,
        seed,
        deform_pct: 0.0,
        warp_mm: 0.0,
        stitch_mm: 0.0,
        stitch_deg: 0.0,
        flash: false,
        scan_spacing_mm: 0.8,
        ..Default::default()
    };
    synth::generate(&p, &Progress::none()).unwrap()
}

/// Clean cases have no stitching error, so stitching is off for them (its
/// own noise floor is ~0.03 deg per view, see prep::run).
fn prep_case(c: &SynthCase) -> PrepOutput {
    let stitch = c.truth.params.stitch_mm > 0.0 || c.truth.params.stitch_deg > 0.0;
    prep::run(
        &c.scan,
        &c.nominal,
        &PrepParams {
            stitch,
            ..Default::default()
        },
        1,
        &Progress::none(),
    )
    .unwrap()
}

/// Error of an estimated pose against the truth, as a motion of the part in
/// its own frame (so no lever arm to the robot origin): degrees, mm.
fn pose_error(est: &Iso3, truth: &Iso3) -> (f64, f64) {
    let e = truth.inverse() * est;
    (e.rotation.angle().to_degrees(), e.translation.vector.norm())
}

fn random_offset(rng: &mut Rng, deg: f64, mm: f64) -> Iso3 {
    let axis = nalgebra::Unit::new_normalize(Vec3::new(rng.normal(), rng.normal(), rng.normal()));
    let dir = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
    Iso3::from_parts(
        (dir * rng.range(0.0, mm)).into(),
        UnitQuaternion::from_axis_angle(&axis, rng.range(0.0, deg).to_radians()),
    )
}

fn schedule(cost: Cost) -> Vec<LocalParams> {
    [40.0, 10.0, 3.0, 1.5]
        .iter()
        .map(|&d| LocalParams {
            cost,
            kernel: Kernel::None,
            max_correspondence_mm: d,
            max_iterations: if cost == Cost::Icp { 150 } else { 60 },
            ..Default::default()
        })
        .collect()
}

#[test]
fn local_methods_converge_from_20_starts_forward_and_inverse() {
    let c = clean_case(PartKind::Cover, 21);
    let truth = deburr::planner::geometry::math::iso_from_rows(&c.truth.t_robot_from_part).unwrap();
    let pr = prep_case(&c);
    let cad_tree = KdTree::new(&pr.cad.cloud.points);
    let scan_tree = KdTree::new(&pr.scan.cloud.points);
    let cad_t = Target {
        points: &pr.cad.cloud.points,
        tree: &cad_tree,
        grid: None,
        normals: Some(&pr.cad.frames.normals),
        covariances: Some(&pr.cad.frames.covariances),
    };
    let scan_s = Source {
        points: &pr.scan.cloud.points,
        normals: Some(&pr.scan.frames.normals),
        covariances: Some(&pr.scan.frames.covariances),
    };
    let mut rng = Rng::new(5);
    let mut worst = (0.0f64, 0.0f64);
    for cost in [Cost::Icp, Cost::Plane, Cost::Gicp] {
        for k in 0..20 {
            // Start 10 deg / 20 mm off, about the part.
            let start = (truth * random_offset(&mut rng, 10.0, 20.0)).inverse();
            let r = align_schedule(&scan_s, &cad_t, &start, &schedule(cost), &Progress::none())
                .unwrap();
            let (a, t) = pose_error(&r.last().unwrap().t_target_from_source.inverse(), &truth);
            worst = (worst.0.max(a), worst.1.max(t));
            assert!(
                a < 0.02 && t < 0.02,
                "{cost:?} start {k}: {a:.4} deg, {t:.4} mm"
            );
        }
    }
    eprintln!(
        "scan -> CAD, 60 starts: worst {:.4} deg, {:.4} mm",
        worst.0, worst.1
    );
    // Inverse: the CAD's reference cloud onto the scan (scan-side normals).
    let scan_t = Target {
        points: &pr.scan.cloud.points,
        tree: &scan_tree,
        grid: None,
        normals: Some(&pr.scan.frames.normals),
        covariances: Some(&pr.scan.frames.covariances),
    };
    // Only the CAD points the scanner could see have partners: keep those
    // near the scan at the true pose (a trimmed set).
    let visible: Vec<Point3> = pr
        .cad
        .cloud
        .points
        .iter()
        .filter(|p| scan_tree.nearest(&(truth * **p)).unwrap().dist < 1.0)
        .copied()
        .collect();
    let vis_cov: Vec<_> = pr
        .cad
        .cloud
        .points
        .iter()
        .zip(&pr.cad.frames.covariances)
        .filter(|(p, _)| scan_tree.nearest(&(truth * **p)).unwrap().dist < 1.0)
        .map(|(_, c)| *c)
        .collect();
    let cad_s = Source {
        points: &visible,
        normals: None,
        covariances: Some(&vis_cov),
    };
    for cost in [Cost::Plane, Cost::Gicp] {
        for _ in 0..5 {
            let start = truth * random_offset(&mut rng, 10.0, 20.0);
            let r = align_schedule(&cad_s, &scan_t, &start, &schedule(cost), &Progress::none())
                .unwrap();
            let (a, t) = pose_error(&r.last().unwrap().t_target_from_source, &truth);
            assert!(
                a < 0.02 && t < 0.02,
                "inverse {cost:?}: {a:.4} deg, {t:.4} mm"
            );
        }
    }
}

#[test]
fn global_then_local_from_any_start() {
    for (part, seed) in [(PartKind::Cover, 31), (PartKind::Flange, 32)] {
        let c = clean_case(part, seed);
        let truth =
            deburr::planner::geometry::math::iso_from_rows(&c.truth.t_robot_from_part).unwrap();
        let pr = prep_case(&c);
        let mut rng = Rng::new(seed);
        // 20 random starting poses for the cover, 6 for the flange.
        let starts = if part == PartKind::Cover { 20 } else { 6 };
        for k in 0..starts {
            // Any orientation: move the scan by a random rigid motion.
            let m = Iso3::from_parts(
                Vec3::new(
                    rng.range(-300.0, 300.0),
                    rng.range(-300.0, 300.0),
                    rng.range(-300.0, 300.0),
                )
                .into(),
                UnitQuaternion::from_euler_angles(
                    rng.range(-3.1, 3.1),
                    rng.range(-1.5, 1.5),
                    rng.range(-3.1, 3.1),
                ),
            );
            let mut scan = pr.scan.clone();
            scan.cloud.transform(&m);
            scan.frames.normals = scan.cloud.normals.clone().unwrap();
            let r3 = m.rotation.to_rotation_matrix().into_inner();
            for cv in &mut scan.frames.covariances {
                *cv = r3 * *cv * r3.transpose();
            }
            let out = rigid::run(
                &scan,
                &pr.cad,
                1.0,
                &RigidParams::default(),
                k,
                &Progress::none(),
            )
            .unwrap();
            let (a, t) = pose_error(&out.t_robot_from_part, &(m * truth));
            assert!(
                a < 0.02 && t < 0.02,
                "{part:?} start {k}: {a:.4} deg, {t:.4} mm (global inliers {:?})",
                out.global.as_ref().map(|g| g.inliers)
            );
        }
    }
}

/// `p_model = R(q)^T · p_scan + t` (SOURCES.md), q = (qx, qy, qz, qw).
fn stanford_pose(conf: &str, name: &str) -> Iso3 {
    let line = conf.lines().find(|l| l.contains(name)).unwrap();
    let v: Vec<f64> = line
        .split_whitespace()
        .skip(2)
        .map(|x| x.parse().unwrap())
        .collect();
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[6], v[3], v[4], v[5]));
    let t = Vec3::new(v[0], v[1], v[2]) * 1000.0;
    Iso3::from_parts(t.into(), q.inverse())
}

#[test]
fn stanford_bunny_45_onto_0() {
    let conf = std::fs::read_to_string(common::data("scans/stanford_bunny/bun.conf")).unwrap();
    let m0 = stanford_pose(&conf, "bun000");
    let m45 = stanford_pose(&conf, "bun045");
    let truth = m0.inverse() * m45; // bun045 -> bun000 scan frame
    let load = |f: &str| io::load_cloud(&common::data(f), Units::M).unwrap().data;
    let (s, t) = (
        load("scans/stanford_bunny/bun045.ply"),
        load("scans/stanford_bunny/bun000.ply"),
    );
    let ps = deburr::planner::algorithms::prepared::prepare(
        &s,
        1.0,
        20,
        2.0,
        20,
        Orientation::Toward(Point3::new(0.0, 0.0, 1000.0)),
    )
    .unwrap();
    let pt = deburr::planner::algorithms::prepared::prepare(
        &t,
        1.0,
        20,
        2.0,
        20,
        Orientation::Toward(Point3::new(0.0, 0.0, 1000.0)),
    )
    .unwrap();
    let p = RigidParams {
        fpfh_radius_mm: 10.0,
        global_voxel_mm: 2.5,
        ransac_distance_mm: 4.0,
        max_correspondence_mm: 5.0,
        ..Default::default()
    };
    let out = rigid::run(&ps, &pt, 1.0, &p, 7, &Progress::none()).unwrap();
    let est = out.t_robot_from_part.inverse(); // run() reports target_from_source inverted
    let (a, tr) = pose_error(&est, &truth);
    eprintln!(
        "bunny: {a:.3} deg, {tr:.3} mm, fitness {:.3}",
        out.result().unwrap().fitness
    );
    assert!(a < 0.5 && tr < 1.0, "bunny: {a} deg, {tr} mm");
}

/// The four real lidar scans and their CAD (shared data, metres).
const LIDAR_PAIRS: [(&str, &str); 4] = [
    (
        "cad_scan_pairs/weld_shape1/shape1_cad.ply",
        "cad_scan_pairs/weld_shape1/shape1_0deg_filtered_scan.pcd",
    ),
    (
        "cad_scan_pairs/weld_shape1/shape1_cad.ply",
        "cad_scan_pairs/weld_shape1/shape1_90deg_filtered_scan.pcd",
    ),
    (
        "cad_scan_pairs/weld_shape2/shape2_cad.ply",
        "cad_scan_pairs/weld_shape2/shape2_45deg_filtered_scan.pcd",
    ),
    (
        "cad_scan_pairs/weld_shape2/shape2_cad.ply",
        "cad_scan_pairs/weld_shape2/shape2_60deg_filtered_scan.pcd",
    ),
];

#[test]
fn real_cad_and_lidar_pairs() {
    for (cad, scan) in LIDAR_PAIRS {
        let mesh = io::load_mesh(&common::data(cad), Units::M).unwrap().data;
        let cloud = io::load_cloud(&common::data(scan), Units::M).unwrap().data;
        let pp = PrepParams {
            voxel_mm: 3.0,
            outlier_k: 10,
            normal_k: 15,
            stitch: false,
            cad_spacing_mm: 1.5,
            ..Default::default()
        };
        let pr = prep::run(&cloud, &mesh, &pp, 1, &Progress::none()).unwrap();
        // Sparse lidar (about 6 mm spacing, mm noise): coarse features.
        let p = RigidParams {
            global_voxel_mm: 5.0,
            fpfh_radius_mm: 25.0,
            ransac_distance_mm: 8.0,
            max_correspondence_mm: 10.0,
            tukey_mm: 6.0,
            method: deburr::planner::model::params::Cost::Plane,
            global_scales: vec![1.0, 1.6, 2.5],
            ransac_restarts: 2,
            fine_correspondence_mm: 5.0,
            ..Default::default()
        };
        let out = rigid::run(&pr.scan, &pr.cad, 3.0, &p, 3, &Progress::none()).unwrap();
        let t = out.t_robot_from_part.inverse();
        let within = within_of_surface(&mesh, &cloud.points, &t, 5.0);
        eprintln!("{scan}: {:.1} % within 5 mm", within * 100.0);
        // Sparse, noisy lidar of near-symmetric welded parts: global
        // registration at three scales, two RANSAC seeds each.
        let need = 0.90;
        assert!(
            within >= need,
            "{scan}: only {:.1} % of scan points within 5 mm",
            within * 100.0
        );
    }
}

/// The pipeline's own prep and rigid stages at their defaults on the four
/// real lidar scans (issue 22): the prep stage measures the scan's spacing
/// (about 2.9 mm), takes it as the voxel and the rigid stage's lengths
/// grow by the same factor; no hand tuning. At least 90 % of each scan
/// lands within 5 mm of the CAD.
#[test]
fn real_lidar_pairs_at_the_pipeline_defaults() {
    for (cad, scan) in LIDAR_PAIRS {
        let mesh = io::load_mesh(&common::data(cad), Units::M).unwrap().data;
        let cloud = io::load_cloud(&common::data(scan), Units::M).unwrap().data;
        let pp = PrepParams::default();
        let pr = prep::run(&cloud, &mesh, &pp, 1, &Progress::none()).unwrap();
        let s = pr.sampling.unwrap();
        let p = RigidParams::default().scaled(pr.scale(pp.voxel_mm));
        let out = rigid::run(&pr.scan, &pr.cad, pr.voxel_mm, &p, 3, &Progress::none()).unwrap();
        let t = out.t_robot_from_part.inverse();
        let within = within_of_surface(&mesh, &cloud.points, &t, 5.0);
        eprintln!(
            "{scan}: spacing {:.2} mm, voxel {:.2} mm, {:.1} % within 5 mm, switched {:?}, evidence {:?}, fitness {:?}",
            s.spacing_mm,
            pr.voxel_mm,
            within * 100.0,
            out.switched_to,
            out.pose_evidence,
            out.passes.iter().map(|r| (r.fitness, r.inlier_rmse_mm)).collect::<Vec<_>>()
        );
        assert!(pr.voxel_mm > 2.0, "{scan}: voxel {} mm", pr.voxel_mm);
        assert!(
            within >= 0.90,
            "{scan}: only {:.1} % of scan points within 5 mm",
            within * 100.0
        );
    }
}

/// Flash is an outlier for the rigid fit. Plain least squares (no kernel,
/// no normal check, a 15 mm gate) is pulled by the fins; the robust fit
/// (Tukey kernel, normal check) is not, for point-to-plane and
/// point-to-point. GICP's covariances already reject fin tops against walls
/// (their planes are perpendicular), so its default (robust) pull is
/// bounded too. "Pull" is measured against the same fit on the scan with the
/// flash points cut out (ground-truth labels), which separates the flash's
/// effect from what the 3 % deformation does to any rigid fit.
#[test]
fn robust_fit_is_not_pulled_by_flash() {
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 41,
        scan_spacing_mm: 0.8,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    let truth = deburr::planner::geometry::math::iso_from_rows(&c.truth.t_robot_from_part).unwrap();
    let pr = prep_case(&c);
    let mut is_flash = vec![false; c.scan.len()];
    for &i in &c.truth.flash_point_indices {
        is_flash[i] = true;
    }
    let clean_idx: Vec<usize> = (0..c.scan.len()).filter(|&i| !is_flash[i]).collect();
    let clean = prep::run(
        &c.scan.select(&clean_idx),
        &c.nominal,
        &PrepParams::default(),
        1,
        &Progress::none(),
    )
    .unwrap();
    let fit = |pr: &PrepOutput, rp: &RigidParams| {
        rigid::run(&pr.scan, &pr.cad, 1.0, rp, 1, &Progress::none())
            .unwrap()
            .t_robot_from_part
    };
    let plain_of = |method: Cost| RigidParams {
        method,
        tukey_mm: 0.0,
        max_normal_angle_deg: 0.0,
        max_correspondence_mm: 15.0,
        ..Default::default()
    };
    for method in [Cost::Plane, Cost::Icp] {
        let robust_p = RigidParams {
            method,
            ..Default::default()
        };
        let plain_p = plain_of(method);
        let (robust, plain) = (fit(&pr, &robust_p), fit(&pr, &plain_p));
        let (ra, rt) = pose_error(&robust, &truth);
        let (pa, pt) = pose_error(&plain, &truth);
        let (rpa, rpt) = pose_error(&robust, &fit(&clean, &robust_p));
        let (ppa, ppt) = pose_error(&plain, &fit(&clean, &plain_p));
        eprintln!("{method}: with flash and 3 % deformation, error vs truth: robust {ra:.4} deg {rt:.4} mm, plain {pa:.4} deg {pt:.4} mm; pull of the flash: robust {rpa:.4} deg {rpt:.4} mm, plain {ppa:.4} deg {ppt:.4} mm");
        assert!(
            rt < pt && ra < pa,
            "{method}: robust {ra} deg {rt} mm vs plain {pa} deg {pt} mm"
        );
        assert!(
            rpt < 0.25 * ppt && rpa < 0.25 * ppa,
            "{method}: the flash pulls the robust fit by {rpa} deg {rpt} mm, the plain one by {ppa} deg {ppt} mm"
        );
    }
    let robust = fit(&pr, &RigidParams::default());
    let (ga, gt) = pose_error(&robust, &truth);
    let (gpa, gpt) = pose_error(&robust, &fit(&clean, &RigidParams::default()));
    eprintln!("gicp (default): error vs truth {ga:.4} deg {gt:.4} mm; pull of the flash {gpa:.4} deg {gpt:.4} mm");
    assert!(gpt < 0.15 && gpa < 0.05, "{gpa} deg {gpt} mm");
    assert!(gt < 0.6 && ga < 0.2, "{ga} deg {gt} mm");
}

/// Share of `points` (moved by `t`) within `d` mm of the mesh surface.
fn within_of_surface(mesh: &deburr::planner::TriMesh, points: &[Point3], t: &Iso3, d: f64) -> f64 {
    use parry3d_f64::query::PointQuery;
    let surface = mesh.to_parry().unwrap();
    let n = points
        .iter()
        .filter(|q| {
            let p = t * **q;
            (surface.project_local_point(&p, false).point - p).norm() < d
        })
        .count();
    n as f64 / points.len() as f64
}

#[test]
fn bad_input_gives_errors_or_unconverged_results_never_nan() {
    let mesh = deburr::planner::synth::shapes::build_mesh(
        &deburr::planner::synth::shapes::shape(PartKind::Flange),
        4.0,
    )
    .unwrap();
    let finite = |t: &Iso3| t.to_homogeneous().iter().all(|v| v.is_finite());
    let pp = PrepParams {
        stitch: false,
        ..Default::default()
    };
    // Too few points.
    let few = deburr::planner::PointCloud::from_points(
        (0..5).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect(),
    );
    let e = prep::run(&few, &mesh, &pp, 1, &Progress::none())
        .unwrap_err()
        .to_string();
    assert!(e.contains("5 points"), "{e}");
    // All collinear: no normals, a clear error.
    let line = deburr::planner::PointCloud::from_points(
        (0..500)
            .map(|i| Point3::new(i as f64 * 0.3, 0.0, 0.0))
            .collect(),
    );
    let e = prep::run(&line, &mesh, &pp, 1, &Progress::none())
        .unwrap_err()
        .to_string();
    assert!(e.contains("collinear"), "{e}");
    let rigid_default = |pr: &PrepOutput| {
        rigid::run(
            &pr.scan,
            &pr.cad,
            1.0,
            &RigidParams::default(),
            1,
            &Progress::none(),
        )
    };
    // All coplanar (a flat patch): registers or not, but finite.
    let mut rng = Rng::new(3);
    let flat = deburr::planner::PointCloud::from_points(
        (0..3000)
            .map(|_| Point3::new(rng.range(0.0, 60.0), rng.range(0.0, 40.0), 16.0))
            .collect(),
    );
    let pr = prep::run(&flat, &mesh, &pp, 1, &Progress::none()).unwrap();
    match rigid_default(&pr) {
        Ok(out) => assert!(finite(&out.t_robot_from_part)),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    // A scan of something else (the bunny) against the flange: an error or a
    // low fitness, and a finite transform.
    let bunny = io::load_cloud(&common::data("scans/stanford_bunny/bun000.ply"), Units::M)
        .unwrap()
        .data;
    let pr = prep::run(&bunny, &mesh, &pp, 1, &Progress::none()).unwrap();
    match rigid_default(&pr) {
        Ok(out) => {
            assert!(finite(&out.t_robot_from_part));
            let r = out.result().unwrap();
            assert!(r.fitness < 0.6, "bunny onto flange: fitness {}", r.fitness);
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

/// Views misplaced by 3 mm / 1.5° and not stitched (the prep stage's
/// refinement off): where the views overlap the surfaces are doubled, and
/// on this cover every global candidate of the whole scan was the part
/// turned over (179.8° off; fitness 0.69). The largest view alone has no
/// stitching error in it, and its own global registration gives the right
/// pose, within what the views' errors allow.
#[test]
fn misplaced_views_do_not_turn_the_part_over() {
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 10,
        stitch_mm: 3.0,
        stitch_deg: 1.5,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    let truth = deburr::planner::geometry::math::iso_from_rows(&c.truth.t_robot_from_part).unwrap();
    let pr = prep::run(
        &c.scan,
        &c.nominal,
        &PrepParams {
            stitch: false,
            ..Default::default()
        },
        10,
        &Progress::none(),
    )
    .unwrap();
    let r = rigid::run(
        &pr.scan,
        &pr.cad,
        1.0,
        &RigidParams::default(),
        10,
        &Progress::none(),
    )
    .unwrap();
    let (a, t) = pose_error(&r.t_robot_from_part, &truth);
    eprintln!(
        "views misplaced by 3 mm: pose error {a:.2} deg {t:.2} mm, fitness {:.3}",
        r.result().map_or(0.0, |x| x.fitness)
    );
    assert!(a < 5.0 && t < 6.0, "{a} deg {t} mm");
}
