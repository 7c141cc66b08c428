//! The rigid stage: locate the part in the robot frame by registering the
//! prepared scan (source, robot frame) onto the CAD's reference cloud
//! (target, part frame). Global FPFH + RANSAC first (optional), then local
//! registration coarse to fine with a robust kernel, so flash, which has no
//! CAD counterpart, does not pull the fit.

use crate::planner::algorithms::global::{self, GlobalResult, RansacParams};
use crate::planner::algorithms::prepared::Prepared;
use crate::planner::algorithms::registration::{
    align, better_score, Kernel, LocalParams, RegistrationResult, Source, Target, TARGET_GRID_K,
};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage, Task};
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::geometry::voxel::voxel_downsample;
use crate::planner::model::params::RigidParams;
use serde::Serialize;

/// Global candidates the local registration starts from.
const CANDIDATES: usize = 4;
/// Below this fitness of the best local fit, a multi-view scan's largest
/// view is registered globally on its own as well (generated covers: 0.92-0.94
/// with the views stitched, 0.69-0.85 with views misplaced by 2-3 mm).
const VIEW_FALLBACK_FITNESS: f64 = 0.9;

/// The largest view of a multi-view scan, with its normals, when it has at
/// least 1000 points and the scan more than one view.
fn largest_view(scan: &Prepared) -> Option<Prepared> {
    let groups = scan.cloud.view_groups();
    if groups.len() < 2 {
        return None;
    }
    // The largest (the lowest view index among equals).
    let (_, idx) = groups
        .into_iter()
        .max_by_key(|(v, idx)| (idx.len(), std::cmp::Reverse(*v)))?;
    let n = idx.len();
    if n < 1000 {
        return None;
    }
    let normals: Vec<Vec3> = idx.iter().map(|&i| scan.frames.normals[i]).collect();
    Some(Prepared {
        cloud: scan.cloud.select(&idx),
        frames: crate::planner::geometry::normals::LocalFrames {
            normals,
            covariances: Vec::new(),
            curvature: Vec::new(),
            rim_score: Vec::new(),
            degenerate: 0,
        },
        counts: [n, n, n],
    })
}

#[derive(Debug, Clone, Serialize)]
pub struct RigidOutput {
    pub global: Option<GlobalResult>,
    /// Every local pass, coarse to fine (scan -> CAD).
    pub passes: Vec<RegistrationResult>,
    /// The located part: maps CAD (part frame) into the robot frame.
    #[serde(rename = "T_robot_from_part")]
    pub t_robot_from_part: Iso3,
    /// Seconds per step: (name, s).
    pub timings: Vec<(String, f64)>,
    /// The poses the part could be taken for (turned over, near-symmetric
    /// copies), each refined and scored like the located one.
    pub alternatives: Vec<AlternativePose>,
    /// The located pose's fitness on the same footing as the alternatives',
    /// and its margin over the best distinct one (`None`: no distinct
    /// alternative, the CAD is symmetric under every turn tried).
    pub pose_fitness: f64,
    pub pose_margin: Option<f64>,
    /// The scan's points disputed between the pose and its strongest rival
    /// (`None`: no distinct alternative).
    pub pose_evidence: Option<PoseEvidence>,
    /// The alternative that replaced the registration's own result, when
    /// one fitted better.
    pub switched_to: Option<String>,
}

/// A pose the part could be confused with: the located CAD turned by
/// `angle_deg` about one of its principal axes through its centroid, then
/// registered locally.
#[derive(Debug, Clone, Serialize)]
pub struct AlternativePose {
    pub label: String,
    pub fitness: f64,
    pub inlier_rmse_mm: f64,
    /// Share of the CAD's points the turn moves off the CAD (farther than
    /// two voxels): near 0, the turn is a symmetry of the CAD and the two
    /// poses plan the same.
    pub moved_share: f64,
    #[serde(skip)]
    pub pose: Iso3,
}

