//! Length units of files, and the guess from a cloud's extent.

use crate::planner::geometry::math::Aabb;
use serde::{Deserialize, Serialize};

/// Length unit of a file's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    Mm,
    M,
    In,
    /// Guess from the bounding box (see [`guess_units`]).
    #[default]
    Auto,
}

impl Units {
    /// Factor from this unit to mm (`Auto` has none).
    pub fn to_mm(self) -> Option<f64> {
        match self {
            Units::Mm => Some(1.0),
            Units::M => Some(1000.0),
            Units::In => Some(25.4),
            Units::Auto => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::M => "m",
            Units::In => "in",
            Units::Auto => "auto",
        }
    }
}

impl std::str::FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "mm" => Ok(Units::Mm),
            "m" => Ok(Units::M),
            "in" | "inch" => Ok(Units::In),
            "auto" => Ok(Units::Auto),
            _ => Err(format!("unknown units `{s}` (use mm, m, in or auto)")),
        }
    }
}

impl std::fmt::Display for Units {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Guesses a file's unit from the largest extent of its bounding box, for
/// parts of the size a deburring cell handles (about 25 mm to 1 m): below 1
/// it is metres, below 40 inches, otherwise mm. Returns the unit and
/// the reason, to be shown to the user.
pub fn guess_units(bbox: Option<&Aabb>) -> (Units, String) {
    let Some(b) = bbox else {
        return (Units::Mm, "no points: assumed mm".into());
    };
    let e = b.extent();
    let l = e.x.max(e.y).max(e.z);
    if l < 2.0 {
        (
            Units::M,
            format!("largest extent {l:.4} < 2: guessed metres"),
        )
    } else if l < 40.0 {
        (
            Units::In,
            format!("largest extent {l:.3} in [2, 40): guessed inches"),
        )
    } else {
        (
            Units::Mm,
            format!("largest extent {l:.1} >= 40: guessed mm"),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::geometry::math::Point3;

    #[test]
    fn unit_guess_by_extent() {
        let b = |l: f64| Aabb {
            min: Point3::origin(),
            max: Point3::new(l, l / 2.0, l / 4.0),
        };
        assert_eq!(guess_units(Some(&b(0.155))).0, Units::M);
        assert_eq!(guess_units(Some(&b(5.0))).0, Units::In);
        assert_eq!(guess_units(Some(&b(150.0))).0, Units::Mm);
        assert_eq!("IN".parse::<Units>().unwrap(), Units::In);
        assert!("furlong".parse::<Units>().is_err());
    }
}

/// The bulk of a set of points: per axis the 1st and 99th percentiles
/// (min, max), so a few far points do not count.
pub fn bulk_box(points: &[crate::planner::geometry::math::Point3]) -> Option<([f64; 3], [f64; 3])> {
    if points.is_empty() {
        return None;
    }
    // At most ~100k samples, evenly strided.
    let stride = (points.len() / 100_000).max(1);
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for a in 0..3 {
        let mut v: Vec<f64> = points.iter().step_by(stride).map(|p| p[a]).collect();
        v.sort_by(f64::total_cmp);
        let k = v.len() / 100;
        lo[a] = v[k];
        hi[a] = v[v.len() - 1 - k];
    }
    Some((lo, hi))
}

/// The diagonal of the bulk box, mm.
pub fn bulk_size(points: &[crate::planner::geometry::math::Point3]) -> f64 {
    bulk_box(points).map_or(0.0, |(lo, hi)| {
        ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt()
    })
}

/// Whether a scan `scan_mm` across (its bulk, in mm as read in `units`)
/// can be a scan of a CAD `cad_mm` across: a scan 12 times smaller than
/// the part, or 300 times larger, was read in the wrong unit. Returns the
/// message with the likely fix (the unit that brings the two nearest).
pub fn scale_mismatch(cad_mm: f64, scan_mm: f64, units: Units) -> Option<String> {
    if !(cad_mm > 0.0 && scan_mm > 0.0) {
        return None;
    }
    let r = scan_mm / cad_mm;
    if (1.0 / 12.0..=300.0).contains(&r) {
        return None;
    }
    let s = units.to_mm().unwrap_or(1.0);
    let best = [Units::Mm, Units::In, Units::M]
        .into_iter()
        .min_by(|a, b| {
            let ra = (r * a.to_mm().unwrap_or(1.0) / s).ln().abs();
            let rb = (r * b.to_mm().unwrap_or(1.0) / s).ln().abs();
            ra.total_cmp(&rb)
        })
        .unwrap_or(Units::Mm);
    let looks = match best {
        Units::M => "metres",
        Units::In => "inches",
        _ => "millimetres",
    };
    let fix = if best != units && best != Units::Auto {
        format!(
            "the scan looks like {looks}: units = \"{}\" in its [[scans]] entry",
            best.name()
        )
    } else {
        "check the units of both files".to_string()
    };
    Some(format!(
        "read as {units}, the scan is {scan_mm:.4} mm across and the CAD {cad_mm:.1} mm ({:.4}x): {fix}; or, if the scan is right, the CAD's [cad] units are wrong",
        r
    ))
}

#[cfg(test)]
mod scale_tests {
    use super::*;

    #[test]
    fn a_thousand_or_25_4_times_off_is_named_with_its_fix() {
        // A 150 mm part scanned in metres, read as mm: 0.15 "mm" across.
        let m = scale_mismatch(150.0, 0.15, Units::Mm).unwrap();
        assert!(m.contains("units = \"m\""), "{m}");
        // Scanned in mm, declared metres: 150 m across.
        let m = scale_mismatch(150.0, 150_000.0, Units::M).unwrap();
        assert!(m.contains("units = \"mm\""), "{m}");
        // Scanned in inches, read as mm: 5.9 mm across.
        let m = scale_mismatch(150.0, 150.0 / 25.4, Units::Mm).unwrap();
        assert!(m.contains("units = \"in\""), "{m}");
        // Scanned in mm, declared inches: 3810 mm (25.4x) is a scene, not
        // an error; metres read as inches 0.15 * 25.4 mm is.
        assert!(scale_mismatch(150.0, 3810.0, Units::In).is_none());
        let m = scale_mismatch(150.0, 3.81, Units::In).unwrap();
        assert!(m.contains("units = \"m\""), "{m}");
        // A partial view or a scene with the part in it: fine.
        for r in [0.1, 0.5, 1.0, 3.0, 40.0] {
            assert!(scale_mismatch(150.0, 150.0 * r, Units::Mm).is_none(), "{r}");
        }
    }

    #[test]
    fn the_bulk_ignores_a_far_point() {
        use crate::planner::geometry::math::Point3;
        let mut p: Vec<Point3> = (0..1000)
            .map(|i| Point3::new((i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64))
            .collect();
        p.push(Point3::new(1e30, 0.0, 0.0));
        let s = bulk_size(&p);
        assert!(s < 20.0, "{s}");
    }
}
