//! `deburr eval`: every method through the whole pipeline on generated
//! parts, against their ground truth (the papers compare methods on one
//! physical part each; here many seeds and conditions, with exact truth).
//!
//! Each case is generated, written to a temporary folder and planned as
//! `deburr plan` would: one pipeline run to the deform stage with the
//! `hybrid` method (which computes the rigid, NICP, TC-NICP, variant and
//! hybrid results), then the path, heights, feed and export stages once per
//! method. Measures per method: point-cloud RMSE (Zhou 2025 Table 2),
//! trajectory RMSE / max / coverage in the robot frame, burr-height RMSE,
//! cycle times and saving, the export gate's admissibility, run times.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::eval::metrics;
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::pipeline::{Pipeline, Plan, StageStatus};
use crate::planner::stages::deform::MethodResult;
use crate::planner::synth::{self, PartKind, SynthParams};
use serde::Serialize;

/// One method on one case.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MethodMetrics {
    pub method: String,
    pub trajectory_rmse_mm: f64,
    pub trajectory_max_mm: f64,
    /// The trajectory RMSE over the contact points the tool follows (the
    /// spans it bridges left out: the judge reads this), mm.
    pub trajectory_followed_rmse_mm: f64,
    /// Out-of-plane and in-plane parts of the trajectory error (RMS), mm.
    pub trajectory_out_of_plane_rmse_mm: f64,
    pub trajectory_in_plane_rmse_mm: f64,
    /// Mean signed in-plane error (+ outward of the true contour), mm.
    pub trajectory_in_plane_mean_mm: f64,
    pub coverage: f64,
    pub pointcloud_rmse_mm: f64,
    pub burr_height_rmse_mm: f64,
    /// The largest under-estimate of the burr height (truth − estimate)
    /// over the unambiguous targets whose feed follows their estimate (not
    /// flagged as running into another wall: those are fed at the table's
    /// slowest), mm; the dangerous side (the feed goes up).
    pub burr_height_under_max_mm: f64,
    pub cycle_time_s: f64,
    pub constant_cycle_time_s: f64,
    pub cycle_time_saving_pct: f64,
    /// The export gate's verdict and the largest excess of a contact
    /// point's displacement over its admissible set, mm.
    pub gate_passed: bool,
    pub max_admissible_excess_mm: f64,
    pub targets: usize,
    /// The tool against the real part.
    pub tool: metrics::ToolFit,
    /// The export gate's plan checks (value, limit, verdict).
    pub checks: Vec<crate::planner::stages::export::Check>,
    /// The remedy applied (the row `tcnicp+1` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remedy: Option<String>,
    /// Seconds: the method's own deformation (0 for rigid) and the path,
    /// heights, feed and export stages.
    pub deform_s: f64,
    pub path_s: f64,
    pub heights_s: f64,
    pub feed_s: f64,
    pub export_s: f64,
    /// Per planned point: trajectory error, burr height and its truth
    /// (NaN where undefined), feed; for the report's plots.
    #[serde(skip)]
    pub errors: Vec<f64>,
    #[serde(skip)]
    pub in_plane_mm: Vec<f64>,
    #[serde(skip)]
    pub s_mm: Vec<f64>,
    #[serde(skip)]
    pub height_mm: Vec<f64>,
    #[serde(skip)]
    pub height_truth_mm: Vec<f64>,
    #[serde(skip)]
    pub feed_mm_s: Vec<f64>,
    /// The planned contour in the true plane's frame (u, v), mm.
    #[serde(skip)]
    pub contour_uv: Vec<(f64, f64)>,
}

