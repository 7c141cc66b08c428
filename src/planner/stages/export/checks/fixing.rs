//! Whether the scan fixes the part's pose where the path depends on it
//! (issue 38, parts that slide): the motions the seen CAD surface leaves
//! unfixed ([`fixing`]), and how far each could move the contact contour
//! across its walls over the part's own size (a part cannot slide further
//! than that and still lie on its scan).

use crate::planner::algorithms::localise::fixing;
use crate::planner::model::params::CheckParams;
use crate::planner::stages::export::checks::check::{Check, Verdict};
use crate::planner::stages::export::ExportInput;
use parry3d_f64::query::PointQueryWithLocation;

/// `is_seen`: which template nodes the scan sees (as the coverage reads them).
pub fn fixed(i: &ExportInput, cp: &CheckParams, is_seen: &[bool]) -> Check {
    let ps = &i.segment.part;
    // The CAD surface the scan sees.
    let t = &ps.template;
    let (mut seen, mut normals) = (Vec::new(), Vec::new());
    for ((x, n), _) in t
        .nodes
        .iter()
        .zip(&t.normals)
        .zip(is_seen)
        .filter(|(_, s)| **s)
    {
        seen.push(*x);
        normals.push(*n);
    }
    let size = i.inputs.cad.aabb().map_or(0.0, |b| (b.max - b.min).norm());
    let path = i.path;
    let weak = fixing::unfixed(&seen, &normals);
    // The wall's 3D normal at each contact point: the nominal CAD's face
    // nearest it (the in-plane normal where none is within 5 mm).
    let wall: Vec<_> = if weak.is_empty() {
        Vec::new()
    } else {
        let faces = i.inputs.cad.face_normals();
        path.contact
            .iter()
            .zip(&path.normal)
            .map(|(x, m)| {
                ps.cad_query
                    .project_local_point_and_get_location_with_max_dist(x, false, 5.0)
                    .and_then(|(_, (tri, _))| faces.get(tri as usize).copied())
                    .unwrap_or(*m)
            })
            .collect()
    };
    let worst = weak
        .iter()
        .map(|u| {
            (
                fixing::path_shift(u, &path.contact, &wall, &path.normal) * size,
                u,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let value = worst.map_or(0.0, |w| w.0);
    let mut c = Check::new(
        "localisation.fixed",
        "how far the contact contour could move across its walls along a motion the scan does not fix (over the part's size)",
        value,
        "<=",
        cp.max_unfixed_path_mm,
        "mm",
    );
    c.detail = match worst {
        None => format!(
            "the scan fixes every motion of the part ({} seen template nodes)",
            seen.len()
        ),
        Some((v, u)) => {
            let what = u.describe();
            let info = format!("{:.2} %", 100.0 * u.relative);
            if c.failed() {
                format!(
                    "the scan does not fix {what} (its information {info} of the strongest direction's): the path moves up to {v:.1} mm across its walls with it; a view of the faces that would stop that motion fixes it"
                )
            } else {
                // Not fixed, but the path does not depend on it.
                if c.verdict == Verdict::Pass {
                    c.verdict = Verdict::Marginal;
                }
                format!(
                    "the scan does not fix {what} (its information {info} of the strongest direction's); the path does not depend on it (it moves along its walls, at most {v:.2} mm across)"
                )
            }
        }
    };
    c
}