/// An alternative moves at least this share of the CAD's points farther
/// than [`MOVED_VOXELS`] voxels from the CAD to count as a distinct pose
/// (a symmetry of the CAD moves none: its samples land within a voxel of
/// others).
const DISTINCT_SHARE: f64 = 0.001;
const MOVED_VOXELS: f64 = 1.25;
/// The alternatives are scored on at most this many scan points.
const ALTERNATIVE_POINTS: usize = 2500;
/// How many of the distinct alternatives (the best-fitting as turned) are
/// registered locally before scoring.
const REFINED_ALTERNATIVES: usize = 3;

impl AlternativePose {
    /// Moves enough of the CAD off itself to plan differently.
    pub fn distinct(&self) -> bool {
        self.moved_share >= DISTINCT_SHARE
    }
}

/// The distinct alternatives other than the one the pose switched to.
fn others<'a>(
    alternatives: &'a [AlternativePose],
    switched_to: Option<&'a String>,
) -> impl Iterator<Item = &'a AlternativePose> {
    alternatives
        .iter()
        .filter(move |a| a.distinct() && Some(&a.label) != switched_to)
}

impl RigidOutput {
    /// The best-scoring pose other than the located one's own (the
    /// alternatives' runner-up; the located pose itself when switched).
    pub fn runner_up(&self) -> Option<&AlternativePose> {
        others(&self.alternatives, self.switched_to.as_ref())
            .max_by(|a, b| a.fitness.total_cmp(&b.fitness))
    }

    /// The final local pass.
    pub fn result(&self) -> Option<&RegistrationResult> {
        self.passes.last()
    }
}

/// Global registration of `source` onto `target` (both prepared, with
/// normals): voxel both to `voxel_mm`, FPFH, mutual correspondences, RANSAC.
pub fn global_register(
    source: &Prepared,
    target: &Prepared,
    voxel_mm: f64,
    radius_mm: f64,
    rp: &RansacParams,
    progress: &Progress,
) -> Result<GlobalResult> {
    let down = |p: &Prepared| {
        let mut c = p.cloud.clone();
        c.normals = Some(p.frames.normals.clone());
        voxel_downsample(&c, voxel_mm)
    };
    let (s, t) = (down(source)?, down(target)?);
    let (sn, tn) = (
        s.normals_of("the downsampled scan")?.to_vec(),
        t.normals_of("the downsampled CAD reference")?.to_vec(),
    );
    let (stree, ttree) = (KdTree::new(&s.points), KdTree::new(&t.points));
    progress.report(Task::Global, 0.05, "FPFH");
    let fs = global::fpfh(&s.points, &sn, &stree, radius_mm, 100)?;
    let ft = global::fpfh(&t.points, &tn, &ttree, radius_mm, 100)?;
    progress.check()?;
    let corr = global::feature_correspondences(&fs, &ft, rp.mutual);
    global::ransac(&s.points, &t.points, &corr, &ttree, rp, progress)
}

/// Local registration through a schedule of passes (each starting where the
/// last ended).
pub fn align_schedule(
    source: &Source,
    target: &Target,
    init: &Iso3,
    passes: &[LocalParams],
    progress: &Progress,
) -> Result<Vec<RegistrationResult>> {
    let mut t = *init;
    let mut out = Vec::new();
    for p in passes {
        let r = align(source, target, &t, p, progress)?;
        t = r.t_target_from_source;
        out.push(r);
    }
    Ok(out)
}

