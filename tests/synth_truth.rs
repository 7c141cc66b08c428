//! The generator's ground truth, checked independently of how it was made.

use deburr::planner::core::progress::Progress;
use deburr::planner::geometry::math::{kabsch, Plane, Point3, Vec3};
use deburr::planner::model::job::Job;
use deburr::planner::synth::{self, PartKind, SynthCase, SynthParams};
use parry3d_f64::query::PointQuery;

fn case(part: PartKind, seed: u64) -> SynthCase {
    // A coarser scan keeps the test quick; everything else is the default.
    let p = SynthParams {
        part,
        seed,
        scan_spacing_mm: 1.0,
        ..Default::default()
    };
    synth::generate(&p, &Progress::none()).unwrap()
}

fn pt(a: &[f64; 3]) -> Point3 {
    Point3::new(a[0], a[1], a[2])
}

/// The truth's contour has more than `min_points` points, each on the real
/// mesh and in the truth's burr plane; that plane.
fn contour_on_real_part_in_plane(c: &SynthCase, min_points: usize, label: &str) -> Plane {
    let t = &c.truth;
    let real = c.real.to_parry().unwrap();
    let plane = Plane::from_point_normal(
        &pt(&t.burr_plane_point_part),
        &Vec3::from(t.burr_plane_normal_part),
    )
    .unwrap();
    assert!(
        t.contour_part.len() > min_points,
        "{label}: {} contour points",
        t.contour_part.len()
    );
    for q in &t.contour_part {
        let q = pt(q);
        let d = (real.project_local_point(&q, false).point - q).norm();
        assert!(
            d < 1e-6,
            "{label}: contour point {q} is {d} mm off the real mesh"
        );
        assert!(
            plane.signed_distance(&q).abs() < 1e-6,
            "{label}: contour point off the plane"
        );
    }
    plane
}

#[test]
fn output_is_bit_identical_for_a_seed_and_differs_across_seeds() {
    let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    for (d, seed) in dirs.iter().zip([7, 7, 8]) {
        let p = SynthParams {
            part: PartKind::Flange,
            seed,
            scan_spacing_mm: 1.5,
            ..Default::default()
        };
        let c = synth::generate(&p, &Progress::none()).unwrap();
        synth::write_case(&c, d.path(), "flange").unwrap();
    }
    let files = [
        "cad.ply",
        "cad.stl",
        "real.ply",
        "flash.ply",
        "scan.ply",
        "tolerances.toml",
        "ground_truth.json",
        "flange.deburr.toml",
    ];
    for f in files {
        let a = std::fs::read(dirs[0].path().join(f)).unwrap();
        let b = std::fs::read(dirs[1].path().join(f)).unwrap();
        assert!(a == b, "{f} differs between two runs of one seed");
    }
    let a = std::fs::read(dirs[0].path().join("scan.ply")).unwrap();
    let c = std::fs::read(dirs[2].path().join("scan.ply")).unwrap();
    assert!(a != c, "another seed gives another scan");
}

#[test]
fn contour_lies_on_the_real_part_and_in_the_burr_plane() {
    for part in [PartKind::Cover, PartKind::Flange] {
        let c = case(part, 11);
        let t = &c.truth;
        let real = c.real.to_parry().unwrap();
        let plane = contour_on_real_part_in_plane(&c, 500, &format!("{part:?}"));
        // Robot-frame copy is the same contour moved by the true pose.
        let pose = deburr::planner::geometry::math::iso_from_rows(&t.t_robot_from_part).unwrap();
        for (a, b) in t.contour_part.iter().zip(&t.contour_robot) {
            assert!((pose * pt(a) - pt(b)).norm() < 1e-9);
        }
        // Outward normals: in the plane, unit, pointing away from the part.
        let centre = c.real.aabb().unwrap().center();
        let mut outward = 0;
        for (q, n) in t.contour_part.iter().zip(&t.contour_normal_part) {
            let n = Vec3::from(*n);
            assert!((n.norm() - 1.0).abs() < 1e-9 && n.dot(&plane.normal).abs() < 1e-9);
            // Just outside along the normal is outside the real part.
            let probe = pt(q) + n * 0.3;
            if !real.contains_local_point(&probe) {
                outward += 1;
            }
            let _ = centre;
        }
        assert!(
            outward as f64 > 0.99 * t.contour_part.len() as f64,
            "{part:?}: {outward} outward"
        );
    }
}

