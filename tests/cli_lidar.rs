//! The command line on the real lidar scans in ../shared: registered at
//! defaults, and planned where the scan is too coarse to show the tool clear.

use std::process::Command;

fn deburr() -> Command {
    Command::new(env!("CARGO_BIN_EXE_deburr"))
}

/// Issue 22: the four real lidar scans (sparse, about 3 mm between points,
/// 1.1-1.2 mm scatter) registered onto their CAD by `deburr register
/// --global` at its defaults: the voxel follows the scan's measured
/// spacing, the RANSAC hypotheses and the principal-axes alignments are
/// each refined coarse to fine, and at least 90 % of each scan lands within
/// 5 mm of the CAD (measured here: 98.4-99.4 %).
#[test]
fn register_real_lidar_scans_at_defaults() {
    let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/cad_scan_pairs");
    let dir = tempfile::tempdir().unwrap();
    for (cad, scan) in [
        (
            "weld_shape1/shape1_cad.ply",
            "weld_shape1/shape1_0deg_filtered_scan.pcd",
        ),
        (
            "weld_shape1/shape1_cad.ply",
            "weld_shape1/shape1_90deg_filtered_scan.pcd",
        ),
        (
            "weld_shape2/shape2_cad.ply",
            "weld_shape2/shape2_45deg_filtered_scan.pcd",
        ),
        (
            "weld_shape2/shape2_cad.ply",
            "weld_shape2/shape2_60deg_filtered_scan.pcd",
        ),
    ] {
        let json = dir.path().join("reg.json");
        let out = deburr()
            .args(["register", "--units", "m", "--global", "--source"])
            .arg(d.join(scan))
            .arg("--target")
            .arg(d.join(cad))
            .arg("--json")
            .arg(&json)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{scan}: {stderr}");
        assert!(stderr.contains("point spacing"), "{scan}: {stderr}");
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        let within = v["share_within_5mm"].as_f64().unwrap();
        let voxel = v["voxel_mm"].as_f64().unwrap();
        eprintln!(
            "{scan}: voxel {voxel:.2} mm, {:.1} % within 5 mm",
            within * 100.0
        );
        assert!((2.0..4.0).contains(&voxel), "{scan}: voxel {voxel} mm");
        assert!(within >= 0.9, "{scan}: {:.1} % within 5 mm", within * 100.0);
    }
}

