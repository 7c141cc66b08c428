//! Feed rate along the path (Zhou 2025 §2.1.4, Table 1).
//!
//! The burr height at each point is looked up in the measured depth ->
//! max-feed table (linear between entries, held beyond its ends), multiplied
//! by the safety factor `alpha` and clamped to `[min, max]`. The profile is
//! then limited so the feed changes no faster than the acceleration limit
//! allows along the path, `v_{i+1}² <= v_i² + 2 a Δs` both ways (a forward
//! and a backward pass, as in time-optimal path following: the tool has
//! slowed down *before* it reaches a tall burr), which only ever lowers the
//! feed. The cycle time integrates `ds / v` with `v²` linear in `s` on each
//! segment, `Δt = 2 Δs / (v_i + v_{i+1})`. It is compared with the
//! conventional program: one constant feed for the whole path, the table's
//! feed for the largest burr on the part with the same `alpha` (or the
//! job's `constant_feed_mm_s`).

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::model::params::FeedParams;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::path::PathOutput;
use serde::Serialize;

/// The feed stage's output.
pub struct FeedOutput {
    pub params: FeedParams,
    /// Table feed times alpha, clamped, before the acceleration limit, mm/s.
    pub table_feed_mm_s: Vec<f64>,
    /// The feed at each path point, mm/s.
    pub feed_mm_s: Vec<f64>,
    pub summary: FeedSummary,
    /// The feed at each target of each smaller tool's pass (the path's
    /// `passes`), mm/s, and the passes' time at it, s.
    pub pass_feed_mm_s: Vec<Vec<f64>>,
    pub pass_time_s: f64,
}

/// A smaller tool's feed in its pass: its table's slowest (the first
/// tool's table where it lists none) times alpha, clamped. A pass cuts a
/// notch or a concave corner, where the flash runs into another wall and
/// its height is not measured (the heights stage gives such targets the
/// table's slowest too).
pub fn pass_feed(tool: &crate::planner::model::params::SmallTool, p: &FeedParams) -> f64 {
    let table = if tool.table_mm_mm_s.is_empty() {
        &p.table_mm_mm_s
    } else {
        &tool.table_mm_mm_s
    };
    let slowest = table.iter().map(|e| e[1]).fold(f64::INFINITY, f64::min);
    (p.safety_factor * slowest).clamp(p.min_feed_mm_s, p.max_feed_mm_s)
}

/// Cycle times and the saving.
#[derive(Debug, Clone, Serialize)]
pub struct FeedSummary {
    /// Path length including the closing segment of a loop, mm.
    pub path_length_mm: f64,
    pub cycle_time_s: f64,
    pub constant_feed_mm_s: f64,
    pub constant_cycle_time_s: f64,
    /// `100 (T_constant - T_adaptive) / T_constant`.
    pub saving_pct: f64,
    pub min_feed_mm_s: f64,
    pub max_feed_mm_s: f64,
    pub mean_feed_mm_s: f64,
    /// Points the acceleration limit slowed down.
    pub accel_limited_points: usize,
    pub seconds: f64,
}

