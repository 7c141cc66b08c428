//! Tool path, burr height, feed and the RAPID program, against the
//! generator's ground truth; the program checked by `rapidchecker` (a RAPID
//! grammar checker, `pip install rapidchecker`) and read back.

use deburr::planner::algorithms::kinematics;
use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::geometry::math::{Iso3, Point3, Vec3};
use deburr::planner::model::job::Job;
use deburr::planner::model::params::ExportParams;
use deburr::planner::model::robot::RobotCell;
use deburr::planner::pipeline::{Pipeline, StageStatus};
use deburr::planner::stages::export::cell::ProgramFrame;
use deburr::planner::stages::export::rapid::{self, ModuleText, Program};
use deburr::planner::synth::{self, GroundTruth, PartKind, SynthParams};
use nalgebra::{Quaternion, UnitQuaternion};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};

/// Starts `python3 -m rapidchecker` on every module (written to `dir`).
fn rapidcheck(modules: &[ModuleText], dir: &Path) -> Vec<(PathBuf, Child)> {
    modules
        .iter()
        .map(|m| {
            let f = dir.join(&m.file_name);
            std::fs::write(&f, &m.text).unwrap();
            let child = Command::new("python3")
                .args(["-m", "rapidchecker"])
                .arg(&f)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("python3 is needed for the RAPID grammar check");
            (f, child)
        })
        .collect()
}

fn rapidcheck_wait(children: Vec<(PathBuf, Child)>) {
    for (f, c) in children {
        let out = c.wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string()
            + &String::from_utf8_lossy(&out.stderr);
        assert!(
            !text.contains("No module named rapidchecker"),
            "rapidchecker is not installed: pip install rapidchecker"
        );
        assert!(
            out.status.success(),
            "{} fails the RAPID grammar check:\n{text}",
            f.display()
        );
    }
}

fn numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'E'))
        .filter(|t| !t.is_empty() && *t != "-")
        .filter_map(|t| t.parse().ok())
        .collect()
}

/// Reads the work object and every `pNNNNN` target back from the text.
fn read_back(modules: &[ModuleText], wobj: &str) -> (Iso3, Vec<Point3>) {
    let mut frame = None;
    let mut targets = Vec::new();
    for m in modules {
        for l in m.text.lines() {
            let l = l.trim();
            if let Some(rest) =
                l.strip_prefix(&format!("PERS wobjdata {wobj} := [FALSE, TRUE, \"\", "))
            {
                let v = numbers(rest);
                let q = UnitQuaternion::from_quaternion(Quaternion::new(v[3], v[4], v[5], v[6]));
                frame = Some(Iso3::from_parts(Vec3::new(v[0], v[1], v[2]).into(), q));
            }
            if let Some(rest) = l.strip_prefix("CONST robtarget p") {
                let (name, body) = rest.split_once(" := ").unwrap();
                if name.chars().all(|c| c.is_ascii_digit()) {
                    let v = numbers(body);
                    let q = Quaternion::new(v[3], v[4], v[5], v[6]);
                    assert!(
                        (q.norm() - 1.0).abs() < 1e-7,
                        "target p{name}: |q| = {}",
                        q.norm()
                    );
                    targets.push((
                        name.parse::<usize>().unwrap(),
                        Point3::new(v[0], v[1], v[2]),
                    ));
                }
            }
        }
    }
    targets.sort_by_key(|t| t.0);
    assert!(
        targets.iter().enumerate().all(|(i, t)| t.0 == i + 1),
        "targets numbered 1..n"
    );
    (
        frame.expect("no work object"),
        targets.into_iter().map(|t| t.1).collect(),
    )
}

fn check_limits(modules: &[ModuleText], p: &ExportParams) {
    for m in modules {
        assert!(
            m.text.lines().count() <= p.max_module_lines,
            "{}",
            m.file_name
        );
        assert!(m.text.lines().all(|l| l.len() <= 250), "{}", m.file_name);
        for l in m.text.lines() {
            if let Some(rest) = l.trim().strip_prefix("CONST robtarget ") {
                assert!(rest.split(' ').next().unwrap().len() <= 32);
            }
        }
    }
}

