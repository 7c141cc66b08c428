//! The command line, end to end through the real binary.

use std::process::Command;

fn deburr() -> Command {
    Command::new(env!("CARGO_BIN_EXE_deburr"))
}

#[test]
fn info_prints_sizes_in_mm_for_shared_files() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let out = deburr()
        .args(["info", "--json"])
        .arg(data.join("cad/trimesh_featuretype.STL"))
        .arg(data.join("scans/stanford_bunny/bun045.ply"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v[0]["units"], "in");
    assert!((v[0]["extent_mm"][0].as_f64().unwrap() - 127.0).abs() < 0.5);
    assert_eq!(v[1]["points"], 40097);
    assert_eq!(v[1]["units"], "m");
    let bad = deburr()
        .args(["info", "/nonexistent/x.ply"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("/nonexistent/x.ply"));
    // The system's reason once, not repeated by the error chain.
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
}

#[test]
fn synth_then_plan_runs_what_exists() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case");
    let out = deburr()
        .args([
            "synth",
            "--part",
            "flange",
            "--seed",
            "4",
            "--scan-spacing-mm",
            "2",
            "--out",
        ])
        .arg(&case)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let plan_dir = dir.path().join("plan");
    let out = deburr()
        .arg("plan")
        .arg(case.join("flange.deburr.toml"))
        .arg("--out")
        .arg(&plan_dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    for st in [
        "inputs", "rigid", "segment", "deform", "path", "heights", "feed", "export",
    ] {
        assert!(stdout.contains(&format!("{st}  done")), "{stdout}");
    }
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("% less"), "{stdout}");
    let program = std::fs::read_to_string(plan_dir.join("program.mod")).unwrap();
    assert!(program.starts_with("MODULE Deburr\n") && program.ends_with("ENDMODULE\n"));
    let traj = std::fs::read_to_string(plan_dir.join("trajectory.csv")).unwrap();
    assert!(traj.starts_with(
        "s_mm,x,y,z,nx,ny,nz,tcp_x,tcp_y,tcp_z,qw,qx,qy,qz,burr_height_mm,feed_mm_s,"
    ));
    // Plain CSV: the header and one row per target, no comment line; the
    // manifest binds the file to its run by size and SHA-256.
    assert!(!traj.lines().any(|l| l.starts_with('#')), "{traj}");
    let targets = traj.lines().count() - 1;
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("run.json")).unwrap()).unwrap();
    let entry = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == "trajectory.csv")
        .expect("trajectory.csv in run.json")
        .clone();
    let (bytes, sha) = deburr::planner::io::sha256_file(&plan_dir.join("trajectory.csv")).unwrap();
    assert_eq!(entry["bytes"].as_u64(), Some(bytes));
    assert_eq!(entry["sha256"].as_str(), Some(sha.as_str()));
    assert_eq!(program.matches("CONST robtarget p0").count(), targets);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["targets"].as_u64(), Some(targets as u64));
    assert!(
        report["feed"]["saving_pct"].as_f64().unwrap() > 0.0,
        "{report}"
    );
    let inputs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("inputs.json")).unwrap()).unwrap();
    assert!(inputs["scan_points"].as_u64().unwrap() > 10000);
    let rigid: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("rigid.json")).unwrap()).unwrap();
    assert!(rigid["fitness"].as_f64().unwrap() > 0.8, "{rigid}");
    assert!(plan_dir.join("prep.json").is_file());
    // Segmentation: the B score of every band point, the burr points as a
    // cloud, and the counts agree.
    let seg: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("segment.json")).unwrap()).unwrap();
    let burr = seg["burr_points"].as_u64().unwrap() as usize;
    assert!(burr > 100, "{seg}");
    let csv = std::fs::read_to_string(plan_dir.join("burr_score.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("index,x_mm,y_mm,z_mm,f_dist_mm,f_normal,B,burr")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), seg["band_points"].as_u64().unwrap() as usize);
    assert!(rows.iter().all(|r| r.len() == 8));
    assert_eq!(rows.iter().filter(|r| r[7] == "1").count(), burr);
    let cloud = deburr::planner::io::load_cloud(
        &plan_dir.join("burr_points.ply"),
        deburr::planner::io::Units::Mm,
    )
    .unwrap();
    assert_eq!(cloud.data.len(), burr);
    // Displacements of the template nodes (TC-NICP, the job's method).
    let disp = std::fs::read_to_string(plan_dir.join("displacement.csv")).unwrap();
    assert!(disp.starts_with("x_mm,y_mm,z_mm,vx_mm,vy_mm,vz_mm,projected\n"));
    let def: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("deform.json")).unwrap()).unwrap();
    assert_eq!(def["selected"], "tcnicp");
    let nodes = def["methods"][2]["report"]["nodes"].as_u64().unwrap() as usize;
    assert_eq!(disp.lines().count(), nodes + 1);
    assert!(!disp.lines().any(|l| l.starts_with('#')));
    read_in_python(&[
        (plan_dir.join("trajectory.csv"), targets),
        (plan_dir.join("burr_score.csv"), rows.len()),
        (plan_dir.join("displacement.csv"), nodes),
    ]);
    // A plan the export gate refuses: the findings named, exit 3, the
    // earlier run's set replaced by this run's report alone (no program of
    // another run beside it), nothing half-written.
    let first_run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("run.json")).unwrap()).unwrap();
    let job_text = std::fs::read_to_string(case.join("flange.deburr.toml")).unwrap();
    assert!(job_text.contains("max_step_mm = 5.0"));
    let strict = case.join("strict.deburr.toml");
    std::fs::write(
        &strict,
        job_text.replace("max_step_mm = 5.0", "max_step_mm = 0.2"),
    )
    .unwrap();
    let out = deburr()
        .arg("plan")
        .arg(&strict)
        .arg("--out")
        .arg(&plan_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("export gate refused") && stderr.contains("step"),
        "{stderr}"
    );
    assert!(!plan_dir.join("program.mod").exists());
    assert!(!plan_dir.join("trajectory.csv").exists());
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["passed"], false);
    assert_eq!(report["gate"]["findings"][0]["check"], "step");
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plan_dir.join("run.json")).unwrap()).unwrap();
    assert_ne!(run["run_id"], first_run["run_id"]);
    assert_eq!(report["run_id"], run["run_id"]);
    let beside: Vec<String> = std::fs::read_dir(plan_dir.parent().unwrap())
        .unwrap()
        .flatten()
        .map(|f| f.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("deburr-stage") || n.contains(".tmp"))
        .collect();
    assert!(beside.is_empty(), "{beside:?}");
    // --force writes the program, every failure at its top, exit 4.
    let out = deburr()
        .arg("plan")
        .arg(&strict)
        .arg("--out")
        .arg(&plan_dir)
        .arg("--force")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4));
    let program = std::fs::read_to_string(plan_dir.join("program.mod")).unwrap();
    let head: String = program.lines().take(6).collect::<Vec<_>>().join("\n");
    assert!(
        head.contains("FORCED") && head.contains("FAILED target"),
        "{head}"
    );
    // An output folder holding a file of the user's where deburr would
    // write one is refused before any work, and the file kept.
    let mine = dir.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("program.mod"), "keep").unwrap();
    let out = deburr()
        .arg("plan")
        .arg(&strict)
        .arg("--out")
        .arg(&mine)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("did not write"));
    assert_eq!(
        std::fs::read_to_string(mine.join("program.mod")).unwrap(),
        "keep"
    );
    // A bad job: error naming the file, exit 1, no output folder written.
    let bad = dir.path().join("bad.deburr.toml");
    std::fs::write(&bad, "seed = 1\n").unwrap();
    let out = deburr()
        .arg("plan")
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("never"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.deburr.toml"));
    assert!(!dir.path().join("never").exists());
}

