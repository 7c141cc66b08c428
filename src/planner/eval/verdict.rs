//! Each method's plan on a case judged against the truth, and against what
//! the gate decided: right and passed, right but refused (a false
//! refusal), wrong and refused, wrong and exported (the error that
//! matters). "Wrong" (issue 38): a trajectory RMSE over 0.5 mm (over the
//! contact points the tool follows: a span it bridges follows no contour,
//! and what it leaves there is the coverage's business), the tool more
//! than 0.5 mm into the real part, or less than 90 % of the contour the
//! tool can reach covered within 0.5 mm.

use super::cases::{CaseResult, MethodMetrics};
use serde::Serialize;

/// The largest trajectory RMSE of a right plan, mm.
pub const MAX_RMSE_MM: f64 = 0.5;
/// The deepest the tool may enter the real part in a right plan, mm.
pub const MAX_INTO_REAL_MM: f64 = 0.5;
/// The least share of the tool-reachable contour a right plan covers.
pub const MIN_REACHABLE_COVERAGE: f64 = 0.9;

/// A plan against the truth and the gate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    RightPassed,
    RightRefused,
    WrongRefused,
    WrongExported,
}

impl Outcome {
    pub const ALL: [Outcome; 4] = [
        Outcome::RightPassed,
        Outcome::RightRefused,
        Outcome::WrongRefused,
        Outcome::WrongExported,
    ];

    pub fn words(self) -> &'static str {
        match self {
            Outcome::RightPassed => "right and passed",
            Outcome::RightRefused => "right but refused",
            Outcome::WrongRefused => "wrong and refused",
            Outcome::WrongExported => "wrong and exported",
        }
    }
}

/// The true contour's length, mm (closed, in its plane's frame).
fn true_length_mm(c: &CaseResult) -> f64 {
    let p = &c.true_contour_uv;
    (0..p.len())
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % p.len()]);
            ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
        })
        .sum()
}

/// The share of the contour the tool can reach that the plan's tool
/// touches within 0.5 mm. Measured on the truth where the evaluation did
/// ([`ToolFit::reachable_touched`](super::metrics::ToolFit): where a file
/// placed on the true contour clears the real part, and where the plan's
/// moves come that near); else the planned contour's coverage over the
/// contour less the spans the path reports it cannot enter (the path's own
/// word), at most 1.
pub fn reachable_coverage(c: &CaseResult, m: &MethodMetrics) -> f64 {
    if m.tool.truth_reachable > 0.0 && m.tool.reachable_touched.is_finite() {
        return m.tool.reachable_touched;
    }
    let len = true_length_mm(c);
    let reachable = if len > 0.0 {
        (1.0 - m.tool.uncut_length_mm / len).clamp(1e-9, 1.0)
    } else {
        1.0
    };
    (m.coverage / reachable).min(1.0)
}

/// Why a plan is wrong (empty: it is right).
pub fn wrong_because(c: &CaseResult, m: &MethodMetrics) -> Vec<String> {
    let mut why = Vec::new();
    let rmse = m.trajectory_followed_rmse_mm;
    if rmse.is_nan() || rmse > MAX_RMSE_MM {
        why.push(format!(
            "trajectory RMSE {rmse:.3} mm > {MAX_RMSE_MM} mm (over the contact points the tool follows)"
        ));
    }
    if m.tool.max_penetration_mm > MAX_INTO_REAL_MM {
        why.push(format!(
            "tool {:.2} mm into the real part > {MAX_INTO_REAL_MM} mm",
            m.tool.max_penetration_mm
        ));
    }
    let cov = reachable_coverage(c, m);
    if cov.is_nan() || cov < MIN_REACHABLE_COVERAGE {
        why.push(format!(
            "{:.0} % of the reachable contour covered < {:.0} %",
            100.0 * cov,
            100.0 * MIN_REACHABLE_COVERAGE
        ));
    }
    why
}

/// The plan's outcome.
pub fn outcome(c: &CaseResult, m: &MethodMetrics) -> Outcome {
    match (wrong_because(c, m).is_empty(), m.gate_passed) {
        (true, true) => Outcome::RightPassed,
        (true, false) => Outcome::RightRefused,
        (false, false) => Outcome::WrongRefused,
        (false, true) => Outcome::WrongExported,
    }
}

/// How many of `cases` have each outcome for `method`, in [`Outcome::ALL`]'s
/// order.
pub fn counts(cases: &[&CaseResult], method: &str) -> [usize; 4] {
    let mut n = [0; 4];
    for c in cases {
        if let Some(m) = c.get(method) {
            let o = outcome(c, m);
            n[Outcome::ALL.iter().position(|x| *x == o).unwrap_or(0)] += 1;
        }
    }
    n
}

