//! The stretches of the contact contour a tool of the file's radius cannot
//! reach (a notch or concave corner tighter than the file): the targets the
//! offset's loop removal took out, as spans of the contour, and how wide the
//! tool bridges each and how deep the wall it leaves lies.

use crate::planner::algorithms::offset::{self, P2};
use crate::planner::model::params::PathParams;
use serde::Serialize;

/// A stretch of the contour the tool cannot reach: a notch or concave
/// corner tighter than the file, which the TCP path bridges.
#[derive(Debug, Clone, Serialize)]
pub struct UnreachableSpan {
    /// Arc length along the contact contour where it starts and ends, mm.
    pub from_s_mm: f64,
    pub to_s_mm: f64,
    /// Contour length the tool does not touch, mm.
    pub length_mm: f64,
    /// Distance between the two wall points the tool touches as it
    /// bridges the span, mm.
    pub width_mm: f64,
    /// How far the deepest contour point of the span lies from the tool's
    /// reach: flash and wall up to this deep stay, mm.
    pub uncut_depth_mm: f64,
    /// Targets of the raw offset taken out.
    pub targets_removed: usize,
}

impl UnreachableSpan {
    /// Whether arc length `s_mm` of the contour lies in the span (a span
    /// may run across the contour's start: `from_s_mm > to_s_mm`).
    pub fn contains(&self, s_mm: f64) -> bool {
        if self.from_s_mm <= self.to_s_mm {
            (self.from_s_mm..=self.to_s_mm).contains(&s_mm)
        } else {
            s_mm >= self.from_s_mm || s_mm <= self.to_s_mm
        }
    }
}

/// The path's words on the spans a tool of `radius_mm` bridges (none
/// without spans).
pub fn warning(unreachable: &[UnreachableSpan], radius_mm: f64) -> Option<String> {
    if unreachable.is_empty() {
        return None;
    }
    let worst = unreachable
        .iter()
        .map(|u| u.uncut_depth_mm)
        .fold(0.0, f64::max);
    Some(format!(
        "the {:.1} mm tool cannot reach {} span(s) of the contour ({:.1} mm in all, up to {:.2} mm deep): it bridges them",
        radius_mm,
        unreachable.len(),
        unreachable.iter().map(|u| u.length_mm).sum::<f64>(),
        worst
    ))
}

/// The runs of positions `0..n` where `on` holds, as (start, length),
/// walked from the first position where it does not (so a run never wraps
/// round the start of the walk; none when it holds everywhere). With
/// `closed` false no run starts before that position; a run at the end
/// continues past it into the start only with `wrap`.
fn runs(n: usize, on: impl Fn(usize) -> bool, closed: bool, wrap: bool) -> Vec<(usize, usize)> {
    let Some(first_off) = (0..n).position(|i| !on(i)) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut k = 0;
    while k < n {
        let i = (first_off + k) % n;
        if !on(i) || (!closed && i < first_off) {
            k += 1;
            continue;
        }
        let mut len = 0;
        while len < n && on((i + len) % n) && (wrap || i + len < n) {
            len += 1;
        }
        out.push((i, len));
        k += len;
    }
    out
}

