//! What a job's parameters ask of the machine, checked before any stage
//! works: each size parameter's work (sample points, template nodes, grid
//! cells, variants, targets) estimated from the CAD's area and extent, and
//! its memory against a budget of a third of the machine's memory. A
//! parameter over it is refused with the figure and the smallest value
//! that fits, instead of the run aborting or swapping minutes later.

use crate::planner::core::progress::Stage;
use crate::planner::model::params::Params;

/// What the estimates are made from: the CAD's surface area (mm²), its
/// bounding box extent (mm) and vertex count, the scan's point count.
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    pub cad_area_mm2: f64,
    pub cad_extent_mm: [f64; 3],
    pub cad_vertices: usize,
    pub scan_points: usize,
}

/// A third of the machine's memory (`/proc/meminfo`; 16 GB taken where it
/// cannot be read), bytes.
pub fn memory_budget() -> u64 {
    let total = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(16 << 30, |kb| kb * 1024);
    total / 3
}

/// Bytes per CAD sample point (position, normal, covariance, k-d tree).
const SAMPLE_BYTES: f64 = 200.0;
/// Bytes per template node of the non-rigid ICP (its graph edges' blocks
/// of the normal equations, per neighbour).
const NODE_BYTES_PER_NEIGHBOUR: f64 = 2.0 * 12.0 * 12.0 * 8.0;
/// Bytes per burr-height grid cell (occupancy, layer, distances).
const CELL_BYTES: f64 = 24.0;
/// RAPID target names allow 99,999 targets.
const MAX_TARGETS: f64 = 99_999.0;

fn gb(b: f64) -> String {
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else {
        format!("{:.0} MB", b / 1e6)
    }
}

/// Refuses the first parameter whose work is over `budget` bytes: the
/// stage it belongs to and the message (the parameter, its estimate, the
/// budget, and the smallest value that fits).
pub fn check(p: &Params, f: &Figures, budget: u64) -> Result<(), (Stage, String)> {
    let budget = budget as f64;
    let area = f.cad_area_mm2.max(0.0);
    let mut e = f.cad_extent_mm;
    e.sort_by(|a, b| b.total_cmp(a));
    // A spacing `s` over the CAD's area: area / s² of something of `bytes`.
    let spacing = |stage: Stage, name: &str, s: f64, what: &str, bytes: f64| {
        let n = area / (s * s);
        let need = n * bytes;
        if need > budget {
            let min = (area * bytes / budget).sqrt();
            return Err((
                stage,
                format!(
                    "{name} = {s} mm asks for about {n:.2e} {what} over the CAD's {area:.0} mm² ({}), over the budget of {} (a third of this machine's memory): use at least {:.3} mm",
                    gb(need),
                    gb(budget),
                    min * 1.05
                ),
            ));
        }
        Ok(())
    };
    spacing(
        Stage::Prep,
        "params.prep.cad_spacing_mm",
        p.prep.cad_spacing_mm,
        "CAD sample points",
        SAMPLE_BYTES,
    )?;
    spacing(
        Stage::Segment,
        "params.deform.template_spacing_mm",
        p.deform.template_spacing_mm,
        "template nodes",
        NODE_BYTES_PER_NEIGHBOUR * (p.deform.graph_k as f64 + 1.0),
    )?;
    spacing(
        Stage::Deform,
        "params.variants.reference_spacing_mm",
        p.variants.reference_spacing_mm,
        "reference points per variant",
        SAMPLE_BYTES,
    )?;
    // The burr grid spans the part's two largest extents and the fin's reach.
    let c = p.heights.cell_mm;
    let span = |x: f64| x + 2.0 * p.heights.max_height_mm + 4.0 * c;
    let cells = span(e[0]) * span(e[1]) / (c * c);
    if cells * CELL_BYTES > budget {
        return Err((
            Stage::Heights,
            format!(
                "params.heights.cell_mm = {c} mm asks for about {cells:.2e} grid cells ({}), over the budget of {}: use at least {:.3} mm",
                gb(cells * CELL_BYTES),
                gb(budget),
                1.05 * (span(e[0]) * span(e[1]) * CELL_BYTES / budget).sqrt()
            ),
        ));
    }
    // Each variant is a copy of the CAD's vertices.
    let variants = p.variants.max_variants as f64 * f.cad_vertices as f64 * 48.0;
    if variants > budget {
        return Err((
            Stage::Deform,
            format!(
                "params.variants.max_variants = {} asks for {} of variant meshes ({} vertices each), over the budget of {}",
                p.variants.max_variants,
                gb(variants),
                f.cad_vertices,
                gb(budget)
            ),
        ));
    }
    // The path's targets: the contour is at most about the box's perimeter
    // (1.5 times it for a wavy one).
    let targets = 1.5 * 2.0 * (e[0] + e[1]) / p.path.spacing_mm;
    if targets > MAX_TARGETS {
        return Err((
            Stage::Path,
            format!(
                "params.path.spacing_mm = {} mm gives about {targets:.0} targets along a contour up to {:.0} mm: RAPID allows {MAX_TARGETS} (use at least {:.3} mm)",
                p.path.spacing_mm,
                1.5 * 2.0 * (e[0] + e[1]),
                1.05 * 1.5 * 2.0 * (e[0] + e[1]) / MAX_TARGETS
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The demo part: 150 x 100 x 42 mm, about 25,000 mm² of surface.
    fn demo() -> Figures {
        Figures {
            cad_area_mm2: 25_000.0,
            cad_extent_mm: [150.0, 100.0, 42.5],
            cad_vertices: 20_000,
            scan_points: 300_000,
        }
    }

    #[test]
    fn the_defaults_fit_and_runaway_spacings_are_refused_with_a_value_that_fits() {
        let budget = 8u64 << 30;
        assert!(check(&Params::default(), &demo(), budget).is_ok());
        let mut p = Params::default();
        p.prep.cad_spacing_mm = 0.001;
        let (stage, m) = check(&p, &demo(), budget).unwrap_err();
        assert_eq!(stage, Stage::Prep);
        assert!(
            m.contains("cad_spacing_mm = 0.001") && m.contains("use at least"),
            "{m}"
        );
        // The value it proposes fits.
        let at_least: f64 = m
            .rsplit("use at least ")
            .next()
            .and_then(|t| t.trim_end_matches(" mm").parse().ok())
            .unwrap();
        p.prep.cad_spacing_mm = at_least;
        assert!(check(&p, &demo(), budget).is_ok());
        let mut p = Params::default();
        p.deform.template_spacing_mm = 0.01;
        assert_eq!(check(&p, &demo(), budget).unwrap_err().0, Stage::Segment);
        let mut p = Params::default();
        p.heights.cell_mm = 0.0005;
        assert_eq!(check(&p, &demo(), budget).unwrap_err().0, Stage::Heights);
        let mut p = Params::default();
        p.path.spacing_mm = 0.001;
        assert_eq!(check(&p, &demo(), budget).unwrap_err().0, Stage::Path);
    }
}
