//! The rigid stage: locate the part in the robot frame by registering the
//! prepared scan (source, robot frame) onto the CAD's reference cloud
//! (target, part frame). Global FPFH + RANSAC first (optional), then local
//! registration coarse to fine with a robust kernel, so flash, which has no
//! CAD counterpart, does not pull the fit; then the poses the part could be
//! confused with, scored, and the decision between them. The parts are in
//! `algorithms/localise`.

use crate::planner::algorithms::global::{GlobalResult, RansacParams};
use crate::planner::algorithms::localise::alternatives::{self, ALTERNATIVE_POINTS};
use crate::planner::algorithms::localise::candidates::{self, VIEW_FALLBACK_FITNESS};
use crate::planner::algorithms::localise::decide::{self, EVIDENCE_POINTS};
use crate::planner::algorithms::localise::local::{self, BestFit};
use crate::planner::algorithms::localise::pairs::{self, PairFit};
use crate::planner::algorithms::localise::score::Scorer;
use crate::planner::algorithms::prepared::Prepared;
use crate::planner::algorithms::registration::{
    LocalParams, RegistrationResult, Target, TARGET_GRID_K,
};
use crate::planner::core::error::Result;
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::math::Iso3;
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::params::RigidParams;
use serde::Serialize;

pub use crate::planner::algorithms::localise::alternatives::AlternativePose;
pub use crate::planner::algorithms::localise::score::PoseEvidence;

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
    /// The operator's choice of pose (`params.rigid.choose_pose`), where
    /// one was made, or the alignment by point pairs.
    pub chosen: Option<String>,
    /// Where the operator aligned the part by point pairs: the pairs' fit
    /// as clicked and under the refined pose.
    pub point_pairs: Option<PairFit>,
}

impl RigidOutput {
    /// The best-scoring pose other than the located one's own (the
    /// alternatives' runner-up; the located pose itself when switched).
    pub fn runner_up(&self) -> Option<&AlternativePose> {
        alternatives::others(&self.alternatives, self.switched_to.as_ref())
            .max_by(|a, b| a.fitness.total_cmp(&b.fitness))
    }

    /// The pose evidence the deform stage weighs again: none where the
    /// operator chose the pose.
    pub fn evidence_to_weigh(&self) -> Option<&PoseEvidence> {
        self.pose_evidence
            .as_ref()
            .filter(|_| self.chosen.is_none())
    }

    /// The final local pass.
    pub fn result(&self) -> Option<&RegistrationResult> {
        self.passes.last()
    }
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
    let (global, inits, clicked) = first_starts(scan, cad, p, &rp, progress)?;
    if global.is_some() || clicked.is_some() {
        let what = if clicked.is_some() {
            "point pairs"
        } else {
            "global"
        };
        timings.push((what.to_string(), t0.elapsed().as_secs_f64()));
    }
    let t1 = std::time::Instant::now();
    let tree = KdTree::new(&cad.cloud.points);
    // One grid for every candidate and pass.
    let grid = KnnGrid::new(&cad.cloud.points, TARGET_GRID_K);
    let (target, source) = (cad.as_target(&tree, grid.as_ref()), scan.as_source());
    let schedule = local::local_schedule(p, voxel_mm);
    // From each candidate; the best final fit wins (fitness, then RMSE).
    let mut best = BestFit::new(&source, &target, &schedule, progress);
    best.try_from(&inits)?;
    let scorer = Scorer::new(scan, ALTERNATIVE_POINTS, voxel_mm);
    if p.global && clicked.is_none() {
        let starts = Starts {
            scan,
            cad,
            p,
            rp: &rp,
            voxel_mm,
            progress,
        };
        starts.more(&mut best, &scorer, &target, &schedule[0])?;
    }
    let passes = best.passes.unwrap_or_default();
    timings.push(("local".to_string(), t1.elapsed().as_secs_f64()));
    let t2 = std::time::Instant::now();
    progress.report(
        Stage::Rigid,
        0.8,
        "scoring the turned-over and near-symmetric poses",
    );
    let located = passes.last().map_or(inits[0], |r| r.t_target_from_source);
    let alt = alternatives::alternatives(
        cad,
        &target,
        &schedule[0],
        &located,
        scorer,
        voxel_mm,
        progress,
    )?;
    let dense = Scorer::new(scan, EVIDENCE_POINTS, voxel_mm);
    let normals = &cad.frames.normals;
    let choose = clicked.map_or(p.choose_pose.as_str(), |_| decide::LOCATED);
    let d = decide::switch(
        &source, &target, normals, &schedule, &alt, &dense, &located, passes, choose, progress,
    )?;
    timings.push(("alternatives".to_string(), t2.elapsed().as_secs_f64()));
    let t_part_from_robot = d.passes.last().map_or(inits[0], |r| r.t_target_from_source);
    let (point_pairs, chosen) = operators_word(p, clicked, &t_part_from_robot)?;
    let (pose_margin, pose_evidence) = decide::verdict(
        &target,
        normals,
        &alt,
        &dense,
        &d,
        &t_part_from_robot,
        &located,
    );
    Ok(RigidOutput {
        global,
        passes: d.passes,
        t_robot_from_part: t_part_from_robot.inverse(),
        timings,
        pose_margin,
        pose_fitness: d.pose_fitness,
        pose_evidence,
        alternatives: alt.alternatives,
        switched_to: d.switched_to,
        chosen,
        point_pairs,
    })
}

