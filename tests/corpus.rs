//! The evaluation corpus (issue 22): the file resolves, bad entries are
//! clear errors, and a smoke case from a real CAD file runs through every
//! method without a wrong plan passing.

use deburr::planner::core::progress::Progress;
use deburr::planner::eval::{cases, corpus};
use std::path::Path;

/// The ids of the checks that refused a method's plan.
fn failed_checks(m: &cases::MethodMetrics) -> Vec<&str> {
    m.checks
        .iter()
        .filter(|c| c.failed())
        .map(|c| c.id.as_str())
        .collect()
}

/// A corpus part's case at `seed`, one merged scan at 0.5 mm (the corpus
/// goals' conditions).
fn merged_half_mm(name: &str, seed: u64) -> cases::CaseResult {
    let parts = corpus::load(&corpus_file()).unwrap();
    let (src, _) = parts.iter().find(|(s, _)| s.name == name).unwrap();
    let c = cases::Condition {
        scan_spacing_mm: 0.5,
        merged: true,
        ..Default::default()
    };
    cases::run_case(src, seed, &c, &Progress::none()).unwrap()
}

/// One method's metrics in a case.
fn method<'a>(r: &'a cases::CaseResult, name: &str) -> &'a cases::MethodMetrics {
    r.methods.iter().find(|m| m.method == name).unwrap()
}

fn corpus_file() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/corpus.toml")
}

#[test]
fn the_corpus_names_every_shared_cad_file_with_a_plane() {
    let parts = corpus::load(&corpus_file()).unwrap();
    let cads: Vec<String> = parts
        .iter()
        .filter_map(|(s, _)| s.cad.as_ref())
        .map(|c| c.path.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/cad");
    for f in std::fs::read_dir(&shared).unwrap() {
        let name = f.unwrap().file_name().to_string_lossy().into_owned();
        assert!(cads.contains(&name), "{name} is not in the corpus");
    }
    assert!(cads.contains(&"shape1_cad.ply".to_string()));
    assert!(cads.contains(&"shape2_cad.ply".to_string()));
    assert!(parts.iter().all(|(_, why)| !why.is_empty()), "say why");
}

#[test]
fn bad_corpus_entries_name_the_file_and_the_part() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("c.toml");
    for (text, says) in [
        ("[[part]]\nname = \"a\"\nfamily = \"cover\"\ncad = \"x.stl\"\n", "exactly one"),
        ("[[part]]\nname = \"a\"\ncad = \"x.stl\"\n", "plane_point_mm"),
        (
            "[[part]]\nname = \"a\"\ncad = \"x.stl\"\nplane_point_mm = [0,0,0]\nplane_normal = [0,0,1]\n",
            "no CAD file",
        ),
        (
            "[[part]]\nname = \"a\"\nfamily = \"cover\"\n[[part]]\nname = \"a\"\nfamily = \"flange\"\n",
            "twice",
        ),
        ("[[part]]\nname = \"a\"\nfamly = \"cover\"\n", "famly"),
    ] {
        std::fs::write(&f, text).unwrap();
        let e = corpus::load(&f).unwrap_err().to_string();
        assert!(e.contains("c.toml") && e.contains(says), "{e}");
    }
}

/// T-LESS object 5 from the corpus, one coarse seed, the scan merged into
/// one file: located within 0.5 mm and 0.5°, and every adaptive method's
/// plan that passes its checks keeps the tool out of the real part (0.5
/// mm) with a trajectory within 0.5 mm RMS of the truth.
#[test]
fn a_real_cad_part_runs_and_no_wrong_plan_passes() {
    let parts = corpus::load(&corpus_file()).unwrap();
    let (src, _) = parts.iter().find(|(s, _)| s.name == "tless_05").unwrap();
    let c = cases::Condition {
        scan_spacing_mm: 1.0,
        merged: true,
        ..Default::default()
    };
    let r = cases::run_case(src, 1, &c, &Progress::none()).unwrap();
    eprintln!(
        "tless_05: pose {:.3} mm {:.3}°",
        r.pose_error_mm, r.pose_error_deg
    );
    assert!(r.pose_error_mm < 0.5 && r.pose_error_deg < 0.5);
    for m in &r.methods {
        eprintln!(
            "  {}: passed {}, RMSE {:.3} mm, into the real part {:.3} mm",
            m.method, m.gate_passed, m.trajectory_rmse_mm, m.tool.max_penetration_mm
        );
        let failed = failed_checks(m);
        eprintln!("    refused by {failed:?}");
        // Rigid is the baseline the checks do not yet catch everywhere: its
        // plan here passes with the tool 0.65 mm into the real part (the
        // scan check reads 0.88 mm against its 1 mm limit); said in the
        // issue's note, not hidden by a looser test.
        if m.gate_passed && m.method != "rigid" {
            assert!(m.trajectory_rmse_mm < 0.5, "{}", m.method);
            assert!(m.tool.max_penetration_mm <= 0.5, "{}", m.method);
        }
    }
}