/// The rigid stage.
pub fn run(
    scan: &Prepared,
    cad: &Prepared,
    voxel_mm: f64,
    p: &RigidParams,
    seed: u64,
    progress: &Progress,
) -> Result<RigidOutput> {
    let mut timings = Vec::new();
    let t0 = std::time::Instant::now();
    let rp = RansacParams {
        distance_mm: p.ransac_distance_mm,
        max_iterations: p.ransac_max_iterations,
        seed,
        ..Default::default()
    };
    let (global, inits) = if p.global {
        let (g, inits) = global_candidates(scan, cad, p, &rp, progress)?;
        timings.push(("global".to_string(), t0.elapsed().as_secs_f64()));
        (Some(g), inits)
    } else {
        (None, vec![centroid_alignment(scan, cad)])
    };
    let t1 = std::time::Instant::now();
    let tree = KdTree::new(&cad.cloud.points);
    // One grid for every candidate and pass.
    let grid = KnnGrid::new(&cad.cloud.points, TARGET_GRID_K);
    let target = Target {
        points: &cad.cloud.points,
        tree: &tree,
        grid: grid.as_ref(),
        normals: Some(&cad.frames.normals),
        covariances: Some(&cad.frames.covariances),
    };
    let source = Source {
        points: &scan.cloud.points,
        normals: Some(&scan.frames.normals),
        covariances: Some(&scan.frames.covariances),
    };
    let schedule = local_schedule(p, voxel_mm);
    // From each global candidate; the best final fit wins (fitness, then RMSE).
    let mut best: Option<Vec<RegistrationResult>> = None;
    let score = RegistrationResult::score;
    let try_from = |inits: &[Iso3], best: &mut Option<Vec<RegistrationResult>>| -> Result<()> {
        for init in inits {
            let passes = align_schedule(&source, &target, init, &schedule, progress)?;
            let better = best
                .as_ref()
                .is_none_or(|b| better_score(score(&passes), score(b)));
            if better {
                *best = Some(passes);
            }
        }
        Ok(())
    };
    try_from(&inits, &mut best)?;
    // Hypotheses that need no features (issue 22: a part of flat faces and
    // fillets, located turned over from its FPFH): the principal axes
    // aligned, with their flips, each pulled in by a short coarse pass; the
    // best of them is refined like the global candidates.
    let scorer = Scorer::new(scan, ALTERNATIVE_POINTS, voxel_mm);
    if p.global {
        let quick = LocalParams {
            max_iterations: schedule[0].max_iterations.min(15),
            ..schedule[0].clone()
        };
        // On the subsample the alternatives are scored on.
        let sub = scorer.source();
        let mut screened: Option<RegistrationResult> = None;
        for init in global::principal_alignments(&scan.cloud.points, &cad.cloud.points) {
            progress.check()?;
            let r = align(&sub, &target, &init, &quick, progress)?;
            let better = screened.as_ref().is_none_or(|b| {
                better_score((r.fitness, r.inlier_rmse_mm), (b.fitness, b.inlier_rmse_mm))
            });
            if better {
                screened = Some(r);
            }
        }
        // Refined only where it is another pose than the best so far.
        let current = best
            .as_ref()
            .and_then(|b| b.last())
            .map(|r| r.t_target_from_source);
        if let Some(r) = screened {
            let other = current.is_none_or(|c| {
                let d = c.inverse() * r.t_target_from_source;
                d.rotation.angle().to_degrees() > 5.0
                    || d.translation.vector.norm() > 5.0 * voxel_mm
            });
            if other {
                try_from(&[r.t_target_from_source], &mut best)?;
            }
        }
    }
    // Views stitched with errors of millimetres double the surfaces where
    // they overlap, and the whole scan's features there match nothing: the
    // global candidates can all be wrong (a cover turned over). One view
    // alone has no stitching error in it, so where the best fit is poor the
    // largest view's own global registration adds its candidates.
    let poor = best
        .as_ref()
        .is_none_or(|b| score(b).0 < VIEW_FALLBACK_FITNESS);
    if p.global && poor {
        if let Some(view) = largest_view(scan) {
            progress.report(Stage::Rigid, 0.5, "global registration of the largest view");
            let g = global_register(
                &view,
                cad,
                p.global_voxel_mm,
                p.fpfh_radius_mm,
                &rp,
                progress,
            )?;
            let more: Vec<Iso3> = g.candidates.iter().take(CANDIDATES).map(|c| c.0).collect();
            try_from(&more, &mut best)?;
        }
    }
    let mut passes = best.unwrap_or_default();
    timings.push(("local".to_string(), t1.elapsed().as_secs_f64()));
    let t2 = std::time::Instant::now();
    progress.report(
        Stage::Rigid,
        0.8,
        "scoring the turned-over and near-symmetric poses",
    );
    let located = passes.last().map_or(inits[0], |r| r.t_target_from_source);
    let alt = alternatives(
        cad,
        &target,
        &schedule[0],
        &located,
        scorer,
        voxel_mm,
        progress,
    )?;
    // The pose against its rivals, point by point on a denser subsample:
    // the scan points one pose explains and the other does not. Both
    // explain the surface the CAD shares with its turned copy; what decides
    // is the disputed rest (a notch, a boss, a chamfer), not the share of
    // the whole scan, which the flash and the shared surface dilute.
    let dense = Scorer::new(scan, EVIDENCE_POINTS, voxel_mm);
    let evidence_of = |pose: &Iso3, rival: &Iso3, label: &str| {
        dense.evidence(&target, &cad.frames.normals, pose, rival, label)
    };
    // An alternative that the scan clearly prefers is the part's pose:
    // refined on the whole scan, it replaces the registration's own. A
    // slight preference does not switch (on ADIS 16480 a wrong turn won
    // 107 to 54 disputed points; on a lidar scan a right one 189 to 104):
    // the plan checks refuse such a pose as ambiguous.
    let mut switched_to = None;
    let mut pose_fitness = alt.located_fitness;
    let best_alt = alt
        .alternatives
        .iter()
        .filter(|a| a.distinct())
        .max_by(|a, b| a.fitness.total_cmp(&b.fitness));
    if let Some(a) = best_alt.filter(|a| a.fitness > alt.located_fitness) {
        let refined = align_schedule(&source, &target, &a.pose, &schedule, progress)?;
        if let Some(last) = refined.last() {
            let t = last.t_target_from_source;
            let e = evidence_of(&t, &located, "the registration's own pose");
            if e.share() >= SWITCH_SHARE && e.net() >= SWITCH_NET {
                switched_to = Some(a.label.clone());
                pose_fitness = alt.scorer.explained(&target, &cad.frames.normals, &t);
                passes = refined;
            }
        }
    }
    timings.push(("alternatives".to_string(), t2.elapsed().as_secs_f64()));
    let t_part_from_robot = passes.last().map_or(inits[0], |r| r.t_target_from_source);
    let mut best_other = others(&alt.alternatives, switched_to.as_ref())
        .map(|a| a.fitness)
        .fold(f64::NEG_INFINITY, f64::max);
    if switched_to.is_some() {
        best_other = best_other.max(alt.located_fitness);
    }
    // The weakest evidence against the refined rivals (and, when switched,
    // the registration's own pose).
    let mut rivals: Vec<(String, Iso3)> = others(&alt.alternatives, switched_to.as_ref())
        .filter(|a| a.inlier_rmse_mm.is_finite())
        .map(|a| (a.label.clone(), a.pose))
        .collect();
    if switched_to.is_some() {
        rivals.push(("the registration's own pose".into(), located));
    }
    let pose_evidence = rivals
        .iter()
        .map(|(label, r)| evidence_of(&t_part_from_robot, r, label))
        .min_by(|a, b| {
            a.share()
                .total_cmp(&b.share())
                .then(a.net().total_cmp(&b.net()))
        });
    Ok(RigidOutput {
        global,
        passes,
        t_robot_from_part: t_part_from_robot.inverse(),
        timings,
        pose_margin: best_other.is_finite().then_some(pose_fitness - best_other),
        pose_fitness,
        pose_evidence,
        alternatives: alt.alternatives,
        switched_to,
    })
}

