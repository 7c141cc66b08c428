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

/// The finest scatter a remedy asks of a scanner, mm: under it the scan's
/// measured scatter says more of its sampling than of its noise.
pub(crate) const MIN_SCATTER_MM: f64 = 0.01;

/// The scatter a finer scan must have, mm, for a check read on this scan
/// (its uncertainty `u_mm`) against `spec_mm` less it: where the scan
/// cannot show the spec at all ([`scan_cannot_show`]), half the spec; else
/// where the values it read would pass with an uncertainty up to
/// `passes_with_mm` and this scan's is larger, half that. None where no
/// finer scan would do: the values are past the spec itself, or the
/// scatter asked for is under [`MIN_SCATTER_MM`].
pub(crate) fn finer_scan_mm(spec_mm: f64, u_mm: f64, passes_with_mm: f64) -> Option<f64> {
    let need = if u_mm >= spec_mm {
        spec_mm
    } else {
        passes_with_mm.min(spec_mm)
    };
    (need.is_finite() && need < u_mm && need / 2.0 >= MIN_SCATTER_MM).then_some(need / 2.0)
}

/// For a check that allows a share `max_share` of `sorted` (the values
/// read, ascending) over the spec less the uncertainty: the largest
/// uncertainty with which they would pass, `spec_mm` less the largest
/// value that must lie within (`spec_mm` where none must).
pub(crate) fn share_passes_with(sorted: &[f64], max_share: f64, spec_mm: f64) -> f64 {
    let allowed = (max_share * sorted.len() as f64).floor() as usize;
    sorted
        .len()
        .checked_sub(allowed + 1)
        .and_then(|k| sorted.get(k))
        .map_or(spec_mm, |v| spec_mm - v)
}

/// A length in mm to three decimals, its trailing zeros dropped.
fn mm3(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A finer scan as the way forward from a failed check `c` that reads the
/// scan against `spec_mm` less its uncertainty ([`finer_scan_mm`]: the
/// values it read pass with an uncertainty up to `passes_with_mm`):
/// [`Action::Rescan`], the new scan replacing the job's. The finer scan's
/// own values decide when it is planned.
pub(crate) fn rescan_remedy(
    c: Check,
    seg: &SegmentOutput,
    spec_mm: f64,
    passes_with_mm: f64,
) -> Check {
    let u = scan_uncertainty_mm(seg);
    let Some(scatter) = finer_scan_mm(spec_mm, u, passes_with_mm).filter(|_| c.failed()) else {
        return c;
    };
    let why = if scan_cannot_show(spec_mm, u).is_some() {
        format!("twice it must be less than the {spec_mm} mm the check reads")
    } else {
        format!(
            "the values this scan read would then pass, its uncertainty (twice the scatter) leaving them within the {spec_mm} mm the check reads; the finer scan reads them again"
        )
    };
    c.remedy(
        Action::Rescan {
            scatter_mm: scatter,
            now_mm: u / 2.0,
        },
        format!(
            "scan the part again with a scatter under {} mm (this scan's is {} mm), the new scan replacing the job's: {why}",
            mm3(scatter),
            mm3(u / 2.0)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A finer scan is asked for where the scan's uncertainty, not the
    /// values, fails the check: half the spec where the scan cannot show it
    /// at all, else half the uncertainty the values pass with; none where
    /// the values are past the spec or no scanner is that fine.
    #[test]
    fn a_finer_scan_is_asked_only_where_one_would_show_it() {
        // u = 0.15 against 0.5: the values pass with u up to 0.12.
        let s = finer_scan_mm(0.5, 0.15, 0.12).unwrap();
        assert!((s - 0.06).abs() < 1e-12, "{s}");
        // Past the spec itself: no scan shows it.
        assert_eq!(finer_scan_mm(0.5, 0.15, -0.1), None);
        // The values would pass with this scan's own uncertainty: not the
        // scan's fault.
        assert_eq!(finer_scan_mm(0.5, 0.15, 0.2), None);
        // Finer than any scanner: none.
        assert_eq!(finer_scan_mm(0.5, 0.15, 0.015), None);
        // A scan that cannot show the spec: half of it, whatever it read.
        assert_eq!(finer_scan_mm(0.5, 2.4, -3.0), Some(0.25));
        assert_eq!(mm3(0.25), "0.25");
        assert_eq!(mm3(0.0614), "0.061");
    }

    /// The share check's uncertainty: of ten values with 10 % allowed, the
    /// ninth must lie within.
    #[test]
    fn a_share_check_passes_with_the_spec_less_the_last_value_within() {
        let v: Vec<f64> = (1..=10).map(|k| k as f64 * 0.04).collect();
        let u = share_passes_with(&v, 0.1, 0.5);
        assert!((u - (0.5 - 0.36)).abs() < 1e-12, "{u}");
        assert!((share_passes_with(&v, 0.0, 0.5) - 0.1).abs() < 1e-12);
        assert_eq!(share_passes_with(&v, 1.0, 0.5), 0.5);
        assert_eq!(share_passes_with(&[], 0.1, 0.5), 0.5);
    }
}
