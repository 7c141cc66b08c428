//! The export gate: every target checked (finite, a unit quaternion, the
//! step to the next, the feed within the table's range, the contact point
//! within what the tolerances allow), then the plan ([`checks`]).

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{kabsch, Iso3, Point3};
use crate::planner::model::params::{CheckParams, ExportParams, FeedParams};
use crate::planner::stages::export::checks::{self, Check};
use crate::planner::stages::export::ExportInput;
use serde::Serialize;
use std::fmt::Write as _;

/// One thing the gate found wrong.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Finding {
    /// Target index (0-based, path order) and its arc length, mm.
    pub index: usize,
    pub s_mm: f64,
    /// "finite", "quaternion", "step", "feed" or "admissible".
    pub check: String,
    pub message: String,
    /// Where, part frame, mm.
    pub at: [f64; 3],
}

impl Finding {
    /// `target N (s = S mm): check: message`, as the program's header, the
    /// app's lists and the confirmation of a forced write show it.
    pub fn line(&self) -> String {
        format!(
            "target {} (s = {:.1} mm): {}: {}",
            self.index + 1,
            self.s_mm,
            self.check,
            self.message
        )
    }
}

/// The gate's verdict.
#[derive(Debug, Clone, Serialize)]
pub struct Gate {
    pub passed: bool,
    pub targets: usize,
    pub findings: Vec<Finding>,
    /// Largest excess of a contact point over its admissible set, mm.
    pub max_admissible_excess_mm: f64,
    pub max_step_mm: f64,
    /// The plan checks ([`checks`]); one failed refuses the plan.
    pub checks: Vec<Check>,
    /// Where the gate was told not to look (`check_admissible = false`).
    pub disabled: Vec<String>,
    /// The check limits changed from their defaults (`name = value
    /// (default d)`), recorded in the header and report.json.
    pub changed_limits: Vec<String>,
}

impl Gate {
    /// The checks that failed.
    pub fn failed_checks(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.failed())
    }

    /// The remedies of the checks that did not pass, in the checks' order:
    /// remedy N is the N-th (`deburr remedy JOB N`).
    pub fn remedies(&self) -> Vec<&crate::planner::model::remedy::Remedy> {
        (self.checks.iter())
            .filter(|c| c.verdict != crate::planner::stages::export::checks::check::Verdict::Pass)
            .flat_map(|c| &c.remedies)
            .collect()
    }

    /// The findings as lines for a terminal or a dialog (at most `limit`).
    pub fn describe(&self, limit: usize) -> String {
        let failed: Vec<&Check> = self.failed_checks().collect();
        let mut s = format!(
            "the export gate refused the plan: {} failed check(s), {} finding(s) over {} targets",
            failed.len(),
            self.findings.len(),
            self.targets
        );
        for c in &failed {
            let _ = write!(s, "\n  {}", c.line());
        }
        for f in self.findings.iter().take(limit) {
            let _ = write!(
                s,
                "\n  target {} (s = {:.1} mm, at {:.3} {:.3} {:.3}): {}: {}",
                f.index + 1,
                f.s_mm,
                f.at[0],
                f.at[1],
                f.at[2],
                f.check,
                f.message
            );
        }
        if self.findings.len() > limit {
            let _ = write!(s, "\n  ... and {} more", self.findings.len() - limit);
        }
        s
    }
}

/// The datum about which the method's displacements are bounded: TC-NICP
/// and the hybrid keep theirs; for the others, the rigid motion that best
/// fits the template nodes to where the method put them.
fn datum(i: &ExportInput) -> Result<Iso3> {
    let d = i.deform;
    let m = d
        .chosen()
        .ok_or_else(|| Error::invalid("export: no method result"))?;
    if m.deformation.datum != Iso3::identity() {
        return Ok(m.deformation.datum);
    }
    let nodes = &i.segment.part.template.nodes;
    let moved: Vec<Point3> = nodes
        .iter()
        .zip(&m.deformation.displacement)
        .map(|(x, v)| x + v)
        .collect();
    kabsch(nodes, &moved, None)
}

/// Checks every target of the plan, then the plan ([`checks`]).
pub fn gate(
    input: &ExportInput,
    p: &ExportParams,
    fp: &FeedParams,
    cp: &CheckParams,
) -> Result<Gate> {
    let free = checks::feed_free(input, p, cp);
    gate_with(input, p, fp, cp, free)
}