#[test]
fn flash_widths_follow_the_papers_distribution() {
    for (part, seed) in [
        (PartKind::Cover, 1),
        (PartKind::Cover, 2),
        (PartKind::Flange, 3),
    ] {
        let t = case(part, seed).truth;
        let h = t.burr_height_mm.clone();
        let n = h.len() as f64;
        let tall = h.iter().filter(|&&x| x >= 6.0).count() as f64 / n;
        let low = h.iter().filter(|&&x| x <= 2.4).count() as f64 / n;
        assert!(
            (0.28..=0.40).contains(&tall),
            "{part:?}/{seed}: tall share {tall}"
        );
        assert!(low >= 0.55, "{part:?}/{seed}: low share {low}");
        assert!(
            h.iter().all(|&x| x > 0.0 && x <= 10.4),
            "{part:?}/{seed}: range"
        );
        assert!(h.iter().cloned().fold(0.0, f64::max) > 8.5);
        // Smooth: neighbouring points (0.5 mm apart) differ by well under 1 mm.
        let jump = (0..h.len())
            .map(|i| (h[(i + 1) % h.len()] - h[i]).abs())
            .fold(0.0, f64::max);
        assert!(jump < 0.6, "{part:?}/{seed}: jump {jump}");
        // Fins overlap along a normal only where the outline is concave:
        // never on the cover, at the flange's notch and inner corner.
        let ambiguous = t.burr_height_ambiguous.iter().filter(|a| **a).count();
        if part == PartKind::Cover {
            assert_eq!(ambiguous, 0, "the cover's outline is convex");
        } else {
            assert!(ambiguous > 0 && ambiguous < h.len() / 5, "{ambiguous}");
        }
    }
}

#[test]
fn deformation_is_centred_and_within_the_spec() {
    for part in [PartKind::Cover, PartKind::Flange] {
        for seed in [1, 5] {
            let c = case(part, seed);
            let d = &c.truth.displacement_mm;
            assert_eq!(d.len(), c.nominal.vertices.len());
            for ((n, r), dv) in c.nominal.vertices.iter().zip(&c.real.vertices).zip(d) {
                assert!((n + Vec3::from(*dv) - r).norm() < 1e-9);
            }
            // The area-weighted rigid best fit of real to nominal is the identity.
            let mut w = vec![0.0; c.nominal.vertices.len()];
            for t in &c.nominal.triangles {
                let v: Vec<Point3> = t.iter().map(|&i| c.nominal.vertices[i as usize]).collect();
                let a = (v[1] - v[0]).cross(&(v[2] - v[0])).norm() / 6.0;
                for &i in t {
                    w[i as usize] += a;
                }
            }
            let fit = kabsch(&c.real.vertices, &c.nominal.vertices, Some(&w)).unwrap();
            let moved = c
                .nominal
                .vertices
                .iter()
                .map(|p| (fit * p - p).norm())
                .fold(0.0, f64::max);
            assert!(
                moved < 0.01,
                "{part:?}/{seed}: best fit moves the part by {moved} mm"
            );
            // A real dimensional change happened (up to 3 %), within the spec.
            let e = c.truth.scale_error_pct;
            assert!(e[0].abs() > 1.0 && e[0].abs() <= 3.0, "{e:?}");
            for (v, dv) in c.nominal.vertices.iter().zip(d) {
                let ex = c.spec.admissible(v).excess(&Vec3::from(*dv));
                assert!(
                    ex <= 1e-9,
                    "{part:?}/{seed}: displacement {dv:?} at {v} is {ex} mm outside the spec"
                );
            }
            let biggest = d.iter().map(|v| Vec3::from(*v).norm()).fold(0.0, f64::max);
            assert!(
                biggest > 1.0,
                "{part:?}/{seed}: largest displacement {biggest} mm"
            );
        }
    }
}

#[test]
fn scan_points_are_labelled_by_what_they_hit() {
    let c = case(PartKind::Cover, 4);
    let pose = deburr::planner::geometry::math::iso_from_rows(&c.truth.t_robot_from_part)
        .unwrap()
        .inverse();
    let real = c.real.to_parry().unwrap();
    let flash = c.flash.to_parry().unwrap();
    let mut is_flash = vec![false; c.scan.len()];
    for &i in &c.truth.flash_point_indices {
        is_flash[i] = true;
    }
    let (mut near_ok, mut n) = (0, 0);
    for (i, p) in c.scan.points.iter().enumerate().step_by(7) {
        let q = pose * p;
        let target = if is_flash[i] { &flash } else { &real };
        let d = (target.project_local_point(&q, false).point - q).norm();
        n += 1;
        // Noise 0.05 mm and stitching 0.1 mm / 0.05 deg.
        if d < 0.45 {
            near_ok += 1;
        }
    }
    assert!(
        near_ok as f64 > 0.995 * n as f64,
        "{near_ok} of {n} near their labelled surface"
    );
    let views = c.scan.views.as_ref().unwrap();
    for v in 0..5 {
        assert!(views.iter().filter(|&&x| x == v).count() > 1000, "view {v}");
    }
    assert!(c.truth.flash_point_indices.len() > 1000);
}