/// One generated case.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CaseResult {
    pub part: String,
    pub seed: u64,
    pub noise_mm: f64,
    pub stitch_mm: f64,
    pub deform_pct: f64,
    pub tall_share: f64,
    /// The located pose against the truth: how far it puts the CAD's box
    /// centre from where the truth does (mm; the difference's translation
    /// itself is measured at the CAD's origin, which may lie metres from
    /// the part), and the difference's rotation (degrees).
    pub pose_error_mm: f64,
    pub pose_error_deg: f64,
    pub methods: Vec<MethodMetrics>,
    /// Seconds of the shared stages (generation, inputs, prep, rigid,
    /// segment, deform with every method).
    pub stage_seconds: Vec<(String, f64)>,
    /// Burr segmentation against the truth.
    pub segmentation: metrics::Segmentation,
    /// The true contour in the true plane's frame, for the report.
    #[serde(skip)]
    pub true_contour_uv: Vec<(f64, f64)>,
}

impl CaseResult {
    pub fn get(&self, m: &str) -> Option<&MethodMetrics> {
        self.methods.iter().find(|x| x.method == m)
    }
}

/// What a case is made of, beyond the generator's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Condition {
    pub noise_mm: f64,
    pub stitch_mm: f64,
    pub deform_pct: f64,
    pub tall_share: f64,
    /// Scan point spacing, mm (coarser for quick runs).
    pub scan_spacing_mm: f64,
    /// Refine the views' poses (the prep stage's stitching); off shows the
    /// stitching error as scanned.
    pub stitch_refine: bool,
    /// TC-NICP and the hybrid place the views on the tolerance model
    /// (`[params.deform] place_views`); off for the ablation.
    pub place_views: bool,
    /// The scan as one file without views (most scanners' export).
    pub merged: bool,
    /// A refused TC-NICP plan's remedies applied as an operator would
    /// ([`super::remedies`]): the row `tcnicp+1`.
    pub remedies: bool,
}

impl Default for Condition {
    fn default() -> Self {
        let s = SynthParams::default();
        Condition {
            noise_mm: s.noise_mm,
            stitch_mm: s.stitch_mm,
            deform_pct: s.deform_pct,
            tall_share: s.tall_share,
            scan_spacing_mm: s.scan_spacing_mm,
            stitch_refine: true,
            place_views: true,
            merged: false,
            remedies: false,
        }
    }
}

/// What a case is generated from: a family, or a CAD file of the corpus.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseSource {
    pub name: String,
    pub part: PartKind,
    pub cad: Option<synth::CadPart>,
}

impl CaseSource {
    pub fn family(part: PartKind) -> Self {
        CaseSource {
            name: part.name().into(),
            part,
            cad: None,
        }
    }
}