/// Reads each CSV with Python's `csv` module and `pandas.read_csv` (no
/// options): one header, `rows` data rows, and every column numeric (the
/// robot columns may be empty where the arm was not checked: NaN).
fn read_in_python(files: &[(std::path::PathBuf, usize)]) {
    let script = r#"
import csv, sys
import pandas as pd
for path, rows in zip(sys.argv[1::2], sys.argv[2::2]):
    rows = int(rows)
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    assert len(r) == rows + 1, (path, len(r), rows)
    assert all(len(x) == len(r[0]) for x in r), path
    d = pd.read_csv(path)
    assert len(d) == rows, (path, len(d), rows)
    bad = [c for c in d.columns if not pd.api.types.is_numeric_dtype(d[c])]
    assert not bad, (path, bad)
print("ok")
"#;
    let mut cmd = std::process::Command::new("python3");
    cmd.arg("-c").arg(script);
    for (p, n) in files {
        cmd.arg(p).arg(n.to_string());
    }
    let out = cmd.output().expect("python3 (CI installs it with pandas)");
    assert!(
        out.status.success() && String::from_utf8_lossy(&out.stdout).contains("ok"),
        "the CSVs do not read in Python's csv and pandas: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn demo_job_loads() {
    let demo =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/demo.deburr.toml");
    let job = deburr::planner::model::job::Job::load(&demo).unwrap();
    let inputs = deburr::planner::stages::inputs::run_inputs(
        &job,
        &deburr::planner::core::progress::Progress::none(),
    )
    .unwrap();
    assert!(
        inputs.scan.len() >= 200_000,
        "demo scan has {} points",
        inputs.scan.len()
    );
}

#[test]
fn bundled_demo_is_exactly_the_generators_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = deburr()
        .args([
            "synth", "--part", "cover", "--seed", "1", "--name", "demo", "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success());
    let demo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo");
    for f in [
        "cad.ply",
        "scan.ply",
        "ground_truth.json",
        "demo.deburr.toml",
        "tolerances.toml",
    ] {
        let a = std::fs::read(demo.join(f)).unwrap();
        let b = std::fs::read(dir.path().join(f)).unwrap();
        assert!(a == b, "assets/demo/{f} is stale: regenerate with `deburr synth --part cover --seed 1 --name demo --out assets/demo`");
    }
}

#[test]
fn register_writes_the_transform_in_input_units() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/scans/stanford_bunny");
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("reg.json");
    let out = deburr()
        .args([
            "register", "--units", "m", "--global", "--method", "plane", "--source",
        ])
        .arg(data.join("bun045.ply"))
        .arg("--target")
        .arg(data.join("bun000.ply"))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("T_target_from_source (m)") && stdout.contains("global"),
        "{stdout}"
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(v["units"], "m");
    // Translation in metres: the bunny scans are a few cm apart, not mm.
    let tx = v["T_target_from_source"][0][3].as_f64().unwrap();
    assert!(tx.abs() < 0.2, "translation {tx} should be in metres");
    assert!(v["fitness"].as_f64().unwrap() > 0.5);
    let bad = deburr()
        .args([
            "register",
            "--source",
            "/nope/a.ply",
            "--target",
            "/nope/b.ply",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("/nope/a.ply"));
}

/// `deburr eval` smoke run (2 seeds, coarse scans, no sweeps) and the
/// ordering claims on its fixed seeds: TC-NICP's trajectory is better than
/// the rigid method's, every TC-NICP contact point is inside its admissible
/// set and the contour is covered.
#[test]
fn eval_smoke_run_and_ordering_on_fixed_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let out = eval_two_covers(dir.path(), 2);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("| trajectory RMSE, mm"), "{stdout}");
    for m in ["rigid", "nicp", "tcnicp", "variants", "hybrid"] {
        assert!(stdout.contains(m), "{stdout}");
    }
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("eval.json")).unwrap()).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 2);
    for c in cases {
        let get = |m: &str, k: &str| {
            c["methods"]
                .as_array()
                .unwrap()
                .iter()
                .find(|x| x["method"] == m)
                .unwrap()[k]
                .as_f64()
                .unwrap()
        };
        let (tc, rigid) = (
            get("tcnicp", "trajectory_rmse_mm"),
            get("rigid", "trajectory_rmse_mm"),
        );
        assert!(
            tc < 0.5 * rigid,
            "seed {}: TC-NICP {tc} vs rigid {rigid}",
            c["seed"]
        );
        assert!(get("tcnicp", "max_admissible_excess_mm") <= 0.05);
        assert!(get("tcnicp", "coverage") >= 0.95);
        assert!(get("tcnicp", "cycle_time_saving_pct") > 50.0);
    }
    assert!(v["summary"]["tcnicp"]["trajectory_rmse_mm"]["mean"].is_number());
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("Fig. 9"));
    // Two cases at once (above) and one after the other: the same results
    // in the same order, but for the seconds each took.
    let one = tempfile::tempdir().unwrap();
    let serial = eval_two_covers(one.path(), 1);
    assert!(serial.status.success());
    let w: serde_json::Value =
        serde_json::from_slice(&std::fs::read(one.path().join("eval.json")).unwrap()).unwrap();
    assert_eq!(untimed(&v["cases"]), untimed(&w["cases"]));
    assert_eq!(v["outcomes"], w["outcomes"]);
}

