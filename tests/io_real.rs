//! Every reader on the real third-party files in ../shared/data, against the
//! counts and sizes SOURCES.md states, and every writer round-tripped.

mod common;
use common::data;
use deburr::planner::io::{self, Units};
use deburr::planner::{PointCloud, TriMesh};

fn extent(c: &PointCloud) -> [f64; 3] {
    let e = c.aabb().unwrap().extent();
    [e.x, e.y, e.z]
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn stl_binary_and_ascii_real_parts() {
    // (file, welded V, F, bbox in file units, units the guess should give)
    let cases = [
        (
            "cad/trimesh_featuretype.STL",
            1722,
            3476,
            [5.0, 2.5, 1.375],
            Units::In,
        ),
        (
            "cad/trimesh_idler_riser.STL",
            782,
            1572,
            [2.656, 2.953, 0.625],
            Units::In,
        ),
        (
            "cad/trimesh_octagonal_pocket.stl",
            1631,
            3262,
            [0.2286, 0.1647, 0.0159],
            Units::M,
        ),
        (
            "cad/trimesh_ADIS16480.STL",
            3672,
            7436,
            [0.044, 0.014, 0.047],
            Units::M,
        ),
        (
            "cad/vtk_42400-IDGH.stl",
            5500,
            11036,
            [12.06, 11.45, 5.888],
            Units::In,
        ),
        (
            "cad/tless_obj_05_cad.stl",
            12806,
            25614,
            [85.5, 48.15, 53.1],
            Units::Mm,
        ),
    ];
    for (f, v, t, bb, guess) in cases {
        let m = io::load_mesh(&data(f), Units::Mm).unwrap();
        assert_eq!(m.data.vertices.len(), v, "{f} vertices");
        assert_eq!(m.data.triangles.len(), t, "{f} faces");
        let e = m.data.aabb().unwrap().extent();
        assert!(
            close([e.x, e.y, e.z], bb, 0.01 * bb[0].max(bb[1])),
            "{f} bbox {e:?}"
        );
        let auto = io::load_mesh(&data(f), Units::Auto).unwrap();
        assert_eq!(auto.units, guess, "{f}: {}", auto.units_note);
    }
}

#[test]
fn obj_fandisk() {
    let m = io::load_mesh(&data("cad/trimesh_fandisk.obj"), Units::Mm).unwrap();
    assert_eq!(m.data.vertices.len(), 2877);
    assert_eq!(m.data.triangles.len(), 5750);
    let e = m.data.aabb().unwrap().extent();
    assert!(close([e.x, e.y, e.z], [1.691, 0.864, 1.557], 0.01));
}

#[test]
fn ply_binary_cad_and_ascii_scans() {
    let s1 = io::load_mesh(&data("cad_scan_pairs/weld_shape1/shape1_cad.ply"), Units::M).unwrap();
    assert_eq!(s1.data.vertices.len(), 2909);
    assert_eq!(s1.data.triangles.len(), 5816);
    let e = s1.data.aabb().unwrap().extent();
    assert!(close([e.x, e.y, e.z], [155.6, 142.9, 85.9], 0.5), "{e:?}");
    let s2 = io::load_mesh(
        &data("cad_scan_pairs/weld_shape2/shape2_cad.ply"),
        Units::Auto,
    )
    .unwrap();
    assert_eq!(s2.data.triangles.len(), 15892);
    assert_eq!(s2.units, Units::M);
    // Binary PLY mesh (VTK), and the ascii bunny scan with its range_grid element skipped.
    let blade = io::load_mesh(&data("scans/vtk_turbineblade.ply"), Units::Mm).unwrap();
    assert_eq!(blade.data.vertices.len(), 99519);
    assert_eq!(blade.data.triangles.len(), 199034);
    let bun = io::load_cloud(&data("scans/stanford_bunny/bun000.ply"), Units::Auto).unwrap();
    assert_eq!(bun.data.len(), 40256);
    assert_eq!(bun.units, Units::M);
    assert!(
        close(extent(&bun.data), [155.8, 152.2, 117.4], 0.5),
        "{:?}",
        extent(&bun.data)
    );
    assert!(bun.notes.iter().any(|n| n.contains("range_grid")));
    let zip = io::load_mesh(&data("scans/stanford_bunny/bun_zipper.ply"), Units::M).unwrap();
    assert_eq!(zip.data.vertices.len(), 35947);
    assert_eq!(zip.data.triangles.len(), 69451);
    // A mesh file read as a scan gives its vertices, with normals from the faces.
    let as_cloud = io::load_cloud(&data("scans/stanford_bunny/bun_zipper.ply"), Units::M).unwrap();
    assert_eq!(as_cloud.data.len(), 35947);
    assert!(as_cloud.data.normals.is_some());
}

#[test]
fn pcd_ascii_real_scans() {
    let b0 = io::load_cloud(&data("scans/pcl/bun0.pcd"), Units::Auto).unwrap();
    assert_eq!(b0.data.len(), 397);
    assert!(b0.data.normals.is_some());
    assert!(close(extent(&b0.data), [153.5, 147.1, 112.8], 0.5));
    let b4 = io::load_cloud(&data("scans/pcl/bun4.pcd"), Units::M).unwrap();
    assert_eq!(b4.data.len(), 361);
    for (f, n, bb) in [
        (
            "cad_scan_pairs/weld_shape1/shape1_0deg_filtered_scan.pcd",
            3266,
            [164.2, 154.7, 85.4],
        ),
        (
            "cad_scan_pairs/weld_shape1/shape1_90deg_filtered_scan.pcd",
            3001,
            [148.8, 133.3, 83.0],
        ),
        (
            "cad_scan_pairs/weld_shape2/shape2_45deg_filtered_scan.pcd",
            5212,
            [511.4, 322.3, 53.1],
        ),
        (
            "cad_scan_pairs/weld_shape2/shape2_60deg_filtered_scan.pcd",
            4761,
            [267.3, 338.0, 51.7],
        ),
    ] {
        let c = io::load_cloud(&data(f), Units::M).unwrap();
        assert_eq!(c.data.len(), n, "{f}");
        assert!(close(extent(&c.data), bb, 0.5), "{f} {:?}", extent(&c.data));
    }
}

fn round_trip_cloud(c: &PointCloud, name: &str, tol: f64) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    match name.rsplit('.').next() {
        Some("ply") => io::write_cloud_ply(&p, c).unwrap(),
        Some("csv") => io::write_cloud_csv(&p, c).unwrap(),
        Some("e57") => io::write_cloud_e57(&p, c).unwrap(),
        _ => unreachable!(),
    }
    let back = io::load_cloud(&p, Units::Mm).unwrap().data;
    assert_eq!(back.len(), c.len(), "{name}");
    for (a, b) in c.points.iter().zip(&back.points) {
        assert!((a - b).norm() <= tol, "{name}: {a} vs {b}");
    }
    assert_eq!(
        back.normals.is_some(),
        c.normals.is_some() && !name.ends_with(".e57"),
        "{name}"
    );
    assert_eq!(
        back.views,
        c.views.clone().filter(|_| name.ends_with(".ply")),
        "{name}"
    );
}