/// The scan points the pose and its rival are compared on (at most).
const EVIDENCE_POINTS: usize = 20_000;
/// An alternative replaces the located pose when it explains at least this
/// share of the points the two dispute, and this share of the whole
/// subsample more than the located pose (the plan checks' defaults).
const SWITCH_SHARE: f64 = 0.75;
const SWITCH_NET: f64 = 0.005;

/// What the scan says between the pose and its strongest rival: of the
/// subsample's points, those the pose explains and the rival does not, and
/// the reverse.
#[derive(Debug, Clone, Serialize)]
pub struct PoseEvidence {
    pub rival: String,
    pub points: usize,
    pub pose_only: usize,
    pub rival_only: usize,
    /// The rival pose (scan -> CAD, as `RegistrationResult`), for the app
    /// to show beside the located one.
    #[serde(skip)]
    pub rival_pose: Iso3,
}

impl PoseEvidence {
    /// Share of the disputed points the pose explains (0.5 when none is
    /// disputed: nothing tells the two apart).
    pub fn share(&self) -> f64 {
        let d = self.pose_only + self.rival_only;
        if d == 0 {
            0.5
        } else {
            self.pose_only as f64 / d as f64
        }
    }

    /// How much more of the subsample the pose explains than the rival.
    pub fn net(&self) -> f64 {
        (self.pose_only as f64 - self.rival_only as f64) / self.points.max(1) as f64
    }
}

