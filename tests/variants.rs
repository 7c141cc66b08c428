//! Tolerance-variant detection (Kuss 2016) on generated parts, whose
//! deformation model (shrinkage varying with height plus a warp) differs
//! from the variant stretch: the chosen level must be one of the two levels
//! around the true dimension (the real part's extent along the dimension).

use deburr::planner::model::job::Job;

use deburr::planner::algorithms::variants;
use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::model::method::Method;
use deburr::planner::pipeline::{Pipeline, StageStatus};
use deburr::planner::synth::{self, PartKind, SynthParams};

/// Runs the variant method on a generated part once per list of dimensions
/// (the pipeline re-runs only the deform stage); returns, per list and per
/// varied dimension, (name, chosen level, true level as a fraction).
fn chosen_vs_truth(
    part: PartKind,
    seed: u64,
    dim_lists: &[&[&str]],
) -> Vec<Vec<(String, usize, f64)>> {
    let p = SynthParams {
        part,
        seed,
        scan_spacing_mm: 1.0,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    synth::write_case(&c, dir.path(), "case").unwrap();
    let mut job = Job::load(&dir.path().join("case.deburr.toml")).unwrap();
    job.method = Method::Variants;
    let mut pl = Pipeline::new();
    let mut out = Vec::new();
    for dims in dim_lists {
        job.params.variants.dimensions = dims.iter().map(|s| s.to_string()).collect();
        let r = pl.run(&job, Stage::Deform, &Progress::none());
        assert!(
            matches!(r[4].1, StageStatus::Ran { .. }),
            "seed {seed}: {r:?}"
        );
        let d = pl.deform().unwrap().clone();
        let v = d.variants.as_ref().unwrap();
        let best = v.best().unwrap();
        assert!(d.get(Method::Variants).is_some());
        out.push(
            best.variant
                .levels
                .iter()
                .map(|(name, lvl, _)| {
                    let dim = job
                        .tolerances
                        .dimensions
                        .iter()
                        .find(|x| &x.name == name)
                        .unwrap();
                    let a = dim.unit_direction();
                    let u: Vec<f64> = c.real.vertices.iter().map(|x| a.dot(&x.coords)).collect();
                    let w = u.iter().copied().fold(f64::MIN, f64::max)
                        - u.iter().copied().fold(f64::MAX, f64::min);
                    let step = (dim.upper_mm - dim.lower_mm) / (dim.levels - 1) as f64;
                    (
                        name.clone(),
                        *lvl,
                        (w - (dim.nominal_mm + dim.lower_mm)) / step,
                    )
                })
                .collect(),
        );
    }
    out
}

fn right(levels: &[(String, usize, f64)]) -> bool {
    levels.iter().all(|(_, l, f)| (*l as f64 - f).abs() < 1.0)
}

#[test]
fn the_chosen_variant_brackets_the_true_dimensions() {
    // Seeds 21-40 of the cover: one dimension (length), two (length,
    // width; the default choice: height barely moves the contour) and three
    // (length, width, height: 5 x 5 x 3 variants; the scan does not see the
    // bottom, so height shows only through the top's relief).
    let lists: [&[&str]; 3] = [
        &["length"],
        &["length", "width"],
        &["length", "width", "height"],
    ];
    let mut ok = [0usize; 3];
    for seed in 21..41 {
        let r = chosen_vs_truth(PartKind::Cover, seed, &lists);
        for (k, l) in r.iter().enumerate() {
            eprintln!("{:?} seed {seed}: {l:?}", lists[k]);
            ok[k] += usize::from(right(l));
        }
    }
    eprintln!("right of 20: {ok:?}");
    assert!(ok.iter().all(|&k| k >= 19), "right of 20: {ok:?}");
}

#[test]
fn bad_variant_specs_fail_before_any_work() {
    let mut spec = deburr::planner::model::tolerance::ToleranceSpec::uniform(0.5);
    assert!(variants::enumerate(&[], 10)
        .unwrap_err()
        .to_string()
        .contains("no dimension"));
    let d = deburr::planner::model::tolerance::Dimension {
        name: "length".into(),
        direction: [1.0, 0.0, 0.0],
        extent_mm: [-50.0, 50.0],
        nominal_mm: 100.0,
        lower_mm: -3.0,
        upper_mm: 3.0,
        levels: 200,
    };
    spec.dimensions.push(d.clone());
    let e = variants::enumerate(&spec.dimensions, 125)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("200 variants") && e.contains("cap of 125"),
        "{e}"
    );
    // A dimension the params name but the spec lacks.
    let cad = deburr::planner::geometry::mesh::TriMesh::new(
        vec![
            deburr::planner::Point3::new(0.0, 0.0, 0.0),
            deburr::planner::Point3::new(1.0, 0.0, 0.0),
            deburr::planner::Point3::new(0.0, 1.0, 0.0),
        ],
        vec![[0, 1, 2]],
    );
    let plane = deburr::planner::Plane::from_point_normal(
        &deburr::planner::Point3::origin(),
        &deburr::planner::Vec3::z(),
    )
    .unwrap();
    let p = deburr::planner::model::params::VariantParams {
        dimensions: vec!["widht".into()],
        ..Default::default()
    };
    let e = variants::choose_dimensions(&cad, &plane, &spec, &p)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no dimension `widht`") && e.contains("length"),
        "{e}"
    );
}