#[test]
fn writers_round_trip() {
    let bun = io::load_cloud(&data("scans/pcl/bun0.pcd"), Units::M)
        .unwrap()
        .data;
    round_trip_cloud(&bun, "b.ply", 1e-4);
    round_trip_cloud(&bun, "b.csv", 1e-9);
    round_trip_cloud(&bun, "b.e57", 1e-9);
    let mut with_views = bun.clone();
    with_views.views = Some((0..bun.len() as u32).map(|i| i % 3).collect());
    with_views.colors = Some(vec![[10, 20, 30]; bun.len()]);
    with_views.viewpoints = vec![
        (
            0,
            deburr::planner::geometry::math::Point3::new(1.5, -2.25, 400.0),
        ),
        (
            2,
            deburr::planner::geometry::math::Point3::new(-300.0, 0.125, 250.5),
        ),
    ];
    round_trip_cloud(&with_views, "v.ply", 1e-4);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.ply");
    io::write_cloud_ply(&p, &with_views).unwrap();
    let back = io::load_cloud(&p, Units::Mm).unwrap().data;
    assert_eq!(back.viewpoints, with_views.viewpoints);

    let m: TriMesh = io::load_mesh(&data("cad/tless_obj_05_cad.stl"), Units::Mm)
        .unwrap()
        .data;
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("m.ply");
    io::write_mesh_ply(&ply, &m).unwrap();
    let back = io::load_mesh(&ply, Units::Mm).unwrap().data;
    assert_eq!(back, m, "PLY mesh round trip is exact (double vertices)");
    let stl = dir.path().join("m.stl");
    io::write_mesh_stl(&stl, &m).unwrap();
    let back = io::load_mesh(&stl, Units::Mm).unwrap().data;
    assert_eq!(back.triangles.len(), m.triangles.len());
    assert_eq!(back.vertices.len(), m.vertices.len());
    assert!((back.area() - m.area()).abs() < 1e-3 * m.area());
}