/// Distance of `p` to the closed polyline `c`, and the nearest vertex.
fn to_polyline(p: &Point3, c: &[Point3]) -> (f64, usize) {
    let n = c.len();
    let i = (0..n)
        .min_by(|&a, &b| (c[a] - p).norm().total_cmp(&(c[b] - p).norm()))
        .unwrap();
    let mut best = (c[i] - p).norm();
    for j in [(i + n - 1) % n, i] {
        let (a, b) = (c[j], c[(j + 1) % n]);
        let t = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
        best = best.min((a + (b - a) * t - p).norm());
    }
    (best, i)
}

fn pts(v: &[[f64; 3]]) -> Vec<Point3> {
    v.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect()
}

/// Burr-height RMSE against the truth, over the contour points where the
/// truth is defined (fins of other points do not overlap the normal).
fn height_rmse(pl: &Pipeline, truth: &GroundTruth) -> f64 {
    let h = pl.heights().unwrap();
    let path = pl.path().unwrap();
    let contour = pts(&truth.contour_part);
    let mut sq = Vec::new();
    for (c, est) in path.contact.iter().zip(&h.height_mm) {
        let (_, i) = to_polyline(c, &contour);
        if !truth.burr_height_ambiguous[i] {
            sq.push((est - truth.burr_height_mm[i]).powi(2));
        }
    }
    assert!(
        sq.len() * 10 > h.height_mm.len() * 9,
        "most points have a defined truth"
    );
    (sq.iter().sum::<f64>() / sq.len() as f64).sqrt()
}

struct Planned {
    name: String,
    modules: Vec<ModuleText>,
    children: Vec<(PathBuf, Child)>,
}