/// Generates and plans one case with every method.
pub fn run_case(
    src: &CaseSource,
    seed: u64,
    c: &Condition,
    progress: &Progress,
) -> Result<CaseResult> {
    let t0 = std::time::Instant::now();
    let sp = synth_params(src, seed, c);
    let case = synth::generate(&sp, progress)?;
    let dir = tempdir()?;
    synth::write_case(&case, &dir.0, "case")?;
    let mut job = Job::load(&dir.0.join("case.deburr.toml"))?;
    job.method = Method::Hybrid;
    job.params.prep.stitch = c.stitch_refine;
    job.params.deform.place_views = c.place_views;
    let gen_s = t0.elapsed().as_secs_f64();
    let mut pl = Pipeline::new();
    let mut st = pl.run(&job, Stage::Deform, progress);
    // A part whose tolerances vary no dimension the contour feels has no
    // variants: the other methods are still scored (variants and hybrid
    // are then missing from the case).
    let no_variants = st.iter().any(|(s, r)| {
        *s == Stage::Deform
            && matches!(r, StageStatus::Failed { message } if message.starts_with("variants:"))
    });
    if no_variants {
        job.method = Method::Tcnicp;
        st = pl.run(&job, Stage::Deform, progress);
    }
    let mut stage_seconds = vec![("generate".to_string(), gen_s)];
    for (s, r) in &st {
        match r {
            StageStatus::Ran { seconds } => stage_seconds.push((s.name().into(), *seconds)),
            StageStatus::Failed { message } | StageStatus::Waiting { message } => {
                return Err(Error::invalid(format!(
                    "{} seed {seed}: {} failed: {message}",
                    src.name,
                    s.name()
                )))
            }
            _ => {}
        }
    }
    let (Some(inputs), Some(rigid), Some(segment), Some(d)) = (
        pl.inputs().cloned(),
        pl.rigid().cloned(),
        pl.segment().cloned(),
        pl.deform().cloned(),
    ) else {
        return Err(Error::invalid("eval: the deform stage gave nothing"));
    };
    let truth = &case.truth;
    let plane_n = nalgebra::Vector3::from(truth.burr_plane_normal_robot);
    let plane_o = crate::planner::geometry::math::Point3::from(truth.burr_plane_point_robot);
    let (u, v) = crate::planner::geometry::math::plane_basis(&plane_n);
    let uv =
        |q: &crate::planner::geometry::math::Point3| ((q - plane_o).dot(&u), (q - plane_o).dot(&v));
    let mut methods = Vec::new();
    let reach = metrics::TruthReach::new(truth, &case.real, &job.params.path);
    for m in Method::ALL {
        progress.check()?;
        let Some(mr) = d.get(m) else { continue };
        let plan = crate::planner::pipeline::plan_method(
            &inputs, &rigid, &segment, &d, m, &job, progress,
        )?;
        methods.push(method_metrics(m, mr, &plan, &case, &reach, &uv));
    }
    if c.remedies {
        let at = (&case, dir.0.as_path());
        methods.extend(after_one(
            &job, &methods, &mut pl, at, &reach, &uv, progress,
        )?);
    }
    let seg = metrics::segmentation(&segment.burr_indices, truth);
    let t_true = crate::planner::geometry::math::iso_from_rows(&truth.t_robot_from_part)?;
    let pose_err = t_true.inverse() * rigid.t_robot_from_part;
    let centre = inputs
        .cad
        .aabb()
        .map_or_else(Default::default, |b| nalgebra::center(&b.min, &b.max));
    Ok(CaseResult {
        part: src.name.clone(),
        pose_error_mm: (pose_err * centre - centre).norm(),
        pose_error_deg: pose_err.rotation.angle().to_degrees(),
        seed,
        noise_mm: c.noise_mm,
        stitch_mm: c.stitch_mm,
        deform_pct: c.deform_pct,
        tall_share: c.tall_share,
        methods,
        stage_seconds,
        segmentation: seg,
        true_contour_uv: (truth.contour_robot.iter())
            .map(|q| uv(&(*q).into()))
            .collect(),
    })
}

/// The TC-NICP plan after one remedy (`tcnicp+1`, [`super::remedies`]):
/// the plan at defaults where it passed or nothing could be tried, else
/// the plan after the remedy applied, named in `remedy`.
fn after_one(
    job: &Job,
    methods: &[MethodMetrics],
    pl: &mut Pipeline,
    (case, dir): (&synth::SynthCase, &std::path::Path),
    reach: &metrics::TruthReach,
    uv: &dyn Fn(&crate::planner::geometry::math::Point3) -> (f64, f64),
    progress: &Progress,
) -> Result<Option<MethodMetrics>> {
    let Some(tc) = methods.iter().find(|m| m.method == Method::Tcnicp.name()) else {
        return Ok(None);
    };
    let same = || {
        let mut m = tc.clone();
        m.method = super::remedies::AFTER_ONE.into();
        Some(m)
    };
    if tc.gate_passed {
        return Ok(same());
    }
    let remedies: Vec<_> = (tc.checks.iter())
        .filter(|c| c.verdict != crate::planner::stages::export::Verdict::Pass)
        .flat_map(|c| c.remedies.iter().cloned())
        .collect();
    let Some((what, plan)) =
        super::remedies::after_one_remedy(job, &remedies, pl, (case, dir), progress)?
    else {
        return Ok(same());
    };
    let Some(mr) = plan.deform.get(Method::Tcnicp) else {
        return Ok(same());
    };
    let mut m = method_metrics(Method::Tcnicp, mr, &plan, case, reach, uv);
    m.method = super::remedies::AFTER_ONE.into();
    m.remedy = Some(what);
    Ok(Some(m))
}

