//! Issue 39, tool roll: a cover planned with an angled spindle (the file
//! 30° off the flange's axis) and the arm's base where the path crosses the
//! wrist singularity. Without roll the plan is refused for the wrist; with
//! the default roll (±180°) the program turns the tool about its own axis,
//! passes in one configuration with |A5| clear of the limit, and its
//! targets' orientations are the unrolled ones turned about the tool's
//! axis; the tooldata carries the tilt. The path itself is the same.

#[path = "common/cli.rs"]
mod cli;
use cli::{deburr, rapidcheck, report, text};

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The cover's job with the base at (-300, -125, 0) mm, the tool tilted
/// 30° and rolled up to `roll_deg`.
fn job(dir: &Path, roll_deg: f64) -> PathBuf {
    let job = dir.join("cover.deburr.toml");
    if !job.exists() {
        let out = deburr()
            .args([
                "synth", "--part", "cover", "--seed", "1", "--merged", "--out",
            ])
            .arg(dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
    }
    let s = std::fs::read_to_string(&job).unwrap();
    let identity = "T_world_from_base = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]";
    for k in [identity, "tool_tilt_deg = 0.0", "tool_roll_deg = 180.0"] {
        assert!(s.contains(k), "the generated job has no `{k}`");
    }
    let s = s
        .replace(identity, "T_world_from_base = [[1.0, 0.0, 0.0, -300.0], [0.0, 1.0, 0.0, -125.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]")
        .replace("tool_tilt_deg = 0.0", "tool_tilt_deg = 30.0")
        .replace("tool_roll_deg = 180.0", &format!("tool_roll_deg = {roll_deg:.1}"));
    let out = dir.join(format!("roll{roll_deg}.deburr.toml"));
    std::fs::write(&out, s).unwrap();
    out
}

fn plan(job: &Path, out: &Path, force: bool) -> Output {
    let mut c = deburr();
    c.arg("plan").arg(job).arg("--out").arg(out);
    if force {
        c.arg("--force");
    }
    c.output().unwrap()
}

/// The path targets' orientations in a program (`pNNNN` robtargets).
fn target_quats(program: &Path) -> Vec<UnitQuaternion<f64>> {
    let s = std::fs::read_to_string(program).unwrap();
    s.lines()
        .filter(|l| l.contains("robtarget p") && !l.contains("robtarget pSafe"))
        .filter(|l| {
            let name = l.split("robtarget ").nth(1).unwrap_or("");
            name.as_bytes().get(1).is_some_and(u8::is_ascii_digit)
        })
        .map(|l| {
            let q = l.split("], [").nth(1).unwrap();
            let v: Vec<f64> = q.split(", ").map(|x| x.trim().parse().unwrap()).collect();
            UnitQuaternion::from_quaternion(Quaternion::new(v[0], v[1], v[2], v[3]))
        })
        .collect()
}

#[test]
fn an_angled_tool_rolled_about_its_axis_passes_where_the_wrist_refused_it() {
    let dir = tempfile::tempdir().unwrap();
    let (still, rolled) = (dir.path().join("still"), dir.path().join("rolled"));
    let out = plan(&job(dir.path(), 0.0), &still, true);
    let said = text(&out);
    let r = report(&still);
    let failed: Vec<&str> = (r["gate"]["checks"].as_array().unwrap().iter())
        .filter(|c| c["verdict"] == "fail")
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert_eq!(failed, ["robot.configuration"], "{said}");
    assert!(said.contains("singular: wrist"), "{said}");

    let out = plan(&job(dir.path(), 180.0), &rolled, false);
    let said = text(&out);
    assert_eq!(out.status.code(), Some(0), "{said}");
    let r = report(&rolled);
    let wrist = r["robot"]["min_wrist_deg"].as_f64().unwrap();
    assert!(wrist >= 10.0, "|A5| >= {wrist}°");
    let roll: Vec<f64> = (r["robot"]["target_roll_deg"].as_array().unwrap().iter())
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(roll.iter().any(|d| d.abs() >= 10.0), "{roll:?}");
    // The program: the tooldata tilted 30° about y (q = cos 15°, 0, sin 15°, 0).
    let program = std::fs::read_to_string(rolled.join("program.mod")).unwrap();
    assert!(
        program.contains("[0.96592583, 0.00000000, 0.25881905, 0.00000000]"),
        "{}",
        program
            .lines()
            .find(|l| l.contains("tooldata"))
            .unwrap_or("")
    );
    assert!(program.contains("tool roll about its own axis"));
    // Each target turned about its own z by its roll, nothing else.
    let (a, b) = (
        target_quats(&still.join("program.mod")),
        target_quats(&rolled.join("program.mod")),
    );
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 100, "{} targets", a.len());
    let mut turned = 0;
    for (qa, qb) in a.iter().zip(&b) {
        let d = qa.inverse() * qb;
        let z = d * Vector3::z();
        assert!((z - Vector3::z()).norm() < 1e-6, "the tool's axis moved");
        if d.angle().to_degrees() >= 10.0 {
            turned += 1;
        }
    }
    assert!(turned > a.len() / 2, "{turned} of {} turned", a.len());
    rapidcheck(&rolled.join("program.mod"));
}
