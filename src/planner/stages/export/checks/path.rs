//! The path on the part: the contact contour against the nominal section
//! (both ways, within what the tolerances allow) and against the scanned
//! wall beside the flash.

use crate::planner::algorithms::offset::{self, P2};
use crate::planner::algorithms::{scan_wall, wall};
use crate::planner::geometry::math::{plane_basis, Point3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::params::CheckParams;
use crate::planner::model::remedy::Action;
use crate::planner::stages::export::checks::check::{
    self, rescan_remedy, scan_cannot_show, scan_uncertainty_mm, share_passes_with, Check, Verdict,
};
use crate::planner::stages::export::checks::unseen;
use crate::planner::stages::export::ExportInput;

pub fn path_on_part(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
    let mut out: Vec<Check> = follows_section(i, cp).into_iter().collect();
    out.extend(on_scanned_wall(i, cp));
    out.extend(at_scanned_wall(i, cp));
    out
}

/// Contact points against the nominal section, both ways (none without a
/// nominal section of at least 3 points).
fn follows_section(i: &ExportInput, cp: &CheckParams) -> Option<Check> {
    let path = i.path;
    let spec = &i.inputs.tolerances;
    let nl = path.nominal_loop.as_ref().filter(|l| l.points.len() >= 3)?;
    let a = path.axis();
    let (u, v) = plane_basis(&a);
    let uv = |p: &Point3| -> P2 { [p.coords.dot(&u), p.coords.dot(&v)] };
    let nom: Vec<P2> = nl.points.iter().map(uv).collect();
    let con: Vec<P2> = path.contact.iter().map(uv).collect();
    let far = 50.0;
    let g_nom = offset::SegmentGrid::new(&nom, nl.closed, 2.0);
    let g_con = offset::SegmentGrid::new(&con, path.closed, 2.0);
    let mut worst = f64::NEG_INFINITY;
    let mut bad = Vec::new();
    for (k, c) in con.iter().enumerate() {
        let bound = spec.admissible(&path.nominal[k]).reach_mm() + cp.section_slack_mm;
        let d = offset::distance(&g_nom, *c, far);
        worst = worst.max(d - bound);
        if d > bound {
            bad.push(k);
        }
    }
    let mut missed = 0usize;
    // The whole contour (the bridged spans too) and each point's arc
    // length: a section point whose nearest contour point lies in a
    // span the tool bridges is contour it does not follow, by design
    // (the span is reported).
    let full: Vec<P2> = path.contour.iter().map(uv).collect();
    let in_bridged = |q: &P2| {
        let nearest = full
            .iter()
            .enumerate()
            .map(|(k, f)| (k, (f[0] - q[0]).powi(2) + (f[1] - q[1]).powi(2)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k);
        nearest
            .and_then(|k| path.contour_s_mm.get(k))
            .is_some_and(|s| path.uncut_at(*s))
    };
    for (q, p3) in nom.iter().zip(&nl.points) {
        let bound = spec.admissible(p3).reach_mm() + cp.section_slack_mm;
        let d = offset::distance(&g_con, *q, far);
        if d > bound && !in_bridged(q) {
            worst = worst.max(d - bound);
            missed += 1;
        }
    }
    let c = Check::new(
        "path.follows_section",
        "largest distance between the contour and the nominal section beyond what the tolerances allow",
        worst,
        "<=",
        0.0,
        "mm",
    );
    let c = if c.failed() {
        c.detail(format!(
            "{} contact point(s) off the nominal section and {missed} section point(s) far from the contour: the path chords across the part or skips part of it",
            bad.len()
        ))
        .targets(bad)
    } else {
        c
    };
    // A zero limit cannot be "marginal".
    let mut c = c;
    if c.verdict == Verdict::Marginal {
        c.verdict = Verdict::Pass;
    }
    Some(c)
}

/// Contact points on the wall of the scanned part: the nearest non-burr
/// points above and below the flash (within a slab along the axis),
/// measured across the axis (none without scan points).
fn on_scanned_wall(i: &ExportInput, cp: &CheckParams) -> Option<Check> {
    let path = i.path;
    let seg = i.segment;
    if seg.data_points.is_empty() {
        return None;
    }
    let a = path.axis();
    let slab = 8.0;
    let limit = cp.max_contact_to_scan_mm;
    let cap = limit + slab + 10.0;
    // The prepared points clear of the flash, and the wall at full
    // resolution: the voxels (1 mm) and the margin they keep from the burr
    // points leave a sparsely sampled wall unread that the scan shows. Each
    // read on its own, the nearer kept (more points never read farther).
    let wall = check::wall_scan_near(seg, &path.contact, &a, limit + 1.0);
    let sets: Vec<(KdTree, &[Point3])> = [seg.data_points.as_slice(), wall.as_slice()]
        .into_iter()
        .filter(|p| !p.is_empty())
        .map(|p| (KdTree::new(p), p))
        .collect();
    // A contact point in a span the tool does not cut (bridged, or passed
    // off the wall under an overhang) is not followed: its wall need not
    // be seen.
    let followed = |k: usize| path.s_mm.get(k).is_none_or(|s| !path.uncut_at(*s));
    let ks: Vec<usize> = (0..path.contact.len()).filter(|&k| followed(k)).collect();
    // Per followed contact point, the nearest across the axis and where.
    let near: Vec<(f64, Option<Point3>)> = ks
        .iter()
        .map(|&k| {
            let c = &path.contact[k];
            (sets.iter())
                .flat_map(|(tree, pts)| {
                    (tree.knn(c, 96).into_iter())
                        .filter(|nb| nb.dist < cap)
                        .filter_map(|nb| {
                            let v = pts[nb.index] - c;
                            let h = v.dot(&a);
                            (h.abs() <= slab).then(|| ((v - a * h).norm(), Some(pts[nb.index])))
                        })
                })
                .fold((cap, None), |m, x| if x.0 < m.0 { x } else { m })
        })
        .collect();
    let d: Vec<f64> = near.iter().map(|n| n.0).collect();
    let worst = d.iter().copied().fold(0.0, f64::max);
    let bad: Vec<usize> = (0..d.len())
        .filter(|&j| d[j] > limit)
        .map(|j| ks[j])
        .collect();
    let c = Check::new(
        "path.on_scanned_wall",
        "largest distance across the tool axis from a contact point to the scanned wall",
        worst,
        "<=",
        limit,
        "mm",
    );
    // The typical distance where the wall is seen (a plan off the real
    // wall by a millimetre can keep its largest under the limit; issue 38
    // measures this before it judges anything).
    let mut seen: Vec<f64> = d.iter().copied().filter(|x| *x < cap).collect();
    seen.sort_by(f64::total_cmp);
    let typical = if seen.is_empty() {
        "no contact point sees the wall".to_string()
    } else {
        format!(
            "median {:.3} mm over the {} of {} followed contact points that see the wall",
            seen[seen.len() / 2],
            seen.len(),
            d.len()
        )
    };
    let elsewhere = if c.failed() {
        unseen::elsewhere_note(i, &near, &ks, limit)
    } else {
        String::new()
    };
    Some(if c.failed() {
        c.detail(format!(
            "{} contact point(s) have no scan point of the part's wall beside them (within {slab} mm along the axis): the path is off the part, or the scan does not show the wall there (too sparse, hidden by the flash){}{}; {typical}",
            bad.len(),
            unseen::step_note(i, &bad),
            elsewhere
        ))
        .remedy_of(match unseen::missing_view(i, &bad) {
            Some(v) => v.remedy(),
            None => (Action::Operator, "add a view that sees the part's wall at the plane beside the contact points the check lists (its targets): no view round them sees it past the CAD".to_string()),
        })
        .targets(bad)
    } else {
        c.detail(typical)
    })
}

/// The scanned wall's offset from each of the file's side points: read
/// through the nominal CAD where it has the wall beside the scan, else on
/// the scan's own wall points (their tangent lines). The nominal CAD, not
/// the adapted one: at the flash the adapted model has no data to fit and
/// follows its regularisation (T-LESS 5 seed 1: it reads the wall 0.07 mm
/// out at the median and up to 0.26 mm against the truth, and the nominal
/// -0.05 / 0.09 mm); the nominal's shape is independent of the fit. The
/// path stage's refinement reads the wall the same way.
fn side_offsets(i: &ExportInput, side: &[Point3], max_mm: f64) -> Vec<Option<f64>> {
    let seg = i.segment;
    let scan = check::wall_scan(seg);
    let sources = scan_wall::WallSources {
        cad: &i.inputs.cad,
        scan: &scan,
        points: &seg.data_points,
        normals: &seg.data_normals,
    };
    sources.offsets(side, &i.path.normal, &i.path.axis(), max_mm)
}

/// The file's side at the followed contact points against the wall the
/// scan shows beside the flash: the median offset of the wall points above and below each along
/// its outward normal (positive: the wall lies farther out), median-filtered
/// along the contour, as the path's refinement measures it. Two checks:
/// the wall lies at most `max_wall_gap_mm` farther out anywhere (farther,
/// the file cuts into the part), and of the contact points that see the
/// wall at most `max_off_wall_share` are farther than that gap (farther in, the
/// file passes the flash's root by). None without scan points or where no
/// followed contact point sees the wall (the check above refuses that).
fn at_scanned_wall(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
    let (path, seg) = (i.path, i.segment);
    let a = path.axis();
    // Where the file's side meets the plane: the TCP brought to its
    // contact point's height and back by the radius (the body clearance
    // may have stepped the tool out from its contact point).
    let r = path.params.tool_radius_mm;
    let side: Vec<Point3> = path
        .contact
        .iter()
        .zip(&path.tcp)
        .zip(&path.normal)
        .map(|((c, t), n)| t - a * (t - c).dot(&a) - n * r)
        .collect();
    let raw = side_offsets(i, &side, cp.max_contact_to_scan_mm);
    let off = wall::filtered(&raw, path.closed);
    let followed = |k: usize| path.s_mm.get(k).is_none_or(|s| !path.uncut_at(*s));
    let seen: Vec<(usize, f64)> = off
        .iter()
        .enumerate()
        .filter(|(k, _)| followed(*k))
        .filter_map(|(k, o)| o.map(|o| (k, o)))
        .collect();
    if seen.is_empty() {
        return Vec::new();
    }
    // Conformance shown only with the measurement's own uncertainty to
    // spare.
    let u = scan_uncertainty_mm(seg);
    let spec = cp.max_wall_gap_mm;
    let gap = (spec - u).max(0.0);
    let mut abs: Vec<f64> = seen.iter().map(|(_, o)| o.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let median = abs[abs.len() / 2];
    let of = seen.len();
    // Farther out.
    let out_bad: Vec<usize> = seen
        .iter()
        .filter(|(_, o)| *o > gap)
        .map(|(k, _)| *k)
        .collect();
    let worst_out = seen.iter().map(|(_, o)| *o).fold(0.0, f64::max);
    let into = Check::new(
        "path.into_scanned_wall",
        "largest distance the scanned wall beside the flash lies farther out than the file's side (it cuts into the part by as much), against the gap less the scan's uncertainty",
        worst_out,
        "<=",
        gap,
        "mm",
    );
    let within = format!("{spec} mm less the scan's uncertainty {u:.2} mm (2 x its scatter)");
    let cannot = scan_cannot_show(spec, u).map_or(String::new(), |c| format!("{c}; "));
    let words = format!(
        "{cannot}{} of {of} contact point(s) that see the wall have it more than {within} farther out; median offset {median:.3} mm either way",
        out_bad.len()
    );
    let into = if into.failed() {
        into.detail(words).targets(out_bad)
    } else {
        into.detail(words)
    };
    // Farther in, or out: off the wall.
    let bad: Vec<usize> = seen
        .iter()
        .filter(|(_, o)| o.abs() > gap)
        .map(|(k, _)| *k)
        .collect();
    let worst_in = seen.iter().map(|(_, o)| -*o).fold(0.0, f64::max);
    let at = Check::new(
        "path.at_scanned_wall",
        "share of the followed contact points that see the scanned wall where the file's side is more than the gap off it",
        bad.len() as f64 / of as f64,
        "<=",
        cp.max_off_wall_share,
        "",
    );
    let words = format!(
        "{cannot}{} of {of} contact point(s) that see the wall are more than {within} off it (the wall up to {worst_in:.2} mm farther in: the file passes the flash's root by there); median {median:.3} mm",
        bad.len()
    );
    let at_passes_with = share_passes_with(&abs, cp.max_off_wall_share, spec);
    let at = if at.failed() {
        rescan_remedy(at.detail(words).targets(bad), seg, spec, at_passes_with)
    } else {
        at.detail(words)
    };
    vec![rescan_remedy(into, seg, spec, spec - worst_out), at]
}