pub fn validate(p: &FeedParams) -> Result<()> {
    let bad = |m: String| Err(Error::invalid(format!("feed parameters: {m}")));
    if p.table_mm_mm_s.is_empty() {
        return bad("the depth -> feed table is empty".into());
    }
    for (i, e) in p.table_mm_mm_s.iter().enumerate() {
        if !(e[0].is_finite() && e[1].is_finite() && e[0] >= 0.0 && e[1] > 0.0) {
            return bad(format!(
                "table entry {} ({} mm, {} mm/s): depth must be >= 0 and feed > 0",
                i + 1,
                e[0],
                e[1]
            ));
        }
        if i > 0 && e[0] <= p.table_mm_mm_s[i - 1][0] {
            return bad(format!(
                "table entry {}: depths must increase ({} mm after {} mm)",
                i + 1,
                e[0],
                p.table_mm_mm_s[i - 1][0]
            ));
        }
    }
    if !(p.safety_factor > 0.0 && p.safety_factor <= 1.0) {
        return bad(format!(
            "safety_factor must be in (0, 1], got {}",
            p.safety_factor
        ));
    }
    if !(p.min_feed_mm_s > 0.0 && p.max_feed_mm_s.is_finite() && p.min_feed_mm_s < p.max_feed_mm_s)
    {
        return bad("need 0 < min_feed_mm_s < max_feed_mm_s".into());
    }
    if !(p.accel_mm_s2 > 0.0 && p.accel_mm_s2.is_finite()) {
        return bad("accel_mm_s2 must be > 0".into());
    }
    if let Some(c) = p.constant_feed_mm_s {
        if !(c > 0.0 && c.is_finite()) {
            return bad("constant_feed_mm_s must be > 0".into());
        }
    }
    Ok(())
}

/// The table's max feed for a burr depth (linear, held beyond the ends).
pub fn table_feed(table: &[[f64; 2]], depth_mm: f64) -> f64 {
    let (first, last) = (table[0], table[table.len() - 1]);
    if depth_mm <= first[0] {
        return first[1];
    }
    if depth_mm >= last[0] {
        return last[1];
    }
    for w in table.windows(2) {
        if depth_mm <= w[1][0] {
            let t = (depth_mm - w[0][0]) / (w[1][0] - w[0][0]);
            return w[0][1] + t * (w[1][1] - w[0][1]);
        }
    }
    last[1]
}

/// Limits `v` in place so `|v_{i+1}² - v_i²| <= 2 a ds_i`; `ds[i]` is the
/// length from point `i` to the next (for a loop the last wraps to the first).
pub fn accel_limit(v: &mut [f64], ds: &[f64], a: f64, closed: bool) -> usize {
    let n = v.len();
    if n < 2 {
        return 0;
    }
    let before = v.to_vec();
    // A loop needs the passes to wrap; two rounds settle it.
    let rounds = if closed { 2 } else { 1 };
    for _ in 0..rounds {
        let segs = if closed { n } else { n - 1 };
        for i in 0..segs {
            let j = (i + 1) % n;
            let cap = (v[i] * v[i] + 2.0 * a * ds[i]).sqrt();
            if v[j] > cap {
                v[j] = cap;
            }
        }
        for i in (0..segs).rev() {
            let j = (i + 1) % n;
            let cap = (v[j] * v[j] + 2.0 * a * ds[i]).sqrt();
            if v[i] > cap {
                v[i] = cap;
            }
        }
    }
    v.iter().zip(&before).filter(|(a, b)| *a < *b).count()
}

/// Time along the path, s.
pub fn cycle_time(v: &[f64], ds: &[f64], closed: bool) -> f64 {
    let n = v.len();
    let segs = if closed { n } else { n.saturating_sub(1) };
    (0..segs)
        .map(|i| 2.0 * ds[i] / (v[i] + v[(i + 1) % n]))
        .sum()
}

/// What the feed stage reads: the path's spacing and the burr heights
/// along it.
#[derive(Clone, Copy)]
pub struct FeedInput<'a> {
    pub path: &'a PathOutput,
    pub heights: &'a HeightOutput,
}

