//! Unit tests of `nicp` (NICP, TC-NICP and the field).

use super::*;
use crate::planner::core::rng::Rng;
use crate::planner::geometry::mesh::TriMesh;
use nalgebra::Matrix3;

/// A box surface sampled densely, as a "scan" of a stretched box.
fn box_points(half: Vec3, spacing: f64) -> (Vec<Point3>, Vec<Vec3>) {
    let c = scaled_cube(half).sample_spacing(spacing, 3).unwrap();
    (c.points, c.normals.unwrap())
}

fn scaled_cube(half: Vec3) -> TriMesh {
    let mut mesh = crate::planner::geometry::mesh::tests::cube(1.0);
    for v in &mut mesh.vertices {
        v.coords -= Vec3::repeat(0.5);
        v.x *= 2.0 * half.x;
        v.y *= 2.0 * half.y;
        v.z *= 2.0 * half.z;
    }
    mesh
}

#[test]
fn field_reproduces_nodes_and_linear_gradients() {
    let mut r = Rng::new(2);
    let a = Matrix3::new(0.01, 0.002, 0.0, -0.003, 0.02, 0.001, 0.0, 0.004, -0.01);
    let b = Vec3::new(0.3, -0.2, 0.1);
    let nodes: Vec<Point3> = (0..2000)
        .map(|_| {
            Point3::new(
                r.range(-50.0, 50.0),
                r.range(-50.0, 50.0),
                r.range(-20.0, 20.0),
            )
        })
        .collect();
    let disp: Vec<Vec3> = nodes.iter().map(|p| a * p.coords + b).collect();
    let f = Field::new(&nodes, &disp, 8).unwrap();
    assert!((f.at(&nodes[17]) - disp[17]).norm() < 1e-12);
    let x = Point3::new(3.0, -4.0, 2.0);
    let (v, j) = f.with_gradient(&x);
    assert!((v - (a * x.coords + b)).norm() < 0.05, "{v}");
    assert!((j - a).norm() < 1e-9, "{j}");
    // Normals: a pure stretch along x tilts a slanted normal toward -x.
    let s = Matrix3::from_diagonal(&Vec3::new(0.1, 0.0, 0.0));
    let disp: Vec<Vec3> = nodes.iter().map(|p| s * p.coords).collect();
    let f = Field::new(&nodes, &disp, 8).unwrap();
    let n = Vec3::new(1.0, 0.0, 1.0).normalize();
    let m = f.normal(&x, &n);
    let want = Vec3::new(1.0 / 1.1, 0.0, 1.0).normalize();
    assert!((m - want).norm() < 1e-9, "{m} vs {want}");
}

#[test]
fn nicp_recovers_a_stretch_and_tc_bounds_it() {
    // Template: a 100 x 60 x 40 box; scan: the box 2 % longer in x.
    let half = Vec3::new(50.0, 30.0, 20.0);
    let nominal = scaled_cube(half);
    let t = Template::from_mesh(&nominal, 4.0, 8, 1).unwrap();
    let stretched = Vec3::new(51.0, 30.0, 20.0);
    let (pts, nrm) = box_points(stretched, 1.0);
    let tree = KdTree::new(&pts);
    let target = Target {
        points: &pts,
        normals: &nrm,
        tree: &tree,
        uncertainty_mm: 0.0,
    };
    let p = DeformParams::default();
    let free = register(&t, &target, &p, None, None, &Progress::none()).unwrap();
    let truth = |x: &Point3| Vec3::new(x.x * 0.02, 0.0, 0.0);
    // Along the stretch the end faces must move by ±1 mm.
    let err: Vec<f64> = t
        .nodes
        .iter()
        .zip(&free.displacement)
        .map(|(x, v)| (v.x - truth(x).x).abs())
        .collect();
    let rms = (err.iter().map(|e| e * e).sum::<f64>() / err.len() as f64).sqrt();
    // Measured 0.075 mm: the membrane term resists the stretch a little.
    assert!(rms < 0.1, "NICP x-displacement RMS error {rms} mm");
    assert_eq!(free.report.projected_nodes, 0);
    // TC-NICP with a 0.4 mm uniform tau: every node within 0.4 mm of
    // the best-fit rigid motion (nearly the identity: the stretch is
    // symmetric), and the end nodes, whose data lies 0.6 mm beyond what
    // the tolerances allow, held at their bound: flagged, and not
    // pulled past it.
    let spec = ToleranceSpec::uniform(0.4);
    let tc = register(&t, &target, &p, Some(&spec), None, &Progress::none()).unwrap();
    assert!(tc.datum.translation.vector.norm() < 0.05 && tc.datum.rotation.angle() < 1e-3);
    assert!(t
        .nodes
        .iter()
        .zip(&tc.displacement)
        .all(|(x, v)| { (tc.datum.inverse_transform_point(&(x + v)) - x).norm() <= 0.4 + 1e-9 }));
    assert!(tc.report.projected_nodes > 0);
    let end = t
        .nodes
        .iter()
        .position(|x| (x.x - 50.0).abs() < 1e-6 && x.y.abs() < 20.0 && x.z.abs() < 10.0)
        .unwrap();
    assert!(tc.at_bound[end], "an end node is at its bound");
    assert!(
        tc.displacement[end].x <= 0.4 + 1e-9,
        "{}",
        tc.displacement[end]
    );
}