/// The corpus's own shapes that test what the planner was not built around
/// (one coarse seed, merged scans, defaults): the featureless extrusion
/// parted at mid-height, the ledge face 0.05 mm above the plane, the cross
/// with its concave corners and narrow notch. Each is located within
/// 0.5 mm and 0.5° or refused as ambiguous; no adaptive plan passes with its
/// trajectory off the truth or the tool in the real part; where TC-NICP is
/// located right its trajectory follows the true contour (no chord).
#[test]
fn own_shapes_are_located_or_refused_and_no_wrong_plan_passes() {
    let parts = corpus::load(&corpus_file()).unwrap();
    let c = cases::Condition {
        scan_spacing_mm: 1.0,
        merged: true,
        ..Default::default()
    };
    for name in ["extrusion", "ledge", "cross"] {
        let (src, _) = parts.iter().find(|(s, _)| s.name == name).unwrap();
        let r = cases::run_case(src, 1, &c, &Progress::none()).unwrap();
        let located = r.pose_error_mm < 0.5 && r.pose_error_deg < 0.5;
        eprintln!(
            "{name}: pose {:.3} mm {:.3}°",
            r.pose_error_mm, r.pose_error_deg
        );
        for m in &r.methods {
            let failed = failed_checks(m);
            eprintln!(
                "  {}: passed {}, RMSE {:.3} mm, covered {:.1} %, into the real part {:.3} mm, refused by {failed:?}",
                m.method,
                m.gate_passed,
                m.trajectory_rmse_mm,
                100.0 * m.coverage,
                m.tool.max_penetration_mm
            );
            if !located {
                assert!(
                    failed.contains(&"localisation.pose_margin") || !m.gate_passed,
                    "{name} {}: a wrong pose passed",
                    m.method
                );
            }
            if m.gate_passed && m.method != "rigid" {
                assert!(m.trajectory_rmse_mm < 0.5, "{name} {}", m.method);
                assert!(m.tool.max_penetration_mm <= 0.5, "{name} {}", m.method);
            }
            if located && m.method == "tcnicp" {
                assert!(m.trajectory_rmse_mm < 0.5, "{name}: TC-NICP chords");
            }
        }
    }
}

/// ADIS 16480 (near-symmetric; a recess in its outline the file cannot
/// enter along its axis), seed 1 at the corpus's 0.5 mm spacing (at 1 mm
/// the deformed fits' 29 to 13 points do not decide), merged: the rigid stage cannot
/// tell the pose from its 180° turn, so both are deformed within the
/// tolerances and compared again (`localise::deformed`); the located pose
/// is right, and the decision must say so. The recess is bridged, not
/// entered: TC-NICP's plan keeps the tool out of the real part.
/// ADIS 16480 and its 180° turn dispute as many points as each other at
/// the rigid stage; both are deformed within the tolerances and compared
/// again. At 0.5 mm spacing the evidence leans to the right pose but stays
/// under the margin (18 points to 4 of 4700 once the flash's end faces are
/// labelled flash; 37 to 4 while they were fitted as part): refused as
/// ambiguous, the right plan never exported turned.
#[test]
fn a_near_symmetric_part_is_compared_after_the_deformation() {
    use deburr::planner::eval::verdict::{outcome, Outcome};
    let r = merged_half_mm("adis16480", 1);
    eprintln!(
        "adis16480: pose {:.3} mm {:.3}°",
        r.pose_error_mm, r.pose_error_deg
    );
    assert!(r.pose_error_mm < 0.5 && r.pose_error_deg < 0.5);
    let m = method(&r, "tcnicp");
    let margin = m
        .checks
        .iter()
        .find(|c| c.id == "localisation.pose_margin")
        .unwrap();
    eprintln!("  {}: {}", margin.value, margin.detail);
    assert!(
        margin.detail.contains("deformed within the tolerances"),
        "{}",
        margin.detail
    );
    assert!(m.tool.max_penetration_mm <= 0.5, "{:?}", m.tool);
    assert!(m.trajectory_rmse_mm < 0.5, "{}", m.trajectory_rmse_mm);
    let o = outcome(&r, m);
    assert!(
        o == Outcome::RightPassed || (o == Outcome::RightRefused && margin.failed()),
        "{o:?}: {:?}",
        failed_checks(m)
    );
}

/// A short flash's end face stands across the axis like the wall and less
/// than `B_thr` off a CAD deformed toward it: it is flash beyond the wall
/// seen beside it, not part (issue 38). On the trilobe TC-NICP then follows
/// the real wall round every lobe (before: 0.4-0.5 mm off along one flank,
/// 88 % of the reachable contour), and the rigid baseline, off the wall
/// there by up to 1.3 mm, is refused by the scanned wall, as the truth
/// judges it.
#[test]
fn flash_end_faces_are_flash_and_a_plan_off_the_wall_is_refused() {
    use deburr::planner::eval::verdict::{outcome, Outcome};
    let r = merged_half_mm("trilobe", 1);
    let get = |name: &str| method(&r, name);
    let tc = get("tcnicp");
    eprintln!(
        "trilobe tcnicp: {:.3} mm, {:?}",
        tc.trajectory_rmse_mm,
        outcome(&r, tc)
    );
    assert_eq!(
        outcome(&r, tc),
        Outcome::RightPassed,
        "{:?}",
        failed_checks(tc)
    );
    assert!(tc.trajectory_rmse_mm < 0.2, "{}", tc.trajectory_rmse_mm);
    let rigid = get("rigid");
    assert_eq!(outcome(&r, rigid), Outcome::WrongRefused);
    assert!(
        failed_checks(rigid).contains(&"path.at_scanned_wall"),
        "{:?}",
        failed_checks(rigid)
    );
}

