//! `report.html`: the evaluation's plots as inline SVG (no dependencies):
//! trajectory-error histograms per method (Zhou 2025 Fig. 9), planned
//! against true contour (Fig. 8, the in-plane error along the contour and
//! the outline), burr height and feed along the path (Fig. 7f), and the
//! sweeps.

use super::cases::{CaseResult, MethodMetrics, Sweep};
use crate::planner::model::method::Method;
use std::fmt::Write as _;

const COLOURS: [&str; 5] = ["#7f7f7f", "#ff7f0e", "#1f77b4", "#2ca02c", "#9467bd"];

/// A plotted series: name, colour, points.
pub type Series = (String, String, Vec<(f64, f64)>);

fn colour(name: &str) -> &'static str {
    Method::ALL
        .iter()
        .position(|m| m.name() == name)
        .map_or("#000000", |i| COLOURS[i])
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A line plot of several series (x, y); NaN points break a line.
pub fn lines_svg(title: &str, xl: &str, yl: &str, series: &[Series]) -> String {
    let (w, h, ml, mr, mt, mb) = (660.0, 300.0, 80.0, 130.0, 30.0, 45.0);
    let pts = series
        .iter()
        .flat_map(|s| s.2.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, 0.0f64, f64::MIN);
    for p in pts {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    if x0 >= x1 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    y1 += 0.05 * (y1 - y0);
    let sx = |x: f64| ml + (x - x0) / (x1 - x0) * (w - ml - mr);
    let sy = |y: f64| h - mb - (y - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = format!(
        "<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' font-family='sans-serif' font-size='11'>\
         <text x='{}' y='18' font-size='13' text-anchor='middle'>{}</text>",
        (ml + w - mr) / 2.0,
        esc(title)
    );
    let _ = write!(
        s,
        "<rect x='{ml}' y='{mt}' width='{}' height='{}' fill='none' stroke='#999'/>",
        w - ml - mr,
        h - mt - mb
    );
    for k in 0..=4 {
        let yv = y0 + (y1 - y0) * k as f64 / 4.0;
        let xv = x0 + (x1 - x0) * k as f64 / 4.0;
        let _ = write!(
            s,
            "<text x='{}' y='{}' text-anchor='end'>{yv:.3}</text><text x='{}' y='{}' text-anchor='middle'>{xv:.3}</text>",
            ml - 4.0,
            sy(yv) + 4.0,
            sx(xv),
            h - mb + 14.0
        );
    }
    let _ = write!(
        s,
        "<text x='{}' y='{}' text-anchor='middle'>{}</text><text x='16' y='{}' transform='rotate(-90 16 {})' text-anchor='middle'>{}</text>",
        (ml + w - mr) / 2.0,
        h - 8.0,
        esc(xl),
        (mt + h - mb) / 2.0,
        (mt + h - mb) / 2.0,
        esc(yl)
    );
    for (k, (name, col, pts)) in series.iter().enumerate() {
        let mut d = String::new();
        let mut pen = false;
        for p in pts {
            if p.0.is_finite() && p.1.is_finite() {
                let _ = write!(
                    d,
                    "{}{:.1},{:.1} ",
                    if pen { "L" } else { "M" },
                    sx(p.0),
                    sy(p.1)
                );
                pen = true;
            } else {
                pen = false;
            }
        }
        let _ = write!(
            s,
            "<path d='{d}' fill='none' stroke='{col}' stroke-width='1.5'/>\
             <line x1='{}' x2='{}' y1='{}' y2='{}' stroke='{col}' stroke-width='2'/><text x='{}' y='{}'>{}</text>",
            w - mr + 8.0,
            w - mr + 24.0,
            mt + 10.0 + 16.0 * k as f64,
            mt + 10.0 + 16.0 * k as f64,
            w - mr + 28.0,
            mt + 14.0 + 16.0 * k as f64,
            esc(name)
        );
    }
    s.push_str("</svg>");
    s
}

/// Overlaid histograms (as step lines) of the values of each series.
pub fn histogram_svg(title: &str, xl: &str, series: &[(String, Vec<f64>)], bins: usize) -> String {
    let all: Vec<f64> = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|x| x.is_finite())
        .collect();
    let hi = all.iter().copied().fold(0.0, f64::max).max(1e-3);
    let width = hi / bins as f64;
    let lines: Vec<Series> = series
        .iter()
        .map(|(name, v)| {
            let mut c = vec![0usize; bins];
            for x in v.iter().filter(|x| x.is_finite()) {
                c[((x / width) as usize).min(bins - 1)] += 1;
            }
            let n = v.len().max(1) as f64;
            let mut pts = Vec::new();
            for (b, k) in c.iter().enumerate() {
                let f = 100.0 * *k as f64 / n;
                pts.push((b as f64 * width, f));
                pts.push(((b + 1) as f64 * width, f));
            }
            (name.clone(), colour(name).to_string(), pts)
        })
        .collect();
    lines_svg(title, xl, "share of path points, %", &lines)
}

/// Fig. 9: trajectory error histograms, pooled over the cases.
fn error_histograms(cases: &[CaseResult]) -> String {
    let series: Vec<(String, Vec<f64>)> = Method::ALL
        .iter()
        .map(|m| {
            let n = m.name();
            (
                n.to_string(),
                cases
                    .iter()
                    .filter_map(|c| c.get(n))
                    .flat_map(|x| x.errors.iter().copied())
                    .collect(),
            )
        })
        .collect();
    let mut s = String::from("<h2>Trajectory error (Zhou 2025 Fig. 9)</h2>");
    s.push_str(&histogram_svg(
        "distance of planned contact points to the true contour",
        "error, mm",
        &series,
        30,
    ));
    s
}

/// One series of values along a method's path.
fn along(name: &str, colour: &str, s_mm: &[f64], values: &[f64]) -> Series {
    (
        name.to_string(),
        colour.to_string(),
        s_mm.iter().copied().zip(values.iter().copied()).collect(),
    )
}

/// Fig. 8: every method's contour against the truth, and the in-plane error
/// along it, for one case.
fn case_contours(c: &CaseResult) -> String {
    let mut s = format!(
        "<h2>Planned against true contour: {} seed {} (Fig. 8)</h2>",
        esc(&c.part),
        c.seed
    );
    let mut outline = vec![(
        "truth".to_string(),
        "#000000".to_string(),
        c.true_contour_uv
            .iter()
            .chain(c.true_contour_uv.first())
            .copied()
            .collect::<Vec<_>>(),
    )];
    for m in &c.methods {
        outline.push((
            m.method.clone(),
            colour(&m.method).into(),
            m.contour_uv.clone(),
        ));
    }
    s.push_str(&lines_svg(
        "contours in the burr plane (u, v)",
        "u, mm",
        "v, mm",
        &outline,
    ));
    let errors: Vec<Series> = c
        .methods
        .iter()
        .map(|m| along(&m.method, colour(&m.method), &m.s_mm, &m.in_plane_mm))
        .collect();
    s.push_str(&lines_svg(
        "in-plane error along the contour (+ outward)",
        "arc length, mm",
        "error, mm",
        &errors,
    ));
    s
}

/// Fig. 7f: TC-NICP's burr height against the truth, and its feed, along
/// the path.
fn height_and_feed(t: &MethodMetrics) -> String {
    let mut s = String::from("<h2>Burr height and feed along the path, TC-NICP (Fig. 7f)</h2>");
    let h = vec![
        along("measured", "#1f77b4", &t.s_mm, &t.height_mm),
        along("truth", "#000000", &t.s_mm, &t.height_truth_mm),
    ];
    s.push_str(&lines_svg("burr height", "arc length, mm", "mm", &h));
    let f = vec![along("feed", "#d62728", &t.s_mm, &t.feed_mm_s)];
    s.push_str(&lines_svg("feed rate", "arc length, mm", "mm/s", &f));
    s
}

/// One sweep: each method's trajectory RMSE against the swept value, and
/// the runs that failed.
fn sweep_section(sw: &Sweep) -> String {
    let series: Vec<Series> = sw
        .rmse_mm
        .iter()
        .map(|(m, v)| {
            (
                m.clone(),
                colour(m).into(),
                sw.values.iter().copied().zip(v.iter().copied()).collect(),
            )
        })
        .collect();
    let xl = if sw.unit.is_empty() {
        sw.name.clone()
    } else {
        format!("{}, {}", sw.name, sw.unit)
    };
    let mut s = lines_svg(
        &format!("trajectory RMSE vs {}", sw.name),
        &xl,
        "RMSE, mm",
        &series,
    );
    for f in &sw.failures {
        let _ = write!(s, "<p>failed: {}</p>", esc(f));
    }
    s
}

/// The whole report.
pub fn html(title: &str, table: &str, cases: &[CaseResult], sweeps: &[Sweep]) -> String {
    let mut s = format!(
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>{t}</title>\
         <style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}}pre{{font-size:12px}}</style></head><body><h1>{t}</h1>",
        t = esc(title)
    );
    let _ = write!(
        s,
        "<p>{} cases; every method through the whole pipeline; errors in the robot frame against the generator's truth.</p><pre>{}</pre>",
        cases.len(),
        esc(table)
    );
    s.push_str(&error_histograms(cases));
    if let Some(c) = cases.first() {
        s.push_str(&case_contours(c));
        if let Some(t) = c.get("tcnicp") {
            s.push_str(&height_and_feed(t));
        }
    }
    if !sweeps.is_empty() {
        s.push_str("<h2>Sweeps: trajectory RMSE of each method</h2>");
    }
    for sw in sweeps {
        s.push_str(&sweep_section(sw));
    }
    s.push_str("</body></html>\n");
    s
}
