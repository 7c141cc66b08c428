//! A check's value, its threshold, its verdict: pass, marginal (passed with
//! less than 10 % of the threshold to spare) or fail, with the targets it
//! concerns.

use crate::planner::algorithms::scan_wall;
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::model::remedy::{Action, Remedy};
use crate::planner::stages::segment::SegmentOutput;
use serde::Serialize;

/// What a measurement on the scan may be off by: twice the scan's measured
/// scatter (overlapping views misplaced by their stitching widen it too),
/// mm. A check that reads the scan against a limit shows conformance only
/// with this to spare (ISO 14253-1's decision rule), so its limit is the
/// spec less this.
pub(crate) fn scan_uncertainty_mm(seg: &SegmentOutput) -> f64 {
    2.0 * seg.sampling.map_or(0.0, |s| s.noise_mm)
}

/// Where the scan's uncertainty `u_mm` leaves nothing of a limit `spec_mm`
/// read on it: the cause, true of that scan, in words (None where it leaves
/// some). No plan on such a scan can be shown to conform; a finer one can.
pub(crate) fn scan_cannot_show(spec_mm: f64, u_mm: f64) -> Option<String> {
    (u_mm >= spec_mm).then(|| {
        format!(
            "this scan cannot show it: its uncertainty {u_mm:.2} mm (twice its measured scatter) is not less than the {spec_mm} mm to be shown; a scan whose scatter is under {:.2} mm could",
            spec_mm / 2.0
        )
    })
}

/// Where the scan's uncertainty leaves nothing of `spec_mm` to show a
/// failed check `c` by ([`scan_cannot_show`]): the operator's remedy, a
/// finer scan.
pub(crate) fn rescan_remedy(c: Check, seg: &SegmentOutput, spec_mm: f64) -> Check {
    let u = scan_uncertainty_mm(seg);
    if !c.failed() || scan_cannot_show(spec_mm, u).is_none() {
        return c;
    }
    c.remedy(
        Action::Operator,
        format!(
            "scan the part again with a scatter under {:.2} mm (this scan's is {:.2} mm): twice it must be less than the {spec_mm} mm the check reads",
            spec_mm / 2.0,
            u / 2.0
        ),
    )
}

/// A check's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Pass,
    /// Passed, with less than 10 % of the threshold to spare.
    Marginal,
    Fail,
}

/// One check of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// `group.name`, e.g. `localisation.fitness`.
    pub id: String,
    /// What it checks, in words.
    pub what: String,
    pub value: f64,
    /// `>=` or `<=`: how `value` must compare with `limit`.
    pub rule: String,
    pub limit: f64,
    pub unit: String,
    pub verdict: Verdict,
    /// Why, where, what to do.
    pub detail: String,
    /// Targets (0-based, path order) it concerns, at most 200.
    pub targets: Vec<usize>,
    /// The ways forward where it fails ([`Remedy`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub remedies: Vec<Remedy>,
}

impl Check {
    pub(crate) fn new(
        id: &str,
        what: &str,
        value: f64,
        rule: &str,
        limit: f64,
        unit: &str,
    ) -> Check {
        let ok = if rule == ">=" {
            value >= limit
        } else {
            value <= limit
        };
        let spare = if rule == ">=" {
            value - limit
        } else {
            limit - value
        };
        let verdict = if !value.is_finite() || !ok {
            Verdict::Fail
        } else if spare < 0.1 * limit.abs() {
            Verdict::Marginal
        } else {
            Verdict::Pass
        };
        Check {
            id: id.into(),
            what: what.into(),
            value,
            rule: rule.into(),
            limit,
            unit: unit.into(),
            verdict,
            detail: String::new(),
            targets: Vec::new(),
            remedies: Vec::new(),
        }
    }

    pub(crate) fn detail(mut self, d: impl Into<String>) -> Check {
        self.detail = d.into();
        self
    }

    pub(crate) fn targets(mut self, t: impl IntoIterator<Item = usize>) -> Check {
        self.targets = t.into_iter().take(200).collect();
        self
    }

    /// A way forward, for the operator or a change to the job.
    /// [`Check::remedy`] from a pair.
    pub(crate) fn remedy_of(self, (action, words): (Action, String)) -> Check {
        self.remedy(action, words)
    }

    pub(crate) fn remedy(mut self, action: Action, words: impl Into<String>) -> Check {
        self.remedies.push(Remedy {
            check: self.id.clone(),
            action,
            words: words.into(),
        });
        self
    }

    pub fn failed(&self) -> bool {
        self.verdict == Verdict::Fail
    }

    /// One line: verdict, what, value against the limit, detail.
    pub fn line(&self) -> String {
        let v = match self.verdict {
            Verdict::Pass => "pass",
            Verdict::Marginal => "MARGINAL",
            Verdict::Fail => "FAIL",
        };
        let mut s = format!(
            "[{v}] {}: {} {:.3} {} (must be {} {:.3} {})",
            self.id, self.what, self.value, self.unit, self.rule, self.limit, self.unit
        );
        if !self.detail.is_empty() {
            s += &format!(": {}", self.detail);
        }
        s
    }
}

/// The scan's non-burr points at full resolution clear of the flash's
/// root ([`wall_scan`]) within `reach` of the footprints of `tcp` across
/// `axis`.
pub fn wall_scan_near(seg: &SegmentOutput, tcp: &[Point3], axis: &Vec3, reach: f64) -> Vec<Point3> {
    scan_wall::near(&wall_scan(seg), tcp, axis, reach)
}

/// The scan's non-burr points at full resolution clear of the flash's root
/// ([`scan_wall::wall_scan`]).
pub fn wall_scan(seg: &SegmentOutput) -> Vec<Point3> {
    scan_wall::wall_scan(
        &seg.part.scan,
        &seg.burr_indices,
        seg.view_fit.as_deref(),
        &seg.plane,
    )
}
