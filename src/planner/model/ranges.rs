//! The ranges of the parameters whose stages have no check of their own
//! (prep, rigid, segment, deform, variants), checked when the job loads,
//! before any file is read: a NaN, a negative length, a zero count or a
//! count that would run for hours (10^12 RANSAC iterations) is named with
//! its full key, its value and the range, instead of failing or hanging
//! deep inside a stage. The other stages' ranges are their own
//! `validate` functions; `pipeline::check_params` runs them all. Where a
//! parameter's documentation gives 0 a meaning (off, none, automatic), 0
//! is in its range.

use crate::planner::core::progress::Stage;
use crate::planner::model::params::{
    DeformParams, Params, PrepParams, RigidParams, SegmentParams, VariantParams,
};

/// A failed range: the stage the parameter belongs to and the message.
pub type Refusal = (Stage, String);

/// Collects the first value out of its range for one stage.
struct Ranges {
    stage: Stage,
    prefix: &'static str,
    first: Option<String>,
}

impl Ranges {
    fn new(stage: Stage, prefix: &'static str) -> Self {
        Ranges {
            stage,
            prefix,
            first: None,
        }
    }

    fn fail(&mut self, name: &str, v: impl std::fmt::Display, range: &str) {
        if self.first.is_none() {
            self.first = Some(format!(
                "params.{}.{name} = {v}: must be {range}",
                self.prefix
            ));
        }
    }

    /// A length or factor that must be finite and > 0.
    fn positive(&mut self, name: &str, v: f64) -> &mut Self {
        if !(v.is_finite() && v > 0.0) {
            self.fail(name, v, "a finite number > 0");
        }
        self
    }

    /// Finite and >= 0 (0 turns the feature off or means "automatic").
    fn non_negative(&mut self, name: &str, v: f64) -> &mut Self {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(name, v, "a finite number >= 0");
        }
        self
    }

    /// Finite, any sign.
    fn finite(&mut self, name: &str, v: f64) -> &mut Self {
        if !v.is_finite() {
            self.fail(name, v, "a finite number");
        }
        self
    }

    /// In (lo, hi].
    fn within(&mut self, name: &str, v: f64, lo: f64, hi: f64) -> &mut Self {
        if !(v.is_finite() && v > lo && v <= hi) {
            self.fail(name, v, &format!("in ({lo}, {hi}]"));
        }
        self
    }

    /// A count in [lo, hi]: above `hi` a stage runs for hours or holds
    /// gigabytes for no gain.
    fn count(&mut self, name: &str, n: usize, lo: usize, hi: usize) -> &mut Self {
        if !(lo..=hi).contains(&n) {
            self.fail(name, n, &format!("a whole number from {lo} to {hi}"));
        }
        self
    }

    fn done(&mut self) -> Result<(), Refusal> {
        match self.first.take() {
            Some(m) => Err((self.stage, m)),
            None => Ok(()),
        }
    }
}

/// Neighbour counts: k-nearest queries of this many per point.
const MAX_K: usize = 200;
/// Iterations of a local solver (ICP, NICP): each is a full pass.
const MAX_ITERATIONS: usize = 10_000;

fn prep(p: &PrepParams) -> Result<(), Refusal> {
    Ranges::new(Stage::Prep, "prep")
        .positive("voxel_mm", p.voxel_mm)
        .count("outlier_k", p.outlier_k, 0, MAX_K)
        .positive("outlier_std", p.outlier_std)
        .count("normal_k", p.normal_k, 3, MAX_K)
        .positive(
            "stitch_max_correspondence_mm",
            p.stitch_max_correspondence_mm,
        )
        .positive("cad_spacing_mm", p.cad_spacing_mm)
        .done()
}

fn rigid(p: &RigidParams) -> Result<(), Refusal> {
    let mut r = Ranges::new(Stage::Rigid, "rigid");
    r.count("max_iterations", p.max_iterations, 1, MAX_ITERATIONS)
        .positive("max_correspondence_mm", p.max_correspondence_mm)
        .non_negative("fine_correspondence_mm", p.fine_correspondence_mm)
        .non_negative("tukey_mm", p.tukey_mm)
        .within("trim_fraction", p.trim_fraction, 0.0, 1.0)
        .non_negative("max_normal_angle_deg", p.max_normal_angle_deg)
        .within("max_normal_angle_deg", p.max_normal_angle_deg, -1.0, 180.0)
        .positive("global_voxel_mm", p.global_voxel_mm)
        .positive("fpfh_radius_mm", p.fpfh_radius_mm)
        .positive("ransac_distance_mm", p.ransac_distance_mm)
        // 10^7 hypotheses take minutes on a part; more is a hang.
        .count(
            "ransac_max_iterations",
            p.ransac_max_iterations,
            1,
            10_000_000,
        )
        .count("ransac_restarts", p.ransac_restarts, 1, 100)
        .count("global_scales (how many)", p.global_scales.len(), 0, 16);
    for (i, s) in p.global_scales.iter().enumerate() {
        r.within(&format!("global_scales[{i}]"), *s, 0.0, 100.0);
    }
    r.done()
}