fn plan_and_check(name: &str, job: &mut Job, truth: &GroundTruth, tmp: &Path) -> Planned {
    let mut pl = Pipeline::new();
    let r = pl.run(job, Stage::Export, &Progress::none());
    assert!(
        r.iter().all(|(_, s)| matches!(s, StageStatus::Ran { .. })),
        "{name}: {r:?}"
    );
    let plan = pl.plan().unwrap();
    let e = &plan.export;
    assert!(e.gate.passed, "{name}: {}", e.gate.describe(10));
    let f = &plan.feed;
    let path = &plan.path;
    let n = path.tcp.len();

    // The planned contact contour, in the robot frame, against the true one.
    let true_robot = pts(&truth.contour_robot);
    let err: Vec<f64> = (0..n)
        .map(|i| to_polyline(&path.contact_robot(i), &true_robot).0)
        .collect();
    let rmse = (err.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
    assert!(rmse < 0.6, "{name}: contact contour RMSE {rmse} mm");
    assert!(path.closed && (path.length_mm - polyline_len(&true_robot)).abs() < 5.0);
    // Orientation constant and continuous; TCP r out and h/2 down from the contact.
    let a = path.axis();
    for i in 0..n {
        assert!(path.orientation[i].coords.dot(&path.orientation[0].coords) > 1.0 - 1e-12);
        let d = path.tcp_raw[i] - path.contact[i];
        assert!((d.dot(&path.normal[i]) - path.params.tool_radius_mm).abs() < 1e-9);
        assert!((d.dot(&a) + 0.5 * path.params.contact_height_mm).abs() < 1e-9);
        // Smoothing, then moved back out to the radius or clear of the
        // adapted CAD above the plane (each by its reported largest move).
        let moved = path.pushed_out.1 + path.body_clearance.1;
        assert!(
            (path.tcp[i] - path.tcp_raw[i]).norm()
                <= path.params.smoothing_max_dev_mm + moved + 1e-9,
            "{name}: target {i} of {n} moved {:.4} mm from its raw TCP (smoothing {} + pushed out {:.4} + body {:.4})",
            (path.tcp[i] - path.tcp_raw[i]).norm(),
            path.params.smoothing_max_dev_mm,
            path.pushed_out.1,
            path.body_clearance.1
        );
    }

    // Burr height, at the default cell and at a fine one.
    let coarse = height_rmse(&pl, truth);
    assert!(
        coarse <= 0.8,
        "{name}: burr height RMSE {coarse} mm at 0.8 mm cells"
    );
    // Feed: within its limits, continuous under the acceleration limit.
    let fp = &f.params;
    for i in 0..n {
        let (v, w) = (f.feed_mm_s[i], f.feed_mm_s[(i + 1) % n]);
        assert!(v >= fp.min_feed_mm_s - 1e-9 && v <= fp.max_feed_mm_s + 1e-9);
        let ds = (path.tcp[(i + 1) % n] - path.tcp[i]).norm();
        assert!(
            (w * w - v * v).abs() <= 2.0 * fp.accel_mm_s2 * ds + 1e-6,
            "{name}: feed jump at {i}"
        );
    }
    let s = &f.summary;
    assert!(
        s.saving_pct > 50.0 && s.cycle_time_s < s.constant_cycle_time_s,
        "{name}: {s:?}"
    );
    println!(
        "{name}: contact RMSE {rmse:.3} mm, burr height RMSE {coarse:.3} mm at 0.8 mm, cycle {:.1} s vs {:.1} s constant ({:.1} % less)",
        s.cycle_time_s, s.constant_cycle_time_s, s.saving_pct
    );

    // The program: limits, read back through the work object.
    let modules = rapid::render(&plan.export_input(), e, "2026-01-01").unwrap();
    check_limits(&modules, &e.params);
    let (wobj, targets) = read_back(&modules, &e.params.work_object);
    assert_eq!(targets.len(), n);
    for (i, t) in targets.iter().enumerate() {
        let want = path.t_robot_from_part * path.tcp[i];
        let got = wobj * t;
        assert!(
            (want - got).norm() < 0.01,
            "{name}: target {i} reads back {} mm off",
            (want - got).norm()
        );
    }
    check_arm(name, &plan);
    let dir = tmp.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let children = rapidcheck(&modules, &dir);
    // Moved out of reach: refused at the first target no configuration
    // reaches (found here from the inverse kinematics directly).
    out_of_reach_is_refused(name, &mut pl, job);

    job.params.heights.cell_mm = 0.25;
    let r = pl.run(job, Stage::Heights, &Progress::none());
    assert_eq!(r[5], (Stage::Path, StageStatus::Cached));
    let fine = height_rmse(&pl, truth);
    assert!(
        fine <= 0.3,
        "{name}: burr height RMSE {fine} mm at 0.25 mm cells"
    );
    println!("{name}: burr height RMSE {fine:.3} mm at 0.25 mm");
    Planned {
        name: name.into(),
        modules,
        children,
    }
}

/// The arm takes every target in one configuration: one `cfx`, joints
/// continuous (no step over 5° between neighbours), FK of each target's
/// joints is its flange pose, the confdata in the program are the joints'.
fn check_arm(name: &str, plan: &deburr::planner::pipeline::Plan) {
    let (e, path) = (&plan.export, &plan.path);
    let c = &e.cell;
    assert!(c.checked && c.failure.is_none(), "{name}: {:?}", c.failure);
    let n = path.tcp.len();
    assert_eq!(c.target_joints.len(), n);
    let arm = RobotCell::default().model.data();
    let cfx = c.target_conf[0][3];
    let order = &c.frame.order;
    let mut worst = 0.0f64;
    for k in 0..n {
        let i = order[k];
        assert_eq!(
            c.target_conf[i][3], cfx,
            "{name}: target {i} changes configuration"
        );
        assert_eq!(
            c.target_conf[i],
            kinematics::robconf(&arm, &c.target_joints[i])
        );
        let t = path.t_robot_from_part
            * Iso3::from_parts(path.tcp[i].coords.into(), path.orientation[i])
            * Iso3::translation(0.0, 0.0, -e.params.tool_length_mm);
        let fk = kinematics::forward(&arm, &c.target_joints[i]);
        assert!(
            (fk.translation.vector - t.translation.vector).norm() < 1e-6
                && fk.rotation.angle_to(&t.rotation) < 1e-9,
            "{name}: FK of target {i}'s joints is not its pose"
        );
        assert!(kinematics::within_limits(&arm, &c.target_joints[i]));
        if k > 0 {
            let prev = &c.target_joints[order[k - 1]];
            let step = (0..6)
                .map(|a| (c.target_joints[i][a] - prev[a]).abs().to_degrees())
                .fold(0.0, f64::max);
            worst = worst.max(step);
        }
    }
    assert!(
        worst < 5.0,
        "{name}: a joint turns {worst:.2}° between neighbours"
    );
    println!(
        "{name}: cfx {cfx}, largest joint step {worst:.3}°, |A5| >= {:.1}°, program {:.1} s (path {:.1} s)",
        c.min_wrist_deg, c.cycle_time_s, c.path_time_s
    );
}

fn out_of_reach_is_refused(name: &str, pl: &mut Pipeline, job: &mut Job) {
    let keep = job.robot.clone();
    // The base 1.55 m from the start target, on the side away from the
    // part: the start is in reach, the far side is not.
    let (start, centre, t_rp) = {
        let plan = pl.plan().unwrap();
        let path = &plan.path;
        let i = plan.export.cell.frame.order[0];
        let c = path.tcp.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / path.tcp.len() as f64;
        (path.tcp[i], Point3::from(c), path.t_robot_from_part)
    };
    let (sw, cw) = (t_rp * start, t_rp * centre);
    let mut u = cw - sw;
    u.z = 0.0;
    let b = sw - u.normalize() * 1550.0;
    job.robot.t_world_from_base[0][3] = b.x;
    job.robot.t_world_from_base[1][3] = b.y;
    let r = pl.run(job, Stage::Export, &Progress::none());
    assert_eq!(r[7], (Stage::Feed, StageStatus::Cached), "{name}: {r:?}");
    let plan = pl.plan().unwrap();
    let (e, path) = (&plan.export, &plan.path);
    let cell = &job.robot;
    let arm = cell.model.data();
    let base = Iso3::translation(b.x, b.y, 0.0);
    // The first target (program order) none of whose IK solutions is
    // within the limits and clear of the singularities.
    let takes = |j: &kinematics::Joints| {
        let d = kinematics::singularity_distances(&arm, j);
        [0, 1, 2, 4].iter().all(|&k| {
            let (lo, hi) = arm.limits_deg[k];
            (lo..=hi).contains(&j[k].to_degrees())
        }) && d.wrist_deg >= cell.min_wrist_deg
            && d.elbow_deg >= cell.min_elbow_deg
            && d.shoulder_mm >= cell.min_shoulder_mm
    };
    let first = e.cell.frame.order.iter().copied().find(|&i| {
        let t = base.inverse()
            * path.t_robot_from_part
            * Iso3::from_parts(path.tcp[i].coords.into(), path.orientation[i])
            * Iso3::translation(0.0, 0.0, -e.params.tool_length_mm);
        !kinematics::inverse(&arm, &t).iter().any(takes)
    });
    let first = first.unwrap_or_else(|| panic!("{name}: 1.55 m away still reaches every target"));
    assert!(
        first != e.cell.frame.order[0],
        "{name}: the start is out of reach"
    );
    assert!(!e.gate.passed, "{name}: out of reach, yet passed");
    let f = e.cell.failure.as_ref().unwrap();
    assert_eq!(
        f.target,
        Some(first),
        "{name}: refused at {}, not target {}",
        f.line(),
        first + 1
    );
    assert!(e
        .gate
        .describe(5)
        .contains(&format!("target {} (s =", first + 1)));
    assert!(e.cell.faulty_targets.contains(&first));
    assert!(
        e.gate
            .failed_checks()
            .any(|c| c.id == "robot.configuration"),
        "{name}"
    );
    assert!(rapid::render(&plan.export_input(), e, "2026-01-01").is_err());
    println!(
        "{name}: base 1.55 m from the start: refused at {}",
        f.line()
    );
    job.robot = keep;
}

fn polyline_len(c: &[Point3]) -> f64 {
    (0..c.len())
        .map(|i| (c[(i + 1) % c.len()] - c[i]).norm())
        .sum()
}

#[test]
fn demo_and_generated_parts_give_checked_programs_that_match_the_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let demo_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo");
    let mut demo = Job::load(&demo_dir.join("demo.deburr.toml")).unwrap();
    let demo_truth: GroundTruth =
        serde_json::from_slice(&std::fs::read(demo_dir.join("ground_truth.json")).unwrap())
            .unwrap();
    let mut planned = vec![plan_and_check("demo", &mut demo, &demo_truth, tmp.path())];
    for (part, seed) in [(PartKind::Flange, 2), (PartKind::Cover, 3)] {
        let c = synth::generate(
            &SynthParams {
                part,
                seed,
                ..Default::default()
            },
            &Progress::none(),
        )
        .unwrap();
        let dir = tmp.path().join(format!("{}{seed}", part.name()));
        synth::write_case(&c, &dir, "case").unwrap();
        let mut job = Job::load(&dir.join("case.deburr.toml")).unwrap();
        planned.push(plan_and_check(
            &format!("{}{seed}", part.name()),
            &mut job,
            &c.truth,
            tmp.path(),
        ));
    }
    for p in planned {
        assert!(!p.modules.is_empty(), "{}", p.name);
        rapidcheck_wait(p.children);
    }
}