/// The feed stage.
pub fn run(input: &FeedInput, p: &FeedParams, progress: &Progress) -> Result<FeedOutput> {
    let h = input.heights;
    validate(p)?;
    let t0 = std::time::Instant::now();
    progress.report(Stage::Feed, 0.0, "feed from burr height");
    let path = input.path;
    let n = path.contact.len();
    let closed = path.closed;
    let ds = path.segment_lengths();
    let clamp = |f: f64| f.clamp(p.min_feed_mm_s, p.max_feed_mm_s);
    let table_feed_mm_s: Vec<f64> = h
        .feed_depth_mm
        .iter()
        .map(|&d| clamp(p.safety_factor * table_feed(&p.table_mm_mm_s, d)))
        .collect();
    let mut feed = table_feed_mm_s.clone();
    let limited = accel_limit(&mut feed, &ds, p.accel_mm_s2, closed);
    let t = cycle_time(&feed, &ds, closed);
    let length: f64 = ds.iter().sum();
    let constant = p.constant_feed_mm_s.unwrap_or_else(|| {
        let deepest = h.feed_depth_mm.iter().copied().fold(0.0, f64::max);
        clamp(p.safety_factor * table_feed(&p.table_mm_mm_s, deepest))
    });
    let tc = length / constant;
    let summary = FeedSummary {
        path_length_mm: length,
        cycle_time_s: t,
        constant_feed_mm_s: constant,
        constant_cycle_time_s: tc,
        saving_pct: if tc > 0.0 { 100.0 * (tc - t) / tc } else { 0.0 },
        min_feed_mm_s: feed.iter().copied().fold(f64::INFINITY, f64::min),
        max_feed_mm_s: feed.iter().copied().fold(0.0, f64::max),
        mean_feed_mm_s: feed.iter().sum::<f64>() / n.max(1) as f64,
        accel_limited_points: limited,
        seconds: t0.elapsed().as_secs_f64(),
    };
    let pass_feed_mm_s: Vec<Vec<f64>> = (path.passes.iter())
        .map(|ps| vec![pass_feed(&ps.tool, p); ps.tcp.len()])
        .collect();
    let pass_time_s = (path.passes.iter().zip(&pass_feed_mm_s))
        .map(|(ps, f)| cycle_time(f, &ps.segment_lengths(), false))
        .sum();
    progress.report(Stage::Feed, 1.0, "done");
    Ok(FeedOutput {
        params: p.clone(),
        table_feed_mm_s,
        feed_mm_s: feed,
        summary,
        pass_feed_mm_s,
        pass_time_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_holds_its_ends() {
        let t = FeedParams::default().table_mm_mm_s;
        assert_eq!(table_feed(&t, 0.5), 19.5);
        assert_eq!(table_feed(&t, 2.0), 19.5);
        assert!((table_feed(&t, 3.0) - 13.0).abs() < 1e-12);
        assert!((table_feed(&t, 9.0) - 2.0).abs() < 1e-12);
        assert_eq!(table_feed(&t, 14.0), 1.5);
    }

    #[test]
    fn accel_limit_is_continuous_and_never_faster() {
        let mut v: Vec<f64> = (0..100)
            .map(|i| if (40..60).contains(&i) { 2.0 } else { 15.0 })
            .collect();
        let orig = v.clone();
        let ds = vec![1.0; 100];
        let k = accel_limit(&mut v, &ds, 20.0, true);
        assert!(k > 0);
        for i in 0..100 {
            assert!(v[i] <= orig[i] + 1e-12);
            let j = (i + 1) % 100;
            assert!((v[j] * v[j] - v[i] * v[i]).abs() <= 2.0 * 20.0 * ds[i] + 1e-9);
        }
        // Slow points stay at their feed; the slowdown starts before them.
        assert_eq!(v[45], 2.0);
        assert!(v[39] < 15.0 && v[38] < 15.0);
        let t = cycle_time(&v, &ds, true);
        assert!(t > cycle_time(&orig, &ds, true));
    }

    #[test]
    fn bad_feed_params_are_named() {
        let mut p = FeedParams::default();
        p.table_mm_mm_s[2][0] = 3.0;
        assert!(validate(&p)
            .unwrap_err()
            .to_string()
            .contains("depths must increase"));
        let p = FeedParams {
            safety_factor: 1.5,
            ..FeedParams::default()
        };
        assert!(validate(&p)
            .unwrap_err()
            .to_string()
            .contains("safety_factor"));
        let mut p = FeedParams::default();
        p.table_mm_mm_s.clear();
        assert!(validate(&p).is_err());
    }
}