/// The alternatives and the located pose's score on their footing.
struct Alternatives {
    located_fitness: f64,
    alternatives: Vec<AlternativePose>,
    scorer: Scorer,
}

/// Scores a pose by the share of a scan subsample it explains.
struct Scorer {
    points: Vec<Point3>,
    normals: Vec<Vec3>,
    /// The points' covariances, where the scan has them (GICP).
    covariances: Vec<nalgebra::Matrix3<f64>>,
    cap_mm: f64,
    cos: f64,
}

impl Scorer {
    /// An even subsample of at most `count` of the scan's points.
    fn new(scan: &Prepared, count: usize, voxel_mm: f64) -> Self {
        let n = scan.cloud.len();
        let stride = n.div_ceil(count).max(1);
        let idx: Vec<usize> = (0..n).step_by(stride).collect();
        let covariances = if scan.frames.covariances.len() == n {
            idx.iter().map(|&i| scan.frames.covariances[i]).collect()
        } else {
            Vec::new()
        };
        Scorer {
            points: idx.iter().map(|&i| scan.cloud.points[i]).collect(),
            normals: idx.iter().map(|&i| scan.frames.normals[i]).collect(),
            covariances,
            cap_mm: (EXPLAINED_VOXELS * voxel_mm).max(EXPLAINED_MIN_MM),
            cos: EXPLAINED_ANGLE_DEG.to_radians().cos(),
        }
    }

    /// The subsample as a registration source.
    fn source(&self) -> Source<'_> {
        Source {
            points: &self.points,
            normals: Some(&self.normals),
            covariances: (!self.covariances.is_empty()).then_some(&self.covariances[..]),
        }
    }

    /// Whether point `k` is explained at `pose`.
    fn hit(&self, target: &Target, cad_normals: &[Vec3], pose: &Iso3, k: usize) -> bool {
        let (p, n) = (&self.points[k], &self.normals[k]);
        target
            .tree
            .nearest_within(&(pose * p), self.cap_mm)
            .is_some_and(|nb| {
                cad_normals
                    .get(nb.index)
                    .is_none_or(|m| (pose.rotation * n).dot(m).abs() >= self.cos)
            })
    }

    /// The points explained at `pose` and not at `rival`, and the reverse.
    fn evidence(
        &self,
        target: &Target,
        cad_normals: &[Vec3],
        pose: &Iso3,
        rival: &Iso3,
        label: &str,
    ) -> PoseEvidence {
        let (mut pose_only, mut rival_only) = (0, 0);
        for k in 0..self.points.len() {
            match (
                self.hit(target, cad_normals, pose, k),
                self.hit(target, cad_normals, rival, k),
            ) {
                (true, false) => pose_only += 1,
                (false, true) => rival_only += 1,
                _ => {}
            }
        }
        PoseEvidence {
            rival: label.to_string(),
            points: self.points.len(),
            pose_only,
            rival_only,
            rival_pose: *rival,
        }
    }

    /// Share of the points with a CAD point within `cap_mm` at `pose` whose
    /// normal agrees (where the CAD has normals).
    fn explained(&self, target: &Target, cad_normals: &[Vec3], pose: &Iso3) -> f64 {
        let hit = (0..self.points.len())
            .filter(|&k| self.hit(target, cad_normals, pose, k))
            .count();
        hit as f64 / self.points.len().max(1) as f64
    }
}