/// A face the scan does not show, and another surface 3 mm beyond it
/// that it does (an outer wall seen where a recessed one is hidden):
/// the part is the nominal box, so every node's true displacement is
/// zero. Plain NICP matches the face's nodes to the other surface and
/// drags them, and the walls round them, out; TC-NICP takes no match
/// that no part within its tolerances could give, flags those nodes as
/// held at their bound and leaves the box where it is.
#[test]
fn tc_nicp_takes_no_match_beyond_what_the_tolerances_allow() {
    let half = Vec3::new(50.0, 30.0, 20.0);
    let t = Template::from_mesh(&scaled_cube(half), 4.0, 8, 1).unwrap();
    let (mut pts, mut nrm) = box_points(half, 1.0);
    // The face x = +50 hidden; a surface at x = +53 over its middle.
    (pts, nrm) = pts
        .into_iter()
        .zip(nrm)
        .filter(|(p, _)| p.x < 50.0 - 1e-6)
        .unzip();
    for j in -20..=20 {
        for k in -12..=12 {
            pts.push(Point3::new(53.0, j as f64, k as f64));
            nrm.push(Vec3::x());
        }
    }
    let tree = KdTree::new(&pts);
    let target = Target {
        points: &pts,
        normals: &nrm,
        tree: &tree,
        uncertainty_mm: 0.1,
    };
    let p = DeformParams::default();
    // The shape's error: each node's displacement across its face (a
    // slide along a flat face changes no surface).
    let worst = |d: &Deformation| {
        (d.displacement.iter().zip(&t.normals))
            .map(|(v, n)| v.dot(n).abs())
            .fold(0.0, f64::max)
    };
    let free = register(&t, &target, &p, None, None, &Progress::none()).unwrap();
    assert!(worst(&free) > 2.0, "NICP: {}", worst(&free));
    let spec = ToleranceSpec::uniform(0.5);
    let tc = register(&t, &target, &p, Some(&spec), None, &Progress::none()).unwrap();
    // Measured 0.15 mm (NICP 2.95 mm); taking the matches and
    // clipping the nodes at their bound instead, as before the rule,
    // moved the box 1.84 mm.
    assert!(worst(&tc) < 0.2, "TC-NICP moved a node {} mm", worst(&tc));
    let face = t
        .nodes
        .iter()
        .position(|x| (x.x - 50.0).abs() < 1e-6 && x.y.abs() < 10.0 && x.z.abs() < 8.0)
        .unwrap();
    assert!(
        tc.at_bound[face],
        "the hidden face's node is held at its bound"
    );
    // Within the set (and its uncertainty) a match is taken.
    let adm = spec.admissible(&t.nodes[face]);
    let x = t.nodes[face];
    let id = crate::planner::geometry::math::Iso3::identity();
    let along = |d: Vec3| admissible_match(&adm, &id, &x, (&(x + d), &Vec3::x()), 0.1);
    assert!(along(Vec3::new(0.55, 0.0, 0.0)) && along(Vec3::new(-0.55, 0.0, 0.0)));
    assert!(!along(Vec3::new(0.7, 0.0, 0.0)) && !along(Vec3::new(-0.7, 0.0, 0.0)));
    // Only the normal's part counts: a point off to the side is the
    // scan's sampling, not a displacement.
    assert!(along(Vec3::new(0.3, 1.2, 0.0)));
}