/// A small program by hand: six targets around a square, signals on.
fn small_program() -> Program {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(0.0, 1.0, 0.0, 0.0));
    let square = [
        (0.0, 0.0),
        (10.0, 0.0),
        (20.0, 0.0),
        (20.0, 10.0),
        (10.0, 10.0),
        (0.0, 10.0),
    ];
    let params = ExportParams {
        spindle_signal: "doSpindle".into(),
        pressure_signal: "aoForce".into(),
        pressure_value: 0.35,
        ..ExportParams::default()
    };
    let targets: Vec<(Point3, UnitQuaternion<f64>)> = square
        .iter()
        .map(|&(x, y)| (Point3::new(x, y, -3.0), q))
        .collect();
    program_around(params, targets, vec![15.6, 15.6, 4.0, 1.2, 1.25, 8.0])
}

/// A closed program on `targets` (outward: away from their centre; the
/// fin 1 mm high except 0.5 mm at the last target, where it starts).
fn program_around(
    params: ExportParams,
    targets: Vec<(Point3, UnitQuaternion<f64>)>,
    feed_mm_s: Vec<f64>,
) -> Program {
    let n = targets.len();
    let tcp: Vec<Point3> = targets.iter().map(|t| t.0).collect();
    let q: Vec<UnitQuaternion<f64>> = targets.iter().map(|t| t.1).collect();
    let c = tcp.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / n as f64;
    let out: Vec<Vec3> = tcp.iter().map(|p| p.coords - c).collect();
    let mut h = vec![1.0; n];
    h[n - 1] = 0.5;
    let frame = ProgramFrame::new(&tcp, &q, &out, &h, &Vec3::z(), true, &params);
    Program {
        header: vec!["deburr test program".into(), "generated: 2026-01-01".into()],
        params,
        wobj: Iso3::new(Vec3::new(700.0, -50.0, 200.0), Vec3::new(0.0, 0.0, 0.5)),
        closed: true,
        targets,
        feed_mm_s,
        frame,
        home_deg: [0.0, 0.0, 0.0, 0.0, 30.0, 0.0],
        conf: Some((vec![[-1, 0, 1, 0]; n], [[-1, 0, 0, 0]; 6])),
        passes: Vec::new(),
    }
}