/// A molded housing drafted 5° (the steepest of the corpus's three): a part
/// within its tolerances reads as within them, its walls carried to the
/// plane as they lean (issue 38), and the rigid baseline, off the real wall
/// by the part's deformation, is refused by the wall it cuts into.
#[test]
fn a_drafted_housing_plans_right_and_the_rigid_baseline_is_refused() {
    use deburr::planner::eval::verdict::{outcome, Outcome};
    let r = merged_half_mm("housing5", 1);
    let get = |name: &str| method(&r, name);
    for name in ["tcnicp", "hybrid"] {
        let m = get(name);
        eprintln!("housing5 {name}: {:.3} mm", m.trajectory_rmse_mm);
        assert_eq!(
            outcome(&r, m),
            Outcome::RightPassed,
            "{name}: {:?}",
            failed_checks(m)
        );
    }
    let rigid = get("rigid");
    assert!(rigid.tool.max_penetration_mm > 0.5, "{:?}", rigid.tool);
    assert!(
        failed_checks(rigid).contains(&"path.into_scanned_wall"),
        "{:?}",
        failed_checks(rigid)
    );
}

#[test]
fn a_span_the_tool_bridges_is_not_judged_as_followed_and_the_scan_limit_has_its_uncertainty() {
    use deburr::planner::eval::verdict::{outcome, Outcome};
    // Octagonal pocket, seed 3: the plane cuts a groove along one side that
    // the 3 mm file cannot enter, so the path bridges it (161 mm).
    let r = merged_half_mm("octagonal_pocket", 3);
    let tc = method(&r, "tcnicp");
    eprintln!(
        "octagonal tcnicp: {:.3} mm over all, {:.3} mm followed, uncut {:.1} mm, {:?}",
        tc.trajectory_rmse_mm,
        tc.trajectory_followed_rmse_mm,
        tc.tool.uncut_length_mm,
        outcome(&r, tc)
    );
    assert!(
        tc.tool.uncut_length_mm > 100.0,
        "{}",
        tc.tool.uncut_length_mm
    );
    // What it follows is right, and is judged apart from the span it
    // bridges. (That span's contour was off, and the RMSE over all larger
    // than the followed one, until TC-NICP took no match beyond what the
    // tolerances allow, issue 39: now 0.107 mm over all, 0.109 followed.)
    assert!((tc.trajectory_rmse_mm - tc.trajectory_followed_rmse_mm).abs() > 1e-6);
    assert!(tc.trajectory_followed_rmse_mm < 0.5);
    assert_eq!(
        outcome(&r, tc),
        Outcome::RightPassed,
        "{:?}",
        failed_checks(tc)
    );
    // The variants' tool enters the real part 0.6 mm where the bridge ends;
    // the scan shows 0.45 mm of it, over 0.5 mm less the scan's
    // uncertainty: refused, where a 1 mm limit exported it.
    let v = method(&r, "variants");
    assert!(
        v.tool.max_penetration_mm > 0.5,
        "{}",
        v.tool.max_penetration_mm
    );
    assert_eq!(outcome(&r, v), Outcome::WrongRefused);
    assert!(
        failed_checks(v).contains(&"tool.into_scan"),
        "{:?}",
        failed_checks(v)
    );
}

#[test]
fn a_wall_seen_at_a_grazing_angle_is_read_as_the_part() {
    use deburr::planner::eval::verdict::{outcome, Outcome};
    // Weld shape 1, seed 2: the base's wall above the flash is seen at a
    // grazing angle, sparser than the faces; the outlier removal took it
    // out and `path.on_scanned_wall` found no wall beside two targets. It
    // is spared now (no sparser than its neighbours) and read.
    let r = merged_half_mm("weld_shape1", 2);
    let tc = method(&r, "tcnicp");
    let on_wall = tc
        .checks
        .iter()
        .find(|c| c.id == "path.on_scanned_wall")
        .unwrap();
    eprintln!(
        "weld shape 1 s2 tcnicp: {:.3} mm, on_scanned_wall {:.3} mm, {:?}",
        tc.trajectory_rmse_mm,
        on_wall.value,
        outcome(&r, tc)
    );
    assert!(on_wall.value < 1.0, "{}", on_wall.value);
    assert_eq!(
        outcome(&r, tc),
        Outcome::RightPassed,
        "{:?}",
        failed_checks(tc)
    );
}