/// A scan point is explained by a pose when a CAD point lies within this
/// many voxels of it (at least [`EXPLAINED_MIN_MM`]) ...
const EXPLAINED_VOXELS: f64 = 3.0;
const EXPLAINED_MIN_MM: f64 = 1.5;
/// ... with its normal within this angle of the scan point's (either
/// sign: scan normals need not be oriented).
const EXPLAINED_ANGLE_DEG: f64 = 30.0;

/// Turns the located CAD by 90°, 120°, 180°, 240° and 270° about each of
/// its principal axes (through its centroid), registers the distinct turns
/// that fit best as turned locally (the coarse pass, on a subsample of the
/// scan) and scores each, and the located pose refined the same way, by the
/// share of the subsample it explains (a CAD point near with its normal
/// agreeing: stricter than the registration's fitness, which a turned-over
/// pose of a flat part nearly matches). A turn that moves almost none of
/// the CAD off itself is a symmetry: kept, marked by its small
/// `moved_share`.
fn alternatives(
    cad: &Prepared,
    target: &Target,
    coarse: &LocalParams,
    located: &Iso3,
    scorer: Scorer,
    voxel_mm: f64,
    progress: &Progress,
) -> Result<Alternatives> {
    let source = scorer.source();
    let lp = LocalParams {
        max_iterations: coarse.max_iterations.min(15),
        ..coarse.clone()
    };
    let explained = |pose: &Iso3| scorer.explained(target, &cad.frames.normals, pose);
    let refined = align(&source, target, located, &lp, progress)?;
    let located_fitness = explained(&refined.t_target_from_source).max(explained(located));
    let (c, axes) = principal_axes(&cad.cloud.points);
    let mut out = Vec::new();
    let sample_stride = cad.cloud.len().div_ceil(6000).max(1);
    for (k, axis) in axes.iter().enumerate() {
        for deg in [90.0f64, 120.0, 180.0, 240.0, 270.0] {
            progress.check()?;
            let r = Iso3::from_parts(
                nalgebra::Translation3::from(c.coords),
                nalgebra::UnitQuaternion::from_axis_angle(axis, deg.to_radians()),
            ) * Iso3::from_parts(
                nalgebra::Translation3::from(-c.coords),
                nalgebra::UnitQuaternion::identity(),
            );
            let (mut moved, mut all) = (0usize, 0usize);
            for p in cad.cloud.points.iter().step_by(sample_stride) {
                all += 1;
                if target
                    .tree
                    .nearest_within(&(r * p), MOVED_VOXELS * voxel_mm)
                    .is_none()
                {
                    moved += 1;
                }
            }
            // The located scan turned about the CAD's centroid (the turns
            // come in inverse pairs, so turning the CAD instead is the same set).
            let init = r.inverse() * located;
            out.push(AlternativePose {
                label: format!("{deg:.0}° about principal axis {}", k + 1),
                fitness: explained(&init),
                inlier_rmse_mm: f64::NAN,
                moved_share: moved as f64 / all.max(1) as f64,
                pose: init,
            });
        }
    }
    // The distinct ones that fit best as turned are registered and scored
    // like the located pose.
    let mut order: Vec<usize> = (0..out.len()).filter(|&i| out[i].distinct()).collect();
    order.sort_by(|&a, &b| out[b].fitness.total_cmp(&out[a].fitness));
    for &i in order.iter().take(REFINED_ALTERNATIVES) {
        progress.check()?;
        let res = align(&source, target, &out[i].pose, &lp, progress)?;
        out[i].fitness = out[i].fitness.max(explained(&res.t_target_from_source));
        out[i].inlier_rmse_mm = res.inlier_rmse_mm;
        out[i].pose = res.t_target_from_source;
    }
    Ok(Alternatives {
        located_fitness,
        alternatives: out,
        scorer,
    })
}

