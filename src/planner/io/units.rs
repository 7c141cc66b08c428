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