#[test]
fn info_on_every_shared_file() {
    let mut n = 0;
    for entry in walk(&common::shared_data()) {
        let ext = entry
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        if !["ply", "stl", "obj", "pcd"].contains(&ext.as_str()) {
            continue;
        }
        let i = io::info(&entry, Units::Auto).unwrap_or_else(|e| panic!("{e}"));
        let l = i.extent_mm.iter().cloned().fold(0.0, f64::max);
        assert!(i.points > 0, "{}", entry.display());
        assert!(
            (10.0..2000.0).contains(&l),
            "{}: largest extent {l} mm ({})",
            entry.display(),
            i.units_note
        );
        n += 1;
    }
    assert!(n >= 19, "found only {n} data files");
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn sensor_viewpoints_from_pcd_and_ply_headers() {
    let dir = tempfile::tempdir().unwrap();
    let pcd = |vp: &str| {
        format!("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT {vp}\nPOINTS 3\nDATA ascii\n0 0 0\n1 0 0\n0 1 0\n")
    };
    let p = dir.path().join("a.pcd");
    std::fs::write(&p, pcd("0.5 -1 2 1 0 0 0")).unwrap();
    let c = io::load_cloud(&p, Units::M).unwrap().data;
    // Metres: the viewpoint is scaled with the points.
    assert_eq!(c.viewpoints.len(), 1);
    assert!(
        (c.viewpoints[0].1 - deburr::planner::geometry::math::Point3::new(500.0, -1000.0, 2000.0))
            .norm()
            < 1e-9
    );
    assert_eq!(c.point_viewpoints().unwrap().len(), 3);
    // PCL's default says nothing about the sensor.
    std::fs::write(&p, pcd("0 0 0 1 0 0 0")).unwrap();
    assert!(io::load_cloud(&p, Units::M)
        .unwrap()
        .data
        .viewpoints
        .is_empty());
    std::fs::write(&p, pcd("0 0 nan 1 0 0 0")).unwrap();
    let e = io::load_cloud(&p, Units::M).unwrap_err().to_string();
    assert!(e.contains("a.pcd") && e.contains("VIEWPOINT"), "{e}");
    let ply = dir.path().join("b.ply");
    std::fs::write(&ply, "ply\nformat ascii 1.0\ncomment viewpoint 0 1 2\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n").unwrap();
    let e = io::load_cloud(&ply, Units::Mm).unwrap_err().to_string();
    assert!(e.contains("b.ply") && e.contains("viewpoint"), "{e}");
}