/// The four counts of every method, a line each (`eval --corpus` prints them).
pub fn count_lines(cases: &[CaseResult]) -> Vec<String> {
    let all: Vec<&CaseResult> = cases.iter().collect();
    let names = (crate::planner::model::method::Method::ALL.iter())
        .map(|m| m.name())
        .chain(std::iter::once(super::remedies::AFTER_ONE))
        .filter(|m| all.iter().any(|c| c.get(m).is_some()));
    names
        .map(|m| {
            let n = counts(&all, m);
            format!(
                "{:<9} right and passed {:>3}, right but refused {:>3}, wrong and refused {:>3}, wrong and exported {:>3} (of {})",
                m,
                n[0],
                n[1],
                n[2],
                n[3],
                n.iter().sum::<usize>()
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100 x 50 mm rectangle as the true contour, and a plan on it.
    fn case(rmse: f64, into: f64, coverage: f64, uncut: f64, passed: bool) -> CaseResult {
        let mut m = MethodMetrics {
            method: "tcnicp".into(),
            trajectory_rmse_mm: rmse,
            trajectory_followed_rmse_mm: rmse,
            coverage,
            gate_passed: passed,
            ..Default::default()
        };
        m.tool.max_penetration_mm = into;
        m.tool.uncut_length_mm = uncut;
        CaseResult {
            true_contour_uv: vec![(0.0, 0.0), (100.0, 0.0), (100.0, 50.0), (0.0, 50.0)],
            methods: vec![m],
            ..Default::default()
        }
    }

    #[test]
    fn each_plan_is_judged_on_the_truth_and_the_gate() {
        let o = |c: &CaseResult| outcome(c, c.get("tcnicp").unwrap());
        assert_eq!(o(&case(0.1, 0.0, 1.0, 0.0, true)), Outcome::RightPassed);
        assert_eq!(o(&case(0.1, 0.0, 1.0, 0.0, false)), Outcome::RightRefused);
        assert_eq!(o(&case(0.6, 0.0, 1.0, 0.0, false)), Outcome::WrongRefused);
        assert_eq!(o(&case(0.1, 0.8, 1.0, 0.0, true)), Outcome::WrongExported);
        assert_eq!(
            o(&case(f64::NAN, 0.0, 1.0, 0.0, true)),
            Outcome::WrongExported
        );
        // 85 % covered of a contour whose 30 mm (10 %) the tool cannot
        // enter: 94 % of what it can reach, right.
        let c = case(0.1, 0.0, 0.85, 30.0, true);
        assert!((reachable_coverage(&c, &c.methods[0]) - 0.85 / 0.9).abs() < 1e-9);
        assert_eq!(o(&c), Outcome::RightPassed);
        // 85 % with every span reachable: wrong, and the reason says so.
        let c = case(0.1, 0.0, 0.85, 0.0, false);
        let why = wrong_because(&c, &c.methods[0]);
        assert_eq!(why.len(), 1);
        assert!(why[0].contains("85 % of the reachable contour"), "{why:?}");
        // Measured on the truth, the path's own spans do not count: a plan
        // that reports half its contour unreachable, where the truth says
        // the tool could touch it all and it touched 60 %, is wrong.
        let mut c = case(0.1, 0.0, 1.0, 150.0, true);
        c.methods[0].tool.truth_reachable = 1.0;
        c.methods[0].tool.reachable_touched = 0.6;
        assert!((reachable_coverage(&c, &c.methods[0]) - 0.6).abs() < 1e-12);
        assert_eq!(o(&c), Outcome::WrongExported);
        // The contact points in a span the tool bridges are not what it
        // follows: far off there (RMSE 0.9 over all) and right elsewhere,
        // with the truth's reachable contour touched, the plan is right.
        let mut c = case(0.9, 0.0, 1.0, 160.0, true);
        c.methods[0].trajectory_followed_rmse_mm = 0.2;
        assert_eq!(o(&c), Outcome::RightPassed);
        c.methods[0].trajectory_followed_rmse_mm = 0.6;
        assert_eq!(o(&c), Outcome::WrongExported);
        let all = [
            case(0.1, 0.0, 1.0, 0.0, true),
            case(0.7, 0.0, 1.0, 0.0, false),
        ];
        let refs: Vec<&CaseResult> = all.iter().collect();
        assert_eq!(counts(&refs, "tcnicp"), [1, 0, 1, 0]);
    }
}