#[test]
fn job_file_runs_and_its_picks_give_the_true_plane() {
    let dir = tempfile::tempdir().unwrap();
    let c = case(PartKind::Flange, 2);
    synth::write_case(&c, dir.path(), "flange").unwrap();
    let job = Job::load(&dir.path().join("flange.deburr.toml")).unwrap();
    let (plane, rms) = job.burr_plane().unwrap();
    let truth_n = Vec3::from(c.truth.burr_plane_normal_robot);
    let ang = plane
        .normal
        .dot(&truth_n)
        .abs()
        .min(1.0)
        .acos()
        .to_degrees();
    assert!(ang < 0.5, "plane from clicks is {ang} deg off");
    assert!(rms < 0.5);
    let inputs = deburr::planner::stages::inputs::run_inputs(&job, &Progress::none()).unwrap();
    assert_eq!(inputs.scan.len(), c.scan.len());
    assert_eq!(inputs.cad.triangles.len(), c.nominal.triangles.len());
}

/// Normals face the sensor that saw each point (the generator records each
/// view's camera), where "outward from the centre" gets concave regions and
/// inner walls wrong; both checked against the true surface normal.
#[test]
fn scan_normals_face_their_sensors() {
    use deburr::planner::algorithms::prepared::prepare;
    use deburr::planner::geometry::normals::Orientation;
    use parry3d_f64::shape::Shape;
    let c = case(PartKind::Cover, 4);
    assert_eq!(c.scan.viewpoints.len(), 5);
    let pose = deburr::planner::geometry::math::iso_from_rows(&c.truth.t_robot_from_part)
        .unwrap()
        .inverse();
    let real = c.real.to_parry().unwrap();
    let centre = c.scan.aabb().unwrap().center();
    let agree = |cloud: &deburr::planner::geometry::cloud::PointCloud| {
        let prep = prepare(cloud, 1.0, 0, 2.0, 20, Orientation::AwayFrom(centre)).unwrap();
        let (mut ok, mut n) = (0usize, 0usize);
        for (p, nrm) in prep.cloud.points.iter().zip(&prep.frames.normals) {
            let q = pose * p;
            let (proj, feat) = real.project_local_point_and_get_feature(&q);
            if (proj.point - q).norm() > 0.3 {
                continue; // flash
            }
            let Some(tn) = real.feature_normal_at_point(feat, &proj.point) else {
                continue;
            };
            let d = (pose.rotation * nrm).dot(&tn);
            // Only clear-cut cases: edges and fillets have no single normal.
            if d.abs() > 0.7 {
                n += 1;
                ok += usize::from(d > 0.0);
            }
        }
        ok as f64 / n as f64
    };
    let with_sensors = agree(&c.scan);
    let mut blind = c.scan.clone();
    blind.viewpoints.clear();
    let without = agree(&blind);
    eprintln!("normals agreeing with the true outward normal: toward sensors {with_sensors:.5}, away from centre {without:.5}");
    assert!(with_sensors > 0.999, "{with_sensors}");
    assert!(with_sensors > without, "{with_sensors} vs {without}");
}

/// A real CAD file (T-LESS object 5, 85 x 48 x 53 mm, cut at z = 0, its
/// mid-height) generates a case as a family does: long triangles split,
/// the truth contour on the real part and in the burr plane, flash seen;
/// `merged` writes the scan without views.
#[test]
fn a_real_cad_file_generates_a_case_with_its_truth() {
    let cad = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/cad/tless_obj_05_cad.stl");
    let p = SynthParams {
        seed: 2,
        scan_spacing_mm: 1.0,
        cad: Some(synth::CadPart {
            path: cad.clone(),
            units: deburr::planner::io::Units::Mm,
            plane_point_mm: [0.0, 0.0, 0.0],
            plane_normal: [0.0, 0.0, 1.0],
            tolerances: None,
        }),
        merged: true,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    // Split to at most max(1.5 mm, diagonal / 40) (it fits the budget).
    let diag = c.nominal.aabb().unwrap().diagonal();
    let limit = 1.5f64.max(diag / 40.0) + 1e-9;
    for t in &c.nominal.triangles {
        for k in 0..3 {
            let d = c.nominal.vertices[t[k] as usize] - c.nominal.vertices[t[(k + 1) % 3] as usize];
            assert!(d.norm() <= limit, "edge {} mm", d.norm());
        }
    }
    assert_eq!(c.real.vertices.len(), c.nominal.vertices.len());
    let t = &c.truth;
    let plane = contour_on_real_part_in_plane(&c, 300, "T-LESS 5");
    assert!(
        plane.normal.z > 0.99,
        "the plane keeps the given normal's side"
    );
    assert!(!t.flash_point_indices.is_empty());
    assert!(c.scan.views.is_none() && c.scan.viewpoints.is_empty());
    assert_eq!(c.truth.params.cad.as_ref().unwrap().path, cad);
    // A plane that misses the part is an error that says so.
    let mut q = p.clone();
    if let Some(cp) = q.cad.as_mut() {
        cp.plane_point_mm = [0.0, 0.0, 500.0];
    }
    let e = synth::generate(&q, &Progress::none())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("parting plane"), "{e}");
}