/// The generator's parameters of a case: the part and the condition's scan
/// (the stitching rotation scaled with its translation).
fn synth_params(src: &CaseSource, seed: u64, c: &Condition) -> SynthParams {
    SynthParams {
        part: src.part,
        cad: src.cad.clone(),
        merged: c.merged,
        seed,
        noise_mm: c.noise_mm,
        stitch_mm: c.stitch_mm,
        stitch_deg: if c.stitch_mm > 0.0 {
            SynthParams::default().stitch_deg * c.stitch_mm / SynthParams::default().stitch_mm
        } else {
            0.0
        },
        deform_pct: c.deform_pct,
        tall_share: c.tall_share,
        scan_spacing_mm: c.scan_spacing_mm,
        ..SynthParams::default()
    }
}

/// One method's scores against the truth: the plan's trajectory, burr
/// heights, feed, gate and tool against the real part.
fn method_metrics(
    m: Method,
    mr: &MethodResult,
    plan: &Plan,
    case: &synth::SynthCase,
    reach: &metrics::TruthReach,
    uv: &dyn Fn(&crate::planner::geometry::math::Point3) -> (f64, f64),
) -> MethodMetrics {
    let truth = &case.truth;
    let (e, f, h, path) = (&plan.export, &plan.feed, &plan.heights, &plan.path);
    let te = metrics::trajectory_error(path, truth);
    let (hr, ht) = metrics::burr_height_error(path, h, truth);
    let under = ht
        .iter()
        .zip(&h.height_mm)
        .zip(&h.wall_limited)
        .filter(|((t, _), w)| t.is_finite() && !**w)
        .map(|((t, e), _)| t - e)
        .fold(0.0, f64::max);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let s = &f.summary;
    MethodMetrics {
        method: m.name().into(),
        trajectory_rmse_mm: te.rmse_mm,
        trajectory_max_mm: te.max_mm,
        trajectory_followed_rmse_mm: te.followed_rmse_mm,
        trajectory_out_of_plane_rmse_mm: rms(&te.out_of_plane_mm),
        trajectory_in_plane_rmse_mm: rms(&te.in_plane_mm),
        trajectory_in_plane_mean_mm: te.in_plane_mm.iter().sum::<f64>()
            / te.in_plane_mm.len().max(1) as f64,
        coverage: te.coverage,
        pointcloud_rmse_mm: mr.fit.pointcloud_rmse_mm,
        burr_height_rmse_mm: hr,
        burr_height_under_max_mm: under,
        cycle_time_s: s.cycle_time_s,
        constant_cycle_time_s: s.constant_cycle_time_s,
        cycle_time_saving_pct: s.saving_pct,
        gate_passed: e.gate.passed,
        max_admissible_excess_mm: e.gate.max_admissible_excess_mm,
        targets: path.contact.len(),
        tool: metrics::tool_against_real(path, truth, &case.real, reach, e.params.tool_length_mm),
        checks: e.gate.checks.clone(),
        remedy: None,
        deform_s: mr.deformation.report.seconds,
        path_s: path.seconds,
        heights_s: h.seconds,
        feed_s: s.seconds,
        export_s: e.seconds,
        errors: te.errors,
        in_plane_mm: te.in_plane_mm,
        s_mm: path.s_mm.clone(),
        height_mm: h.height_mm.clone(),
        height_truth_mm: ht,
        feed_mm_s: f.feed_mm_s.clone(),
        contour_uv: (0..path.contact.len())
            .map(|i| uv(&path.contact_robot(i)))
            .collect(),
    }
}