/// `deburr eval` on two cover seeds, coarse scans, no sweeps, `jobs` cases
/// at once, into `out`.
fn eval_two_covers(out: &std::path::Path, jobs: usize) -> std::process::Output {
    deburr()
        .args([
            "eval",
            "--part",
            "cover",
            "--seeds",
            "2",
            "--sweep-seeds",
            "0",
        ])
        .args([
            "--scan-spacing-mm",
            "1",
            "--jobs",
            &jobs.to_string(),
            "--out",
        ])
        .arg(out)
        .output()
        .unwrap()
}

/// A JSON value with every timing (a key ending in `_s` or `seconds`, but
/// the cycle times) taken out.
fn untimed(v: &serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => serde_json::Value::Object(
            m.iter()
                .filter(|(k, _)| {
                    k.contains("cycle_time") || !(k.ends_with("_s") || k.contains("seconds"))
                })
                .map(|(k, x)| (k.clone(), untimed(x)))
                .collect(),
        ),
        serde_json::Value::Array(a) => serde_json::Value::Array(a.iter().map(untimed).collect()),
        x => x.clone(),
    }
}

/// `deburr synth --cad`: a real CAD file in inches to a case and a job
/// `deburr plan` runs; without its plane, or with a bad one, a clear error.
#[test]
fn synth_from_a_cad_file_and_its_errors() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let cad = data.join("cad/trimesh_idler_riser.STL");
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case");
    let no_plane = deburr()
        .args(["synth", "--cad"])
        .arg(&cad)
        .arg("--out")
        .arg(&case)
        .output()
        .unwrap();
    assert!(!no_plane.status.success());
    assert!(String::from_utf8_lossy(&no_plane.stderr).contains("--plane-point"));
    let bad = deburr()
        .args([
            "synth",
            "--plane-normal",
            "0,0,x",
            "--plane-point",
            "0,0,0",
            "--cad",
        ])
        .arg(&cad)
        .arg("--out")
        .arg(&case)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("X,Y,Z"));
    let info = deburr()
        .args(["info", "--json"])
        .arg(&cad)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    // Mid-height of the plate (z from 0 to 15.9 mm).
    let z = 0.5 * (v[0]["min_mm"][2].as_f64().unwrap() + v[0]["max_mm"][2].as_f64().unwrap());
    let ok = deburr()
        .args([
            "synth",
            "--units",
            "in",
            "--merged",
            "--plane-normal",
            "0,0,1",
        ])
        .arg("--plane-point")
        .arg(format!("0,0,{z}"))
        .arg("--cad")
        .arg(&cad)
        .arg("--out")
        .arg(&case)
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let job = case.join("trimesh_idler_riser.deburr.toml");
    assert!(job.exists());
    let plan = deburr()
        .arg("plan")
        .arg(&job)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    // Passed (0) or refused with its reasons (3): never a failed stage.
    let code = plan.status.code();
    assert!(
        code == Some(0) || code == Some(3),
        "{code:?}: {}",
        String::from_utf8_lossy(&plan.stderr)
    );
    assert!(dir.path().join("out/report.json").exists());
}