#[test]
fn small_program_snapshot_and_grammar() {
    let m = rapid::render_program(&small_program()).unwrap();
    assert_eq!(m.len(), 1);
    insta::assert_snapshot!("small_program", m[0].text);
    let tmp = tempfile::tempdir().unwrap();
    rapidcheck_wait(rapidcheck(&m, tmp.path()));
}

#[test]
fn long_paths_split_across_routines_and_modules() {
    let mut p = small_program();
    let q = p.targets[0].1;
    p.targets = (0..300)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 300.0;
            (Point3::new(40.0 * a.cos(), 30.0 * a.sin(), -3.0), q)
        })
        .collect();
    p.feed_mm_s = (0..300).map(|i| 2.0 + (i % 7) as f64).collect();
    p = program_around(p.params, p.targets, p.feed_mm_s);
    p.params.moves_per_routine = 50;
    p.params.max_module_lines = 250;
    let m = rapid::render_program(&p).unwrap();
    assert!(m.len() >= 3, "{} modules", m.len());
    check_limits(&m, &p.params);
    assert_eq!(m[0].file_name, "program.mod");
    assert_eq!(m[1].file_name, "program_2.mod");
    // Every routine is called once from main, and defined once.
    let all: String = m.iter().map(|x| x.text.as_str()).collect();
    for k in 1..=6 {
        assert_eq!(all.matches(&format!("PROC Path{k}()")).count(), 1);
        assert_eq!(all.matches(&format!("    Path{k};")).count(), 1);
    }
    let (wobj, targets) = read_back(&m, &p.params.work_object);
    assert_eq!(targets.len(), 300);
    assert!((wobj * targets[10] - p.wobj * p.targets[10].0).norm() < 0.01);
    // A routine that cannot fit a module is refused, not split mid-routine.
    p.params.moves_per_routine = 200;
    assert!(rapid::render_program(&p)
        .unwrap_err()
        .to_string()
        .contains("moves_per_routine"));
    let tmp = tempfile::tempdir().unwrap();
    p.params.moves_per_routine = 50;
    rapidcheck_wait(rapidcheck(
        &rapid::render_program(&p).unwrap()[1..2],
        tmp.path(),
    ));
}