/// A temporary folder removed on drop (the planner has no tempfile crate).
struct TempDir(std::path::PathBuf);
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
fn tempdir() -> Result<TempDir> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let p = std::env::temp_dir().join(format!(
        "deburr-eval-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&p).map_err(|e| Error::io(&p, e))?;
    Ok(TempDir(p))
}

/// Mean and sample standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let s = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    } else {
        0.0
    };
    (m, s)
}

/// The metrics the summary table shows: (key, label, unit, getter).
pub type Getter = fn(&MethodMetrics) -> f64;
pub const ROWS: [(&str, &str, Getter); 14] = [
    ("trajectory_rmse_mm", "trajectory RMSE, mm", |m| {
        m.trajectory_rmse_mm
    }),
    ("trajectory_max_mm", "trajectory max, mm", |m| {
        m.trajectory_max_mm
    }),
    (
        "trajectory_in_plane_mean_mm",
        "in-plane error, mean (+ out), mm",
        |m| m.trajectory_in_plane_mean_mm,
    ),
    ("coverage", "contour covered within 0.5 mm, %", |m| {
        100.0 * m.coverage
    }),
    ("pointcloud_rmse_mm", "point-cloud RMSE, mm", |m| {
        m.pointcloud_rmse_mm
    }),
    ("burr_height_rmse_mm", "burr height RMSE, mm", |m| {
        m.burr_height_rmse_mm
    }),
    (
        "burr_height_under_max_mm",
        "burr height under-estimate, max, mm",
        |m| m.burr_height_under_max_mm,
    ),
    ("cycle_time_s", "cycle time (adaptive), s", |m| {
        m.cycle_time_s
    }),
    ("cycle_time_saving_pct", "saving vs constant feed, %", |m| {
        m.cycle_time_saving_pct
    }),
    (
        "max_admissible_excess_mm",
        "max excess over tolerance, mm",
        |m| m.max_admissible_excess_mm,
    ),
    ("tcp_crossings", "TCP path self-crossings", |m| {
        m.tool.tcp_crossings as f64
    }),
    (
        "max_penetration_mm",
        "tool into the real part, max, mm",
        |m| m.tool.max_penetration_mm,
    ),
    (
        "median_overlap_mm",
        "tool overlap with the wall, median, mm",
        |m| m.tool.median_overlap_mm,
    ),
    (
        "uncut_length_mm",
        "contour the tool cannot reach, mm",
        |m| m.tool.uncut_length_mm,
    ),
];

/// Mean ± std of every row for every method over `cases`.
pub fn summary(cases: &[CaseResult]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for m in Method::ALL {
        let name = m.name();
        let mut o = serde_json::Map::new();
        for (key, _, get) in ROWS {
            let v: Vec<f64> = cases.iter().filter_map(|c| c.get(name)).map(get).collect();
            let (mean, std) = mean_std(&v);
            o.insert(
                key.into(),
                serde_json::json!({"mean": mean, "std": std, "n": v.len()}),
            );
        }
        let passed = cases
            .iter()
            .filter_map(|c| c.get(name))
            .filter(|x| x.gate_passed)
            .count();
        o.insert("gate_passed_cases".into(), passed.into());
        out.insert(name.into(), serde_json::Value::Object(o));
    }
    serde_json::Value::Object(out)
}