/// Issue 37: five picks on a 54 deg arc at the foot of the weld case's pipe
/// (radius 44.45 mm, on the plate's top at z = 24.9 mm) leave the plane's
/// tilt about their chord open; `deburr plan` refuses them before any file
/// is read, saying to pick across the part, and writes nothing. The same
/// five picks spread over 96 deg pass that check.
#[test]
fn picks_on_a_short_arc_are_refused_before_any_work() {
    let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/cad_scan_pairs");
    let dir = tempfile::tempdir().unwrap();
    let arc = |deg: f64| -> String {
        let pts: Vec<String> = (0..5)
            .map(|k| {
                let a = (200.0 + deg * (k as f64 / 4.0 - 0.5)).to_radians();
                format!(
                    "[{:.3}, {:.3}, 24.9]",
                    57.2 + 44.45 * a.cos(),
                    57.2 + 44.45 * a.sin()
                )
            })
            .collect();
        format!("[{}]", pts.join(", "))
    };
    let job = |deg: f64| {
        let p = dir.path().join(format!("weld{deg}.deburr.toml"));
        std::fs::write(
            &p,
            format!(
                "seed = 1\nmethod = \"tcnicp\"\nburr_plane_points = {}\n\n[cad]\npath = {:?}\nunits = \"m\"\n\n[[scans]]\npath = {:?}\nunits = \"m\"\n\n[tolerances]\nprofile_mm = 0.5\n",
                arc(deg),
                d.join("weld_shape1/shape1_cad.ply"),
                d.join("weld_shape1/shape1_0deg_filtered_scan.pcd"),
            ),
        )
        .unwrap();
        p
    };
    let out = dir.path().join("out");
    let t0 = std::time::Instant::now();
    let r = deburr()
        .arg("plan")
        .arg(job(54.0))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "{stderr}");
    assert!(
        stderr.contains("nearly along one line") && stderr.contains("pick one more point"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing written");
    eprintln!("refused in {:.3} s: {stderr}", t0.elapsed().as_secs_f64());
    // The wide arc gets past the check (whatever the plan then finds).
    let r = deburr()
        .arg("plan")
        .arg(job(96.0))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!stderr.contains("nearly along one line"), "{stderr}");
}
