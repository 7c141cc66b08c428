//! The trefoil: a disc with three bosses 120° apart, one wider than its
//! twins, scanned turned 120° (a pose the scan leaves ambiguous); for the
//! pose tests of the planner and the app.
use deburr::planner::core::progress::Progress;
use deburr::planner::geometry::math::Vec3;
use deburr::planner::io;
use deburr::planner::model::job::Job;
use deburr::planner::synth::{self, PartKind, SynthParams};
use std::path::Path;

/// The trefoil's job in `dir` (local registration only) and its true turn.
pub fn trefoil_job(wider_mm: f64, dir: &Path) -> (Job, deburr::planner::geometry::math::Iso3) {
    use deburr::planner::geometry::cloud::PointCloud;
    use deburr::planner::geometry::math::Iso3;
    use deburr::planner::synth::shapes::{build_mesh, PartShape};
    let p = SynthParams {
        part: PartKind::Flange,
        seed: 3,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    synth::write_case(&c, dir, "case").unwrap();
    let job = Job::load(&dir.join("case.deburr.toml")).unwrap();
    let n = 180;
    let outline: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            [45.0 * a.cos(), 45.0 * a.sin()]
        })
        .collect();
    let bosses: Vec<([f64; 2], f64)> = [(90.0f64, 7.0 + wider_mm), (210.0, 7.0), (330.0, 7.0)]
        .iter()
        .map(|(deg, r)| {
            let a = deg.to_radians();
            ([25.0 * a.cos(), 25.0 * a.sin()], *r)
        })
        .collect();
    let shape = PartShape {
        mirrored: false,
        hole: None,
        draft_deg: 0.0,
        outline,
        center: [0.0, 0.0],
        parting_z: 6.0,
        top: Box::new(move |x, y, _d| {
            let boss: f64 = bosses
                .iter()
                .map(|(c, r)| {
                    let d = ((x - c[0]).powi(2) + (y - c[1]).powi(2)).sqrt();
                    let t = ((d - r) / 1.5).clamp(0.0, 1.0);
                    6.0 * (1.0 - t * t * (3.0 - 2.0 * t))
                })
                .sum();
            14.0 + boss
        }),
    };
    let cad = build_mesh(&shape, 2.0).unwrap();
    let cad_path = dir.join("trefoil.stl");
    io::write_mesh_stl(&cad_path, &cad).unwrap();
    // The scanner and robot frames are one (the synth job's identity).
    let turn = Iso3::rotation(Vec3::z() * 120f64.to_radians());
    let scan = PointCloud::from_points(
        cad.sample_spacing(0.8, 7)
            .unwrap()
            .points
            .iter()
            .map(|p| turn * p)
            .collect(),
    );
    let scan_path = dir.join("trefoil_scan.ply");
    io::write_cloud_ply(&scan_path, &scan).unwrap();
    let mut j = job.clone();
    j.cad.path = cad_path;
    j.scans.truncate(1);
    j.scans[0].path = scan_path;
    j.scans[0].viewpoint_mm = None;
    j.tolerances = synth::part_spec(&cad).unwrap();
    j.burr_plane_points = (0..5)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 5.0;
            [45.0 * a.cos(), 45.0 * a.sin(), 6.0]
        })
        .collect();
    j.params.rigid.global = false;
    (j, turn)
}