/// The operator's word on the pose: the pairs kept by the refined pose
/// (an error where it wandered from them), and the choice's name.
fn operators_word(
    p: &RigidParams,
    clicked: Option<(Iso3, f64)>,
    t_part_from_robot: &Iso3,
) -> Result<(Option<PairFit>, Option<String>)> {
    let fit = clicked
        .map(|(_, rms)| pairs::kept(&p.point_pairs, rms, t_part_from_robot))
        .transpose()?;
    let chosen = match fit {
        Some(f) => Some(format!("aligned by {} point pairs", f.pairs)),
        None => (!p.choose_pose.is_empty()).then(|| p.choose_pose.clone()),
    };
    Ok((fit, chosen))
}

/// The local registration's first starts: the operator's point pairs'
/// fit where the job gives pairs (the one start; with the pairs' own RMS),
/// else the global candidates, else the centroids' alignment.
#[allow(clippy::type_complexity)]
fn first_starts(
    scan: &Prepared,
    cad: &Prepared,
    p: &RigidParams,
    rp: &RansacParams,
    progress: &Progress,
) -> Result<(Option<GlobalResult>, Vec<Iso3>, Option<(Iso3, f64)>)> {
    if !p.point_pairs.is_empty() {
        let (start, rms) = pairs::start(&p.point_pairs)?;
        return Ok((None, vec![start], Some((start, rms))));
    }
    if p.global {
        let (g, inits) = candidates::global_candidates(scan, cad, p, rp, progress)?;
        return Ok((Some(g), inits, None));
    }
    Ok((None, vec![candidates::centroid_alignment(scan, cad)], None))
}

/// What the starts of the local registration are made from.
struct Starts<'a> {
    scan: &'a Prepared,
    cad: &'a Prepared,
    p: &'a RigidParams,
    rp: &'a RansacParams,
    voxel_mm: f64,
    progress: &'a Progress,
}

impl Starts<'_> {
    /// The starts beyond the global candidates, each refined into `best`:
    /// hypotheses that need no features (issue 22: a part of flat faces and
    /// fillets, located turned over from its FPFH), screened on the
    /// subsample the alternatives are scored on (`scorer`); and where the
    /// best fit is poor, the largest view's own candidates.
    fn more(
        &self,
        best: &mut BestFit,
        scorer: &Scorer,
        target: &Target,
        coarse: &LocalParams,
    ) -> Result<()> {
        let (scan, cad, progress) = (self.scan, self.cad, self.progress);
        let sub = scorer.source();
        let axes = candidates::principal_axes_candidate(
            scan,
            cad,
            &sub,
            target,
            coarse,
            best.pose(),
            self.voxel_mm,
            progress,
        )?;
        best.try_from(axes.as_slice())?;
        if best.poorer_than(VIEW_FALLBACK_FITNESS) {
            let more = candidates::largest_view_candidates(scan, cad, self.p, self.rp, progress)?;
            best.try_from(&more)?;
        }
        Ok(())
    }
}
