//! A second, smaller tool (issue 39): the flange's V notch, which the 3 mm
//! file cannot enter, is cut by a 1.5 mm file's pass after a tool change.
//! Its contact points lie on the true contour, its body stays outside the
//! real part, it goes deeper into the notch than the first file, and the
//! program has both passes, each with its own `tooldata`, and passes the
//! RAPID grammar check.

use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::eval::metrics;
use deburr::planner::model::job::Job;
use deburr::planner::model::params::SmallTool;
use deburr::planner::pipeline::Pipeline;
use deburr::planner::stages::export::rapid;
use deburr::planner::synth::{self, PartKind, SynthParams};
use std::process::Command;

fn small() -> SmallTool {
    SmallTool {
        name: "tFile1p5".into(),
        radius_mm: 1.5,
        contact_height_mm: 4.0,
        length_mm: 140.0,
        table_mm_mm_s: vec![[2.0, 8.0], [10.0, 1.0]],
    }
}

#[test]
fn the_flanges_v_notch_is_cut_by_a_smaller_tools_pass() {
    for seed in [1, 2] {
        let dir = tempfile::tempdir().unwrap();
        let p = SynthParams {
            part: PartKind::Flange,
            seed,
            ..Default::default()
        };
        let c = synth::generate(&p, &Progress::none()).unwrap();
        synth::write_case(&c, dir.path(), "case").unwrap();
        let mut job = Job::load(&dir.path().join("case.deburr.toml")).unwrap();
        job.params.path.tools = vec![small()];
        let mut pl = Pipeline::new();
        pl.run(&job, Stage::Export, &Progress::none());
        let plan = pl.plan().unwrap();
        let (path, e) = (&plan.path, &plan.export);
        assert!(e.gate.passed, "seed {seed}: {}", e.gate.describe(10));
        // The first tool bridges the notch; the pass covers that span.
        assert_eq!(path.unreachable.len(), 1, "seed {seed}");
        assert_eq!(path.passes.len(), 1, "seed {seed}");
        let ps = &path.passes[0];
        let span = &path.unreachable[0];
        assert!(
            ps.residual_depth_mm() < span.uncut_depth_mm - 0.5,
            "seed {seed}: {:.2} left of {:.2}",
            ps.residual_depth_mm(),
            span.uncut_depth_mm
        );
        let inside = ps.s_mm.iter().filter(|s| span.contains(**s)).count();
        assert!(
            inside >= 4,
            "seed {seed}: {inside} pass targets inside the span"
        );
        // Against the truth.
        let fit = metrics::passes_against_real(path, &c.truth, &c.real);
        let f = &fit[0];
        eprintln!(
            "seed {seed}: pass of {} targets, contact RMSE {:.3} mm, max {:.3} mm, in the true plane max {:.3} mm; body into the real part {:.3} mm; {:.2} mm left of {:.2} mm",
            f.targets, f.contact_rmse_mm, f.contact_max_mm, f.in_plane_max_mm, f.max_penetration_mm, f.residual_depth_mm, span.uncut_depth_mm
        );
        let whole = metrics::trajectory_error(path, &c.truth);
        eprintln!(
            "seed {seed}: the first tool's contact RMSE {:.3} mm",
            whole.rmse_mm
        );
        assert!(f.contact_rmse_mm <= 0.3, "seed {seed}: {f:?}");
        assert!(f.in_plane_max_mm <= 0.3, "seed {seed}: {f:?}");
        assert!(f.contact_max_mm <= 0.3, "seed {seed}: {f:?}");
        assert!(f.max_penetration_mm <= 0.05, "seed {seed}: {f:?}");
        // The feed: the small tool's table's slowest times alpha.
        let fd = &plan.feed.pass_feed_mm_s[0];
        assert!((fd[0] - 0.8).abs() < 1e-9, "{fd:?}");
        // The program: both tools, the change, the pass, grammar.
        let modules = rapid::render(&plan.export_input(), e, "2026-12-25").unwrap();
        let text = &modules[0].text;
        for want in [
            "PERS tooldata tFile :=",
            "PERS tooldata tFile1p5 := [TRUE, [[0.000, 0.000, 140.000]",
            "TPWrite \"deburr: mount tFile1p5 (radius 1.50 mm), then press Start\";",
            "PROC Pass2()",
            "MoveL pLeadIn_2, vApproach, fine, tFile1p5",
            "MoveL p2_00001, vF0008, z0, tFile1p5 \\WObj:=wobjPart;",
            "TPWrite \"deburr: mount tFile again for the next part, then press Start\";",
        ] {
            assert!(
                text.contains(want),
                "seed {seed}: no {want:?} in the program"
            );
        }
        let tmp = tempfile::tempdir().unwrap();
        for m in &modules {
            let f = tmp.path().join(&m.file_name);
            std::fs::write(&f, &m.text).unwrap();
            let out = Command::new("python3")
                .args(["-m", "rapidchecker"])
                .arg(&f)
                .output()
                .expect("python3 is needed for the RAPID grammar check");
            assert!(
                out.status.success(),
                "{} fails the RAPID grammar check: {}",
                f.display(),
                String::from_utf8_lossy(&out.stdout)
            );
        }
        // Without the second tool the plan is the one it was: the first
        // tool's targets do not move.
        // (The same pipeline: the path stage and what follows re-run.)
        let tcp = path.tcp.clone();
        let mut one = job.clone();
        one.params.path.tools.clear();
        pl.run(&one, Stage::Path, &Progress::none());
        let p1 = pl.path().unwrap();
        assert!(p1.passes.is_empty());
        assert_eq!(p1.tcp, tcp, "seed {seed}");
    }
}

#[test]
fn a_tool_no_smaller_than_the_first_is_refused_before_any_stage() {
    let mut p = deburr::planner::model::params::PathParams {
        tools: vec![SmallTool {
            radius_mm: 3.0,
            ..small()
        }],
        ..Default::default()
    };
    let e = deburr::planner::stages::path::validate(&p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not smaller than the first tool's"), "{e}");
    p.tools = vec![SmallTool {
        name: "2bad".into(),
        ..small()
    }];
    let e = deburr::planner::stages::path::validate(&p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a RAPID identifier"), "{e}");
}
