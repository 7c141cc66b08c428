//! Issue 39, item 1 and the placement search: a job with the part too close
//! to the arm's base (the cover 0.6 m in front of it, the flange 0.4 m) is
//! refused by
//! `robot.configuration` with a remedy that moves the base; `deburr remedy
//! JOB` lists it, `deburr remedy JOB 1` applies it (the file as it was kept
//! beside it), and the job then plans in one configuration with margin to
//! spare, its program through the RAPID grammar check.

#[path = "common/cli.rs"]
mod cli;
use cli::{deburr, rapidcheck, report, text};

use std::path::Path;
use std::process::Output;

/// A generated part's job with the arm's base put `front_mm` behind the
/// part's centre along the robot's x (the part then lies that far in front
/// of it).
fn job_in_front(part: &str, dir: &Path, front_mm: f64) -> std::path::PathBuf {
    let out = deburr()
        .args(["synth", "--part", part, "--seed", "1", "--merged", "--out"])
        .arg(dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let job = dir.join(format!("{part}.deburr.toml"));
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("ground_truth.json")).unwrap()).unwrap();
    let c = &truth["contour_robot"].as_array().unwrap();
    let mean = |k: usize| c.iter().map(|p| p[k].as_f64().unwrap()).sum::<f64>() / c.len() as f64;
    let (x, y) = (mean(0) - front_mm, mean(1));
    let identity = "T_world_from_base = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]";
    let s = std::fs::read_to_string(&job).unwrap();
    assert!(
        s.contains(identity),
        "the generated job's base is not the identity"
    );
    let s = s.replace(
        identity,
        &format!("T_world_from_base = [[1.0, 0.0, 0.0, {x}], [0.0, 1.0, 0.0, {y}], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]"),
    );
    std::fs::write(&job, s).unwrap();
    job
}

/// `deburr plan JOB --out DIR`.
fn plan(job: &Path, out: &Path) -> Output {
    deburr()
        .arg("plan")
        .arg(job)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn a_part_too_close_to_the_arm_gets_a_base_placement_that_plans() {
    for (part, front_mm) in [("cover", 600.0), ("flange", 400.0)] {
        let dir = tempfile::tempdir().unwrap();
        let job = job_in_front(part, dir.path(), front_mm);
        let run = dir.path().join("run");
        let out = plan(&job, &run);
        let said = text(&out);
        assert_eq!(out.status.code(), Some(3), "{part}: {said}");
        let r = report(&run);
        let failed: Vec<&str> = (r["gate"]["checks"].as_array().unwrap().iter())
            .filter(|c| c["verdict"] == "fail")
            .map(|c| c["id"].as_str().unwrap())
            .collect();
        assert_eq!(failed, ["robot.configuration"], "{part}: {said}");
        let remedies = r["remedies"].as_array().unwrap();
        assert_eq!(remedies[0]["kind"], "move_base", "{part}: {remedies:?}");
        assert!(
            said.contains("Remedy 1 for robot.configuration: move the arm's base"),
            "{said}"
        );
        // Listed from the report, and applied: the file as it was kept.
        let list = deburr()
            .arg("remedy")
            .arg(&job)
            .arg("--report")
            .arg(run.join("report.json"))
            .output()
            .unwrap();
        assert!(
            list.status.success() && text(&list).contains("1. [robot.configuration]"),
            "{}",
            text(&list)
        );
        let before = std::fs::read_to_string(&job).unwrap();
        let apply = deburr().arg("remedy").arg(&job).arg("1").output().unwrap();
        assert!(apply.status.success(), "{part}: {}", text(&apply));
        let backup = job.with_file_name(format!("{part}.deburr.toml.bak"));
        assert_eq!(std::fs::read_to_string(&backup).unwrap(), before);
        // A remedy that is not there is named.
        let none = deburr()
            .arg("remedy")
            .arg(&job)
            .arg("7")
            .arg("--report")
            .arg(run.join("report.json"))
            .output()
            .unwrap();
        assert!(
            !none.status.success() && text(&none).contains("no remedy 7"),
            "{}",
            text(&none)
        );
        let run2 = dir.path().join("run2");
        let out = plan(&job, &run2);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{part} after the remedy: {}",
            text(&out)
        );
        let r = report(&run2);
        let wrist = r["robot"]["min_wrist_deg"].as_f64().unwrap();
        assert!(wrist >= 10.0, "{part}: |A5| >= {wrist}°");
        let moved = &r["robot"]["robot"]["T_world_from_base"];
        assert_eq!(moved, &remedies[0]["T_world_from_base"], "{part}");
        rapidcheck(&run2.join("program.mod"));
    }
}