/// The table in the shape of Zhou 2025 Table 2: a row per measure, a
/// column per method, mean ± std over the cases.
pub fn table(cases: &[CaseResult]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = write!(s, "| {:<34} |", "measure");
    for m in Method::ALL {
        let _ = write!(s, " {:>15} |", m.name());
    }
    s.push('\n');
    let _ = write!(s, "|{}|", "-".repeat(36));
    for _ in Method::ALL {
        let _ = write!(s, "{}|", "-".repeat(17));
    }
    s.push('\n');
    for (_, label, get) in ROWS {
        let _ = write!(s, "| {label:<34} |");
        for m in Method::ALL {
            let v: Vec<f64> = cases
                .iter()
                .filter_map(|c| c.get(m.name()))
                .map(get)
                .collect();
            let (mean, std) = mean_std(&v);
            // -0.000 reads as a value below zero: print it as 0.
            let mean = if mean == 0.0 { 0.0 } else { mean };
            let cell = if mean.is_nan() {
                "–".to_string()
            } else if mean.abs() >= 10.0 {
                format!("{mean:.1} ± {std:.1}")
            } else {
                format!("{mean:.3} ± {std:.3}")
            };
            let _ = write!(s, " {cell:>15} |");
        }
        s.push('\n');
    }
    let _ = write!(s, "| {:<34} |", "export gate passed");
    for m in Method::ALL {
        let c: Vec<bool> = cases
            .iter()
            .filter_map(|c| c.get(m.name()))
            .map(|x| x.gate_passed)
            .collect();
        let cell = format!("{} of {}", c.iter().filter(|b| **b).count(), c.len());
        let _ = write!(s, " {cell:>15} |");
    }
    s.push('\n');
    s
}

/// A sweep: one condition varied, trajectory RMSE of each method per value.
#[derive(Debug, Clone, Serialize)]
pub struct Sweep {
    pub name: String,
    pub unit: String,
    pub values: Vec<f64>,
    /// method -> mean trajectory RMSE per value (NaN where a case failed).
    pub rmse_mm: Vec<(String, Vec<f64>)>,
    pub failures: Vec<String>,
}

/// Runs the sweeps on `part` with `seeds` seeds per value.
pub fn sweeps(
    part: PartKind,
    seeds: &[u64],
    base: &Condition,
    progress: &Progress,
    on_case: &dyn Fn(&str),
) -> Result<Vec<Sweep>> {
    type Def = (
        &'static str,
        &'static str,
        Vec<f64>,
        fn(&mut Condition, f64),
    );
    let defs: Vec<Def> = vec![
        (
            "scan noise",
            "mm",
            vec![0.02, 0.05, 0.1, 0.2, 0.3],
            |c, v| c.noise_mm = v,
        ),
        (
            "stitching error (refinement off)",
            "mm",
            vec![0.0, 0.5, 1.0, 2.0, 3.0],
            |c, v| {
                c.stitch_mm = v;
                c.stitch_refine = false;
            },
        ),
        (
            "deformation",
            "%",
            vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
            |c, v| c.deform_pct = v,
        ),
        (
            "share of tall burr",
            "",
            vec![0.0, 1.0 / 3.0, 2.0 / 3.0],
            |c, v| c.tall_share = v,
        ),
    ];
    let mut out = Vec::new();
    for (name, unit, values, set) in defs {
        let mut per: Vec<Vec<f64>> = vec![Vec::new(); Method::ALL.len()];
        let mut failures = Vec::new();
        for &v in &values {
            let mut c = *base;
            set(&mut c, v);
            let mut acc: Vec<Vec<f64>> = vec![Vec::new(); Method::ALL.len()];
            for &seed in seeds {
                progress.check()?;
                on_case(&format!("sweep {name} = {v:.2}, seed {seed}"));
                match run_case(&CaseSource::family(part), seed, &c, progress) {
                    Ok(r) => {
                        for (k, m) in Method::ALL.iter().enumerate() {
                            if let Some(x) = r.get(m.name()) {
                                acc[k].push(x.trajectory_rmse_mm);
                            }
                        }
                    }
                    Err(Error::Cancelled) => return Err(Error::Cancelled),
                    Err(e) => failures.push(format!("{name} = {v}: seed {seed}: {e}")),
                }
            }
            for k in 0..Method::ALL.len() {
                per[k].push(mean_std(&acc[k]).0);
            }
        }
        out.push(Sweep {
            name: name.into(),
            unit: unit.into(),
            values,
            rmse_mm: Method::ALL
                .iter()
                .zip(per)
                .map(|(m, v)| (m.name().to_string(), v))
                .collect(),
            failures,
        });
    }
    Ok(out)
}