/// [`gate`] with the checks that do not read the feeds already made
/// (`free`: [`checks::feed_free`]'s, for this plan and these
/// parameters).
pub fn gate_with(
    input: &ExportInput,
    p: &ExportParams,
    fp: &FeedParams,
    cp: &CheckParams,
    free: Vec<Check>,
) -> Result<Gate> {
    let n = input.path.tcp.len();
    let table_max = fp.table_mm_mm_s.iter().map(|e| e[1]).fold(0.0, f64::max) * fp.safety_factor;
    let mut sweep = Sweep {
        input,
        p,
        fp,
        hi: fp.max_feed_mm_s.min(table_max) + 1e-9,
        lo: fp.min_feed_mm_s - 1e-9,
        datum: datum(input)?,
        findings: Vec::new(),
        max_excess: 0.0,
        max_step: 0.0,
    };
    for i in 0..n {
        sweep.target(i);
    }
    let Sweep {
        findings,
        max_excess,
        max_step,
        ..
    } = sweep;
    let mut checks = free;
    checks.extend(checks::feed_bound(input, p, cp));
    let mut disabled = Vec::new();
    if !p.check_admissible {
        disabled.push("admissible (check_admissible = false): contact points are not checked against the tolerances".into());
    }
    Ok(Gate {
        passed: findings.is_empty() && !checks.iter().any(|c| c.failed()),
        targets: n,
        findings,
        max_admissible_excess_mm: max_excess,
        max_step_mm: max_step,
        checks,
        disabled,
        changed_limits: Vec::new(),
    })
}

/// The per-target checks' state: the feed range, the datum, what was found.
struct Sweep<'a> {
    input: &'a ExportInput<'a>,
    p: &'a ExportParams,
    fp: &'a FeedParams,
    hi: f64,
    lo: f64,
    datum: Iso3,
    findings: Vec<Finding>,
    max_excess: f64,
    max_step: f64,
}

impl Sweep<'_> {
    fn push(&mut self, i: usize, check: &str, message: String, at: &Point3) {
        self.findings.push(Finding {
            index: i,
            s_mm: self.input.path.s_mm.get(i).copied().unwrap_or(0.0),
            check: check.into(),
            message,
            at: [at.x, at.y, at.z],
        })
    }

    /// Target `i`: finite, a unit quaternion, the step to the next target,
    /// the feed within the table's range, the contact point within its
    /// admissible set.
    fn target(&mut self, i: usize) {
        let (f, path, p) = (self.input.feed, self.input.path, self.p);
        let n = path.tcp.len();
        let (c, t, q) = (&path.contact[i], &path.tcp[i], &path.orientation[i]);
        let fin = c.iter().chain(t.iter()).all(|v| v.is_finite())
            && q.coords.iter().all(|v| v.is_finite())
            && f.feed_mm_s[i].is_finite();
        if !fin {
            self.push(
                i,
                "finite",
                "a coordinate, quaternion or feed is not finite".into(),
                c,
            );
            return;
        }
        let qn = q.coords.norm();
        if (qn - 1.0).abs() > 1e-6 {
            self.push(
                i,
                "quaternion",
                format!("orientation is not a unit quaternion (norm {qn:.9})"),
                c,
            );
        }
        let next = if path.closed {
            Some((i + 1) % n)
        } else {
            (i + 1 < n).then_some(i + 1)
        };
        if let Some(j) = next {
            let step = (path.tcp[j] - t).norm();
            self.max_step = self.max_step.max(step);
            // A bridge over a span the tool cannot reach is a long move by
            // design (the tool body is measured along it).
            if step > p.max_step_mm && !path.bridges(i, j) {
                self.push(
                    i,
                    "step",
                    format!(
                        "the tool jumps {step:.3} mm to the next target (limit {} mm)",
                        p.max_step_mm
                    ),
                    c,
                );
            }
        }
        let v = f.feed_mm_s[i];
        if v < self.lo || v > self.hi {
            let msg = format!(
                "feed {v:.3} mm/s is outside the table's range [{:.3}, {:.3}] mm/s",
                self.fp.min_feed_mm_s, self.hi
            );
            self.push(i, "feed", msg, c);
        }
        if p.check_admissible {
            let x = &path.nominal[i];
            let d = self
                .datum
                .inverse_transform_point(&(x + path.displacement[i]))
                - x;
            let e = self.input.inputs.tolerances.admissible(x).excess(&d);
            self.max_excess = self.max_excess.max(e);
            if e > p.admissible_slack_mm {
                let msg = format!(
                    "the contact point moved {:.3} mm from its nominal point, {e:.3} mm beyond what the tolerances allow",
                    d.norm()
                );
                self.push(i, "admissible", msg, c);
            }
        }
    }
}