/// Issue 38, item 5: the real lidar scan of weld shape 1 (one view, 1.18 mm
/// scatter) with picks around the pipe's foot. Its uncertainty (twice the
/// scatter) is more than the 0.5 mm the tool's depth into the scan and the
/// file's side against the scanned wall must be shown within, so no plan on
/// it can be shown to conform: the refusal says so, true of that scan, and
/// names the scatter a scan would need. Every other refusal names its own
/// cause too.
#[test]
fn a_lidar_scan_too_coarse_to_show_the_tool_clear_is_refused_for_that() {
    let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/cad_scan_pairs/weld_shape1");
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("lidar.deburr.toml");
    std::fs::write(
        &job,
        format!(
            r#"seed = 1
method = "tcnicp"
burr_plane_points = [[17.953, 78.068, 24.9], [12.858, 60.301, 24.9], [15.431, 41.997, 24.9], [25.225, 26.322, 24.9], [40.549, 15.987, 24.9]]

[cad]
path = "{}"
units = "m"

[[scans]]
path = "{}"
units = "m"

[tolerances]
profile_mm = 0.5
"#,
            d.join("shape1_cad.ply").display(),
            d.join("shape1_0deg_filtered_scan.pcd").display()
        ),
    )
    .unwrap();
    let out_dir = dir.path().join("run");
    // Plans the job: refused (exit 3, no program), its report.
    let plan = || -> serde_json::Value {
        let out = deburr()
            .arg("plan")
            .arg(&job)
            .arg("--out")
            .arg(&out_dir)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{stderr}");
        assert!(!out_dir.join("program.mod").exists());
        serde_json::from_slice(&std::fs::read(out_dir.join("report.json")).unwrap()).unwrap()
    };
    let check = |report: &serde_json::Value, id: &str| -> serde_json::Value {
        report["gate"]["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["id"] == id)
            .unwrap()
            .clone()
    };
    let report = plan();
    let into_scan = check(&report, "tool.into_scan");
    assert_eq!(into_scan["verdict"], "fail");
    let detail = into_scan["detail"].as_str().unwrap();
    assert!(
        detail.contains("this scan cannot show it") && detail.contains("scatter is under 0.25 mm"),
        "{detail}"
    );
    // The inlier RMSE reads the scatter in quadrature with its 1.5 mm (the
    // right pose read 1.54 mm against a flat 1.5 mm).
    let rmse = check(&report, "localisation.rmse");
    assert_ne!(rmse["verdict"], "fail", "{rmse}");
    assert!(rmse["limit"].as_f64().unwrap() > 1.8, "{rmse}");
    // The PCD's default VIEWPOINT says nothing, so the coverage took the
    // robot's +Z as the view and says so; given the sensor (the scan's
    // origin), the faces it sees and the part does not hide are covered.
    let coverage = check(&report, "localisation.coverage");
    assert!(
        coverage["detail"]
            .as_str()
            .unwrap()
            .contains("no sensor position is known"),
        "{coverage}"
    );
    let text = std::fs::read_to_string(&job).unwrap().replace(
        "shape1_0deg_filtered_scan.pcd\"\nunits = \"m\"\n",
        "shape1_0deg_filtered_scan.pcd\"\nunits = \"m\"\nviewpoint_mm = [0.0, 0.0, 0.0]\n",
    );
    assert!(text.contains("viewpoint_mm"));
    std::fs::write(&job, text).unwrap();
    let report = plan();
    let coverage = check(&report, "localisation.coverage");
    assert_ne!(coverage["verdict"], "fail", "{coverage}");
    // Each other refusal names a cause true of this job. The picks lie
    // 3.4 mm above the pipe's foot in the located part and 0.9° off its base
    // plate's face: where the plate comes within 3 mm of the plane, the
    // file's end (the 6 mm contact band centred on the plane) would cut the
    // plate. The path stage finds that face under the plane and raises the
    // band over it, and says so.
    let detail = |report: &serde_json::Value, id: &str| -> String {
        check(report, id)["detail"].as_str().unwrap().to_string()
    };
    let warnings: Vec<String> = report["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str().map(str::to_string))
        .collect();
    let rose = warnings
        .iter()
        .find_map(|w| w.strip_prefix("the file's contact band rose "))
        .unwrap_or_else(|| panic!("no rise over the plate: {warnings:?}"));
    let lift: f64 = rose.split(' ').next().unwrap().parse().unwrap();
    assert!((1.0..3.0).contains(&lift), "{rose}");
    // What the tool cannot reach then is the notch where the pipe touches
    // the bracket's walls (0.05 mm apart in the CAD).
    let into_cad = detail(&report, "tool.into_cad");
    assert!(
        into_cad.contains("a notch tighter than the file"),
        "{into_cad}"
    );
    // The deformation's bound (the 0.5 mm profile) is less than the scan's
    // uncertainty: it cannot show the part within its tolerances.
    let at_bound = detail(&report, "deformation.at_bound");
    assert!(
        at_bound.contains("this scan cannot show whether the part is within its tolerances"),
        "{at_bound}"
    );
    // The arm at the scan's origin (the job has no cell): every target
    // within the wrist singularity's margin, counted.
    let robot = detail(&report, "robot.configuration");
    assert!(
        robot.contains("within the wrist singularity's margin"),
        "{robot}"
    );
    // The pipe's wall at the plane, behind the bracket's walls from this
    // view, is not in the scan: the nearest points beside some contact
    // points lie on other surfaces.
    let wall = detail(&report, "path.on_scanned_wall");
    assert!(wall.contains("lies on another surface"), "{wall}");
    // Each has its way forward: a view of the pipe's foot (a place from
    // which the CAD hides none of some of those walls), a finer scan, and
    // the arm's base placed where one configuration takes the program.
    let remedies = report["remedies"].as_array().unwrap();
    let words = |id: &str| -> Vec<String> {
        (remedies.iter())
            .filter(|r| r["check"] == id)
            .map(|r| r["words"].as_str().unwrap().to_string())
            .collect()
    };
    assert!(
        words("path.on_scanned_wall")
            .iter()
            .any(|w| w.starts_with("add a view from")),
        "{remedies:?}"
    );
    assert!(
        words("tool.into_scan")
            .iter()
            .any(|w| w.contains("scatter under 0.25 mm")),
        "{remedies:?}"
    );
    let base = remedies
        .iter()
        .find(|r| r["check"] == "robot.configuration")
        .unwrap_or_else(|| panic!("no placement: {remedies:?}"));
    assert_eq!(base["kind"], "move_base");
    // The view is machine-readable (issue 39, item 5): the scanner's eye and
    // where it looks, robot frame. `deburr remedy` without the new file
    // says to give it; with it (here the same part's 90° view), the job
    // gains the view, its viewpoint the remedy's eye.
    let (n, view) = (remedies.iter().enumerate())
        .find(|(_, r)| r["kind"] == "add_view")
        .unwrap_or_else(|| panic!("no view remedy: {remedies:?}"));
    let eye: Vec<f64> = (view["eye_mm"].as_array().unwrap().iter())
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(eye.len(), 3, "{view:?}");
    assert!(view["spacing_mm"].as_f64().unwrap() > 1.0, "{view:?}");
    let report_path = out_dir.join("report.json");
    let remedy = |extra: &[&std::ffi::OsStr]| {
        deburr()
            .arg("remedy")
            .arg(&job)
            .arg((n + 1).to_string())
            .arg("--report")
            .arg(&report_path)
            .args(extra)
            .output()
            .unwrap()
    };
    let bare = remedy(&[]);
    let said = String::from_utf8_lossy(&bare.stderr);
    assert!(!bare.status.success() && said.contains("--scan"), "{said}");
    let second = d.join("shape1_90deg_filtered_scan.pcd");
    let added = remedy(&["--scan".as_ref(), second.as_os_str()]);
    let said = String::from_utf8_lossy(&added.stderr);
    assert!(added.status.success(), "{said}");
    let j = deburr::planner::model::job::Job::load(&job).unwrap();
    assert_eq!(j.scans.len(), 2);
    assert_eq!(
        j.scans[1].path.canonicalize().unwrap(),
        second.canonicalize().unwrap()
    );
    let vp = j.scans[1].viewpoint_mm.unwrap();
    assert!(
        (0..3).all(|k| (vp[k] - eye[k]).abs() < 1e-6),
        "{vp:?} {eye:?}"
    );
    // The finer scan is machine-readable too: its scatter, and this scan's.
    // Given the new file, it replaces the job's scans (here a copy of the
    // first, standing for the part scanned again).
    let (n, rescan) = (remedies.iter().enumerate())
        .find(|(_, r)| r["kind"] == "rescan" && r["check"] == "tool.into_scan")
        .unwrap_or_else(|| panic!("no rescan remedy: {remedies:?}"));
    assert_eq!(rescan["scatter_mm"].as_f64(), Some(0.25), "{rescan:?}");
    assert!(rescan["now_mm"].as_f64().unwrap() > 1.0, "{rescan:?}");
    let again = dir.path().join("rescanned.pcd");
    std::fs::copy(d.join("shape1_0deg_filtered_scan.pcd"), &again).unwrap();
    let replaced = deburr()
        .arg("remedy")
        .arg(&job)
        .arg((n + 1).to_string())
        .arg("--report")
        .arg(&report_path)
        .arg("--scan")
        .arg(&again)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&replaced.stderr);
    assert!(replaced.status.success(), "{said}");
    let j = deburr::planner::model::job::Job::load(&job).unwrap();
    assert_eq!(j.scans.len(), 1);
    assert_eq!(
        j.scans[0].path.canonicalize().unwrap(),
        again.canonicalize().unwrap()
    );
    assert_eq!(j.scans[0].units, deburr::planner::io::Units::M);
}