fn segment(p: &SegmentParams) -> Result<(), Refusal> {
    let mut r = Ranges::new(Stage::Segment, "segment");
    r.positive("band_half_width_mm", p.band_half_width_mm)
        .non_negative("w1", p.w1)
        .non_negative("w2", p.w2)
        .finite("b_thr", p.b_thr)
        .positive("max_correspondence_mm", p.max_correspondence_mm)
        .count("rounds", p.rounds, 1, 100)
        .count("normal_k", p.normal_k, 3, MAX_K);
    if p.w1 == 0.0 && p.w2 == 0.0 {
        r.fail(
            "w1 and w2",
            "0",
            "not both 0 (the burr criterion would be 0 everywhere)",
        );
    }
    r.done()
}

fn deform(p: &DeformParams) -> Result<(), Refusal> {
    Ranges::new(Stage::Deform, "deform")
        .positive("template_spacing_mm", p.template_spacing_mm)
        .count("graph_k", p.graph_k, 1, 64)
        .non_negative("alpha", p.alpha)
        .non_negative("beta_start", p.beta_start)
        .non_negative("beta_end", p.beta_end)
        .count("stiffness_steps", p.stiffness_steps, 1, 100)
        .non_negative("epsilon_mm", p.epsilon_mm)
        .count("max_iterations", p.max_iterations, 1, MAX_ITERATIONS)
        .non_negative("point_to_point", p.point_to_point)
        .positive("max_correspondence_mm", p.max_correspondence_mm)
        .within("max_normal_angle_deg", p.max_normal_angle_deg, 0.0, 180.0)
        .non_negative("max_tangential_mm", p.max_tangential_mm)
        .count("field_k", p.field_k, 1, 64)
        .done()
}

fn variants(p: &VariantParams) -> Result<(), Refusal> {
    Ranges::new(Stage::Deform, "variants")
        .non_negative("influence_threshold_mm", p.influence_threshold_mm)
        .count("max_variants", p.max_variants, 1, 100_000)
        .positive("reference_spacing_mm", p.reference_spacing_mm)
        .count("match_points", p.match_points, 10, 10_000_000)
        .count("max_iterations", p.max_iterations, 1, MAX_ITERATIONS)
        .positive("max_correspondence_mm", p.max_correspondence_mm)
        .positive("score_truncation_mm", p.score_truncation_mm)
        .non_negative("within_mm", p.within_mm)
        .done()
}

/// The first parameter of prep, rigid, segment, deform or variants out of
/// its range, in stage order.
pub fn check(p: &Params) -> Result<(), Refusal> {
    prep(&p.prep)?;
    rigid(&p.rigid)?;
    segment(&p.segment)?;
    deform(&p.deform)?;
    variants(&p.variants)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass_and_each_bad_value_is_named_with_its_key() {
        assert_eq!(check(&Params::default()), Ok(()));
        type Case = (fn(&mut Params), Stage, &'static str);
        let cases: [Case; 8] = [
            (
                |p| p.prep.voxel_mm = f64::NAN,
                Stage::Prep,
                "params.prep.voxel_mm = NaN",
            ),
            (
                |p| p.prep.normal_k = 0,
                Stage::Prep,
                "params.prep.normal_k = 0",
            ),
            (
                |p| p.rigid.ransac_max_iterations = 1_000_000_000_000,
                Stage::Rigid,
                "ransac_max_iterations = 1000000000000",
            ),
            (
                |p| p.rigid.global_scales = vec![1.0; 40],
                Stage::Rigid,
                "global_scales (how many) = 40",
            ),
            (|p| p.rigid.trim_fraction = 0.0, Stage::Rigid, "in (0, 1]"),
            (
                |p| p.segment.band_half_width_mm = -3.0,
                Stage::Segment,
                "band_half_width_mm = -3",
            ),
            (
                |p| p.deform.graph_k = 0,
                Stage::Deform,
                "params.deform.graph_k = 0",
            ),
            (
                |p| p.variants.score_truncation_mm = 0.0,
                Stage::Deform,
                "score_truncation_mm = 0",
            ),
        ];
        for (edit, stage, text) in cases {
            let mut p = Params::default();
            edit(&mut p);
            let (s, m) = check(&p).unwrap_err();
            assert_eq!(s, stage, "{m}");
            assert!(m.contains(text) && m.contains("must be"), "{m}");
        }
    }
}