/// The runs of targets the loop removal took out, as spans of the contour:
/// where, how long, how wide the tool bridges, how deep the wall it does not
/// reach lies.
pub fn unreachable_spans(
    keep: &[bool],
    contour: &[P2],
    raw: &[P2],
    s_mm: &[f64],
    closed: bool,
    p: &PathParams,
) -> Vec<UnreachableSpan> {
    let n = keep.len();
    if !keep.iter().any(|k| *k) {
        return Vec::new();
    }
    // The kept TCP points as a polyline, to measure how far the removed
    // contour points are from the tool's reach.
    let kept = offset::kept(raw, keep);
    let tool = offset::SegmentGrid::new(&kept, closed, 4.0 * p.tool_radius_mm);
    let total = s_mm.last().copied().unwrap_or(0.0)
        + if closed && n > 1 {
            let (a, b) = (contour[n - 1], contour[0]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        } else {
            0.0
        };
    let mut spans = Vec::new();
    for (start, len) in runs(n, |i| !keep[i], closed, true) {
        let end = (start + len - 1) % n;
        let before = (start + n - 1) % n;
        let after = (end + 1) % n;
        let far = 20.0 * p.tool_radius_mm + 50.0;
        let uncut = (0..len)
            .map(|j| {
                let c = contour[(start + j) % n];
                let d = offset::distance(&tool, c, far);
                (d - p.tool_radius_mm).max(0.0)
            })
            .fold(0.0, f64::max);
        let (ca, cb) = (contour[before], contour[after]);
        let length = if end >= start {
            s_mm[end] - s_mm[start]
        } else {
            total - s_mm[start] + s_mm[end]
        };
        spans.push(UnreachableSpan {
            from_s_mm: s_mm[start],
            to_s_mm: s_mm[end],
            length_mm: length + p.spacing_mm,
            width_mm: ((ca[0] - cb[0]).powi(2) + (ca[1] - cb[1]).powi(2)).sqrt(),
            uncut_depth_mm: uncut,
            targets_removed: len,
        });
    }
    spans
}

/// The runs of targets the tool passes without touching their contact
/// points (`off`: stepped out beyond the radius to clear an overhang above
/// the plane), as spans of the contour: the tool is there, the contour is
/// not cut, as deep as the largest step beyond the radius.
pub fn off_contact_spans(
    off: &[bool],
    contact: &[P2],
    tcp: &[P2],
    s_mm: &[f64],
    closed: bool,
    p: &PathParams,
) -> Vec<UnreachableSpan> {
    let n = off.len();
    let d = |a: P2, b: P2| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let mut spans = Vec::new();
    for (i, len) in runs(n, |i| off[i], closed, closed) {
        let end = (i + len - 1) % n;
        let (before, after) = ((i + n - 1) % n, (end + 1) % n);
        let uncut = (0..len)
            .map(|j| d(contact[(i + j) % n], tcp[(i + j) % n]) - p.tool_radius_mm)
            .fold(0.0, f64::max);
        spans.push(UnreachableSpan {
            from_s_mm: s_mm[i],
            to_s_mm: s_mm[end],
            length_mm: (s_mm[end] - s_mm[i]).abs() + p.spacing_mm,
            width_mm: d(contact[before], contact[after]),
            uncut_depth_mm: uncut.max(0.0),
            targets_removed: 0,
        });
    }
    spans
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_passed_off_the_wall_is_one_span_as_deep_as_its_largest_step() {
        // A straight contour y = 0 at 1 mm, the tool 3 mm out, stepped 8 mm
        // out over targets 4..=6 (an overhang), and the last one too.
        let n = 12;
        let contact: Vec<P2> = (0..n).map(|i| [i as f64, 0.0]).collect();
        let mut tcp: Vec<P2> = (0..n).map(|i| [i as f64, 3.0]).collect();
        let mut off = vec![false; n];
        for i in [4, 5, 6, 11] {
            off[i] = true;
            tcp[i][1] = if i == 5 { 11.0 } else { 9.0 };
        }
        let s: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let p = PathParams::default();
        let spans = off_contact_spans(&off, &contact, &tcp, &s, false, &p);
        assert_eq!(spans.len(), 2, "{spans:?}");
        assert_eq!((spans[0].from_s_mm, spans[0].to_s_mm), (4.0, 6.0));
        assert!((spans[0].uncut_depth_mm - 8.0).abs() < 1e-12);
        assert_eq!(spans[0].targets_removed, 0);
        assert_eq!((spans[1].from_s_mm, spans[1].to_s_mm), (11.0, 11.0));
        // Closed, the last run is the same span (it does not wrap: target
        // 0 is on the wall).
        let spans = off_contact_spans(&off, &contact, &tcp, &s, true, &p);
        assert_eq!(spans.len(), 2);
    }
}
