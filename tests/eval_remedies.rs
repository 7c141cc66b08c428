//! The eval's way forward (issue 39): a refused plan's remedies applied as
//! an operator would (`eval --remedies`, the row `tcnicp+1`). The cover with
//! the arm's base 0.6 m behind it is refused by `robot.configuration`; the
//! placement remedy, applied, gives a passed plan that is right against the
//! truth. The operator's alignment by point pairs, simulated from the truth
//! (four pairs clicked 0.5 mm off), settles the true pose.

use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::eval::{metrics, remedies};
use deburr::planner::geometry::math::iso_from_rows;
use deburr::planner::model::job::Job;
use deburr::planner::model::method::Method;
use deburr::planner::model::remedy::{Action, Remedy};
use deburr::planner::pipeline::Pipeline;
use deburr::planner::synth::{self, PartKind, SynthParams};

#[test]
fn a_refused_plans_remedy_is_applied_as_the_operator_would() {
    let dir = tempfile::tempdir().unwrap();
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 1,
        merged: true,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    synth::write_case(&c, dir.path(), "case").unwrap();
    let mut job = Job::load(&dir.path().join("case.deburr.toml")).unwrap();
    job.method = Method::Tcnicp;
    let n = c.truth.contour_robot.len() as f64;
    let mean = |k: usize| c.truth.contour_robot.iter().map(|q| q[k]).sum::<f64>() / n;
    job.robot.t_world_from_base[0][3] = mean(0) - 600.0;
    job.robot.t_world_from_base[1][3] = mean(1);
    let mut pl = Pipeline::new();
    pl.run(&job, Stage::Export, &Progress::none());
    let plan = pl.plan().unwrap();
    let g = &plan.export.gate;
    assert!(!g.passed);
    let offered: Vec<Remedy> = g.remedies().into_iter().cloned().collect();
    assert!(
        offered
            .iter()
            .any(|r| matches!(r.action, Action::MoveBase { .. })),
        "{offered:?}"
    );
    let (what, after) =
        remedies::after_one_remedy(&job, &offered, &mut pl, (&c, dir.path()), &Progress::none())
            .unwrap()
            .unwrap();
    assert!(what.starts_with("robot.configuration"), "{what}");
    assert!(
        after.export.gate.passed,
        "{}",
        after.export.gate.describe(10)
    );
    let te = metrics::trajectory_error(&after.path, &c.truth);
    assert!(
        te.rmse_mm < 0.5,
        "after the remedy: RMSE {:.3} mm",
        te.rmse_mm
    );
    eprintln!("after {what}: passed, RMSE {:.3} mm", te.rmse_mm);

    // Only the operator's alignment offered: four pairs off the truth.
    let pairs = Remedy {
        check: "localisation.pose_margin".into(),
        action: Action::Operator,
        words: "align the part by point pairs".into(),
    };
    let mut placed = job.clone();
    placed.robot = after.export.cell.robot.clone();
    let (what, aligned) = remedies::after_one_remedy(
        &placed,
        &[pairs],
        &mut pl,
        (&c, dir.path()),
        &Progress::none(),
    )
    .unwrap()
    .unwrap();
    assert!(what.contains("point pairs"), "{what}");
    let fit = aligned
        .rigid
        .point_pairs
        .as_ref()
        .expect("aligned by pairs");
    let t = iso_from_rows(&c.truth.t_robot_from_part).unwrap();
    let e = t.inverse() * aligned.rigid.t_robot_from_part;
    eprintln!(
        "aligned by {} pairs: clicked RMS {:.2} mm, refined {:.2} mm; pose {:.2} mm / {:.2}° off the truth",
        fit.pairs,
        fit.clicked_rms_mm,
        fit.refined_rms_mm,
        e.translation.vector.norm(),
        e.rotation.angle().to_degrees()
    );
    assert_eq!(fit.pairs, 4);
    assert!(e.rotation.angle().to_degrees() < 0.5);
    assert!(
        aligned.export.gate.passed,
        "{}",
        aligned.export.gate.describe(10)
    );
}