/// Centroid and principal axes (unit, largest spread first) of `points`.
fn principal_axes(points: &[Point3]) -> (Point3, [nalgebra::Unit<Vec3>; 3]) {
    let (c, cov) = crate::planner::geometry::math::centroid_and_covariance(points);
    let eig = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let axis = |i: usize| {
        nalgebra::Unit::try_new(eig.eigenvectors.column(order[i]).into_owned(), 1e-12)
            .unwrap_or_else(|| nalgebra::Unit::new_normalize(Vec3::new(0.0, 0.0, 1.0)))
    };
    (c, [axis(0), axis(1), axis(2)])
}

/// One global registration per scale (voxel, radius and inlier distance
/// multiplied): the best scale's result and the candidates of all scales,
/// which are all tried locally.
fn global_candidates(
    scan: &Prepared,
    cad: &Prepared,
    p: &RigidParams,
    rp: &RansacParams,
    progress: &Progress,
) -> Result<(GlobalResult, Vec<Iso3>)> {
    let scales = if p.global_scales.is_empty() {
        vec![1.0]
    } else {
        p.global_scales.clone()
    };
    let mut best: Option<GlobalResult> = None;
    let mut inits: Vec<Iso3> = Vec::new();
    for s in &scales {
        let rps = RansacParams {
            distance_mm: rp.distance_mm * s,
            ..rp.clone()
        };
        let g = global_register(
            scan,
            cad,
            p.global_voxel_mm * s,
            p.fpfh_radius_mm * s,
            &rps,
            progress,
        )?;
        inits.extend(g.candidates.iter().take(CANDIDATES).map(|c| c.0));
        if best.as_ref().is_none_or(|b| g.fitness > b.fitness) {
            best = Some(g);
        }
    }
    let g = best.ok_or_else(|| Error::invalid("no global registration scale given"))?;
    Ok((g, inits))
}

/// Without global registration the local one starts from the centroids'
/// alignment.
fn centroid_alignment(scan: &Prepared, cad: &Prepared) -> Iso3 {
    let c = |pts: &[Point3]| {
        pts.iter().fold(Vec3::zeros(), |a, q| a + q.coords) / pts.len().max(1) as f64
    };
    Iso3::from_parts(
        nalgebra::Translation3::from(c(&cad.cloud.points) - c(&scan.cloud.points)),
        nalgebra::UnitQuaternion::identity(),
    )
}

/// The local passes: the coarse one, and a tighter one where
/// `fine_correspondence_mm` asks (at least 1.5 voxels).
fn local_schedule(p: &RigidParams, voxel_mm: f64) -> Vec<LocalParams> {
    let kernel = if p.tukey_mm > 0.0 {
        Kernel::Tukey { c: p.tukey_mm }
    } else {
        Kernel::None
    };
    let coarse = LocalParams {
        cost: p.method,
        kernel,
        trim_fraction: p.trim_fraction,
        max_correspondence_mm: p.max_correspondence_mm,
        max_iterations: p.max_iterations,
        relative_tolerance: 1e-6,
        max_normal_angle_deg: p.max_normal_angle_deg,
    };
    let mut schedule = vec![coarse.clone()];
    if p.fine_correspondence_mm > 0.0 {
        let d = p.fine_correspondence_mm.max(1.5 * voxel_mm);
        let kernel = if p.tukey_mm > 0.0 {
            Kernel::Tukey {
                c: p.tukey_mm.min(d),
            }
        } else {
            Kernel::None
        };
        schedule.push(LocalParams {
            max_correspondence_mm: d,
            kernel,
            ..coarse
        });
    }
    schedule
}
