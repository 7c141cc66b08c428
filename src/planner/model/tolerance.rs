//! The drawing's tolerance spec, and the admissible displacement set it gives
//! each point of the part. Every later stage uses this shape: the variant
//! method (Kuss et al. 2016, eq. 1) varies the dimensions; TC-NICP projects
//! displacements into the admissible set (Zhou et al. 2025 §2.2, generalised
//! from a single `tau`).

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Aabb, Point3, Vec3};
use serde::{Deserialize, Serialize};

/// One toleranced dimension: the distance between two datum planes normal to
/// `direction`, at positions `extent_mm[0] < extent_mm[1]` along it
/// (`u = direction · x`, in the part/CAD frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dimension {
    pub name: String,
    /// Direction the dimension is measured along (normalised on validation).
    pub direction: [f64; 3],
    /// Datum plane positions along `direction`, mm.
    pub extent_mm: [f64; 2],
    /// Nominal value `w`, mm (the extent's length).
    pub nominal_mm: f64,
    /// Lower deviation `t_l` (usually <= 0), mm.
    pub lower_mm: f64,
    /// Upper deviation `t_u`, mm.
    pub upper_mm: f64,
    /// Number of variant levels `n` for the variant method (>= 2).
    #[serde(default = "default_levels")]
    pub levels: usize,
}

fn default_levels() -> usize {
    5
}

/// The tolerance spec of a part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ToleranceSpec {
    #[serde(default)]
    pub dimensions: Vec<Dimension>,
    /// Profile tolerance: a uniform bound on warp and local form error, in
    /// any direction, mm. A spec with only this is Zhou's single `tau`.
    pub profile_mm: f64,
}

/// The admissible displacement set of one point: a box along the spec's
/// (mutually orthogonal) dimension directions, Minkowski-summed with a ball of
/// radius `profile_mm`.
#[derive(Debug, Clone, PartialEq)]
pub struct Admissible {
    /// (unit direction, lowest, highest) displacement along it, mm.
    pub axes: Vec<(Vec3, f64, f64)>,
    pub profile_mm: f64,
}

impl Admissible {
    /// The closest admissible displacement to `d` (identity when inside).
    pub fn project(&self, d: &Vec3) -> Vec3 {
        let mut boxed = Vec3::zeros();
        for (a, lo, hi) in &self.axes {
            boxed += a * a.dot(d).clamp(*lo, *hi);
        }
        // What the box cannot take (the clamped-off excess along the axes and
        // the off-axis part) is allowed up to `profile_mm`. The axes are
        // orthonormal, so this is the exact Euclidean projection.
        let mut r = d - boxed;
        let n = r.norm();
        if n > self.profile_mm {
            r *= self.profile_mm / n;
        }
        boxed + r
    }

    /// The least and the largest `d·n` over the set's displacements `d`
    /// (its support along `n` and against it), mm: the range a
    /// point-to-plane match along normal `n` can take within the set.
    pub fn along(&self, n: &Vec3) -> (f64, f64) {
        let (mut lo, mut hi) = (0.0, 0.0);
        for (a, l, h) in &self.axes {
            let c = a.dot(n);
            lo += (l * c).min(h * c);
            hi += (l * c).max(h * c);
        }
        let r = self.profile_mm * n.norm();
        (lo - r, hi + r)
    }

    /// How far `d` lies outside the set (0 when inside), mm.
    pub fn excess(&self, d: &Vec3) -> f64 {
        (d - self.project(d)).norm()
    }

    /// The largest displacement the set admits, mm (its box's far corner
    /// plus the profile).
    pub fn reach_mm(&self) -> f64 {
        self.axes
            .iter()
            .map(|(_, lo, hi)| lo.abs().max(hi.abs()).powi(2))
            .sum::<f64>()
            .sqrt()
            + self.profile_mm
    }

    pub fn contains(&self, d: &Vec3, tol_mm: f64) -> bool {
        self.excess(d) <= tol_mm
    }
}

impl Dimension {
    pub fn unit_direction(&self) -> Vec3 {
        Vec3::from(self.direction).normalize()
    }
    /// Centre `c` of the extent along the direction.
    pub fn center_mm(&self) -> f64 {
        0.5 * (self.extent_mm[0] + self.extent_mm[1])
    }
    /// Signed position `s = (u - c) / w` of a point, clamped to [-0.5, 0.5].
    pub fn signed_position(&self, p: &Point3) -> f64 {
        let u = self.unit_direction().dot(&p.coords);
        ((u - self.center_mm()) / self.nominal_mm).clamp(-0.5, 0.5)
    }
    /// The variant values `w_i = w + t_l + (t_u - t_l)/(n-1)*(i-1)`, i = 1..n
    /// (Kuss et al. 2016, eq. 1).
    pub fn variant_values(&self) -> Vec<f64> {
        let n = self.levels.max(2);
        (0..n)
            .map(|i| {
                self.nominal_mm
                    + self.lower_mm
                    + (self.upper_mm - self.lower_mm) / (n - 1) as f64 * i as f64
            })
            .collect()
    }
}

/// The general tolerance of a linear dimension of `nominal_mm`, ± mm: ISO
/// 2768-1, tolerance class m (medium), table 1 (0.5-3 mm ±0.1, to 6 ±0.1,
/// to 30 ±0.2, to 120 ±0.3, to 400 ±0.5, to 1000 ±0.8, to 2000 ±1.2, to
/// 4000 ±2; beyond, ±3 here).
pub fn iso2768_m(nominal_mm: f64) -> f64 {
    const TABLE: [(f64, f64); 8] = [
        (3.0, 0.1),
        (6.0, 0.1),
        (30.0, 0.2),
        (120.0, 0.3),
        (400.0, 0.5),
        (1000.0, 0.8),
        (2000.0, 1.2),
        (4000.0, 2.0),
    ];
    TABLE
        .iter()
        .find(|(upto, _)| nominal_mm <= *upto)
        .map_or(3.0, |t| t.1)
}

/// At most this many toleranced dimensions in a spec.
pub const MAX_DIMENSIONS: usize = 100;

impl Dimension {
    /// This dimension on its own: finite numbers, a direction, lower <=
    /// upper, at least 2 levels, a positive nominal its extent spans, within
    /// the part's box along it (`part`); what is wrong, in words.
    fn check(&self, part: Option<&Aabb>) -> std::result::Result<(), String> {
        let d = self;
        let dir = Vec3::from(d.direction);
        let vals = [
            d.nominal_mm,
            d.lower_mm,
            d.upper_mm,
            d.extent_mm[0],
            d.extent_mm[1],
            dir.x,
            dir.y,
            dir.z,
        ];
        if vals.iter().any(|v| !v.is_finite()) {
            return Err("has a non-finite number".into());
        }
        if dir.norm() < 1e-9 {
            return Err("direction has zero length".into());
        }
        if d.lower_mm > d.upper_mm {
            return Err(format!(
                "lower tolerance {} > upper tolerance {}",
                d.lower_mm, d.upper_mm
            ));
        }
        if d.levels < 2 {
            return Err(format!("needs at least 2 levels, got {}", d.levels));
        }
        if d.nominal_mm <= 0.0 {
            return Err(format!("nominal must be > 0 mm, got {}", d.nominal_mm));
        }
        if d.extent_mm[1] <= d.extent_mm[0] {
            return Err(format!(
                "extent [{}, {}] is empty",
                d.extent_mm[0], d.extent_mm[1]
            ));
        }
        let len = d.extent_mm[1] - d.extent_mm[0];
        if (len - d.nominal_mm).abs() > 1e-3 * d.nominal_mm.max(1.0) {
            return Err(format!(
                "extent spans {len} mm but the nominal is {} mm",
                d.nominal_mm
            ));
        }
        if -d.lower_mm >= d.nominal_mm {
            return Err("lower tolerance would make the dimension <= 0".into());
        }
        if let Some(b) = part {
            let a = dir.normalize();
            let corners = (0..8).map(|k| {
                Vec3::new(
                    if k & 1 == 1 { b.max.x } else { b.min.x },
                    if k & 2 == 2 { b.max.y } else { b.min.y },
                    if k & 4 == 4 { b.max.z } else { b.min.z },
                )
                .dot(&a)
            });
            let (lo, hi) = corners.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), u| {
                (l.min(u), h.max(u))
            });
            let slack = 1e-3 * (hi - lo).max(1.0);
            if d.extent_mm[0] < lo - slack || d.extent_mm[1] > hi + slack {
                return Err(format!("extent [{}, {}] mm lies outside the part, which spans [{lo:.3}, {hi:.3}] mm along it", d.extent_mm[0], d.extent_mm[1]));
            }
        }
        Ok(())
    }
}

impl ToleranceSpec {
    /// Where the drawing gives no other: the part's length, width and
    /// height (its bounding box along x, y, z, part frame) at the general
    /// tolerances of ISO 2768-1 class m ([`iso2768_m`]), 5 / 5 / 3 variant
    /// levels, and a 0.5 mm profile tolerance. A new job starts with it,
    /// for the operator to replace by the drawing's.
    pub fn general(part: &Aabb) -> Self {
        let e = part.extent();
        let dim = |name: &str, axis: usize, levels: usize| {
            let mut d = [0.0; 3];
            d[axis] = 1.0;
            let w = e[axis];
            let t = iso2768_m(w);
            Dimension {
                name: name.into(),
                direction: d,
                extent_mm: [part.min[axis], part.max[axis]],
                nominal_mm: w,
                lower_mm: -t,
                upper_mm: t,
                levels,
            }
        };
        ToleranceSpec {
            dimensions: (0..3)
                .filter(|&k| e[k] > 0.5)
                .map(|k| {
                    dim(
                        ["length", "width", "height"][k],
                        k,
                        if k < 2 { 5 } else { 3 },
                    )
                })
                .collect(),
            profile_mm: 0.5,
        }
    }

    /// Reads a tolerances file (TOML, as a job's `[tolerances]`: what
    /// `deburr synth` writes as tolerances.toml) and checks it, against the
    /// part's bounding box where given; errors name the file.
    pub fn load(path: &std::path::Path, part: Option<&Aabb>) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let spec: ToleranceSpec = toml::from_str(&text)
            .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
        spec.validate(part)
            .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
        Ok(spec)
    }

    /// A spec of a profile tolerance alone: Zhou 2025's uniform `tau`.
    pub fn uniform(tau_mm: f64) -> Self {
        ToleranceSpec {
            dimensions: Vec::new(),
            profile_mm: tau_mm,
        }
    }

    /// Checks the spec, and, given the part's bounding box, that every extent
    /// lies inside the part.
    pub fn validate(&self, part: Option<&Aabb>) -> Result<()> {
        let bad = |d: &Dimension, msg: String| {
            Err(Error::invalid(format!("tolerance `{}`: {msg}", d.name)))
        };
        if !(self.profile_mm.is_finite() && self.profile_mm >= 0.0) {
            return Err(Error::invalid(format!(
                "profile tolerance must be a finite value >= 0 mm, got {}",
                self.profile_mm
            )));
        }
        // Each dimension is weighed against the whole CAD (its influence on
        // the contact contour): a drawing's few dozen, not a generated list.
        if self.dimensions.len() > MAX_DIMENSIONS {
            return Err(Error::invalid(format!(
                "tolerances: {} dimensions; at most {MAX_DIMENSIONS} (the dimensions the drawing tolerances that can move the parting line)",
                self.dimensions.len()
            )));
        }
        for (i, d) in self.dimensions.iter().enumerate() {
            if let Err(m) = d.check(part) {
                return bad(d, m);
            }
            let dir = Vec3::from(d.direction);
            for e in &self.dimensions[..i] {
                let c = e.unit_direction().dot(&dir.normalize()).abs();
                if c > 1e-6 && c < 1.0 - 1e-6 {
                    return bad(
                        d,
                        format!(
                            "direction is neither parallel nor orthogonal to `{}`'s",
                            e.name
                        ),
                    );
                }
            }
        }
        Ok(())
    }

    /// The admissible displacement set of point `p` of the centred part: along
    /// each dimension between `min(t_l*s, t_u*s)` and `max(t_l*s, t_u*s)`,
    /// `s = (u - c)/w`, plus the profile tolerance in any direction.
    /// Dimensions along the same direction are combined by their hull
    /// (conservative). Call [`ToleranceSpec::validate`] first.
    pub fn admissible(&self, p: &Point3) -> Admissible {
        let mut axes: Vec<(Vec3, f64, f64)> = Vec::new();
        for d in &self.dimensions {
            let mut a = d.unit_direction();
            let s = d.signed_position(p);
            let (mut lo, mut hi) = (
                (d.lower_mm * s).min(d.upper_mm * s),
                (d.lower_mm * s).max(d.upper_mm * s),
            );
            if let Some(ax) = axes.iter_mut().find(|ax| ax.0.dot(&a).abs() > 0.5) {
                if ax.0.dot(&a) < 0.0 {
                    a = -a;
                    (lo, hi) = (-hi, -lo);
                }
                ax.1 = ax.1.min(lo);
                ax.2 = ax.2.max(hi);
            } else {
                axes.push((a, lo, hi));
            }
        }
        Admissible {
            axes,
            profile_mm: self.profile_mm,
        }
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn general_tolerances_follow_iso_2768_m() {
        assert_eq!(iso2768_m(2.0), 0.1);
        assert_eq!(iso2768_m(30.0), 0.2);
        assert_eq!(iso2768_m(30.1), 0.3);
        assert_eq!(iso2768_m(150.0), 0.5);
        assert_eq!(iso2768_m(999.0), 0.8);
        let b = Aabb {
            min: Point3::new(-75.0, -50.0, 0.0),
            max: Point3::new(75.0, 50.0, 40.0),
        };
        let s = ToleranceSpec::general(&b);
        s.validate(Some(&b)).unwrap();
        let got: Vec<(f64, f64, f64)> = s
            .dimensions
            .iter()
            .map(|d| (d.nominal_mm, d.lower_mm, d.upper_mm))
            .collect();
        assert_eq!(
            got,
            vec![(150.0, -0.5, 0.5), (100.0, -0.3, 0.3), (40.0, -0.3, 0.3)]
        );
        assert_eq!(s.profile_mm, 0.5);
    }

    use super::*;

    fn spec() -> ToleranceSpec {
        ToleranceSpec {
            dimensions: vec![
                Dimension {
                    name: "length".into(),
                    direction: [1.0, 0.0, 0.0],
                    extent_mm: [-75.0, 75.0],
                    nominal_mm: 150.0,
                    lower_mm: -3.0,
                    upper_mm: 4.5,
                    levels: 5,
                },
                Dimension {
                    name: "width".into(),
                    direction: [0.0, 2.0, 0.0],
                    extent_mm: [-50.0, 50.0],
                    nominal_mm: 100.0,
                    lower_mm: -1.0,
                    upper_mm: 1.0,
                    levels: 3,
                },
            ],
            profile_mm: 0.5,
        }
    }

    #[test]
    fn a_generated_list_of_dimensions_is_refused() {
        let mut s = spec();
        let d = s.dimensions[0].clone();
        s.dimensions = vec![d; MAX_DIMENSIONS + 1];
        let e = s.validate(None).unwrap_err().to_string();
        assert!(
            e.contains("101 dimensions") && e.contains("at most 100"),
            "{e}"
        );
    }

    #[test]
    fn variant_values_follow_kuss_eq1() {
        let d = &spec().dimensions[0];
        let v = d.variant_values();
        assert_eq!(v.len(), 5);
        assert!((v[0] - 147.0).abs() < 1e-12);
        assert!((v[4] - 154.5).abs() < 1e-12);
        assert!((v[2] - 150.75).abs() < 1e-12);
    }

    #[test]
    fn admissible_bounds_at_ends_and_centre() {
        let s = spec();
        s.validate(None).unwrap();
        // At the +x end, s = 0.5: x may move between -1.5 and +2.25, plus 0.5 profile.
        let a = s.admissible(&Point3::new(75.0, 0.0, 10.0));
        assert!(a.contains(&Vec3::new(2.25 + 0.49, 0.0, 0.0), 1e-12));
        assert!(!a.contains(&Vec3::new(2.25 + 0.51, 0.0, 0.0), 1e-12));
        assert!(a.contains(&Vec3::new(-1.5 - 0.49, 0.0, 0.0), 1e-12));
        // z is not toleranced: only the profile.
        assert!(a.contains(&Vec3::new(0.0, 0.0, 0.5), 1e-12));
        assert!(!a.contains(&Vec3::new(0.0, 0.0, 0.6), 1e-12));
        // At the -x end the signs swap: -2.25 .. +1.5.
        let b = s.admissible(&Point3::new(-75.0, 0.0, 0.0));
        assert!(b.contains(&Vec3::new(-2.7, 0.0, 0.0), 1e-12));
        assert!(!b.contains(&Vec3::new(2.1, 0.0, 0.0), 1e-12));
        // Projection lands on the boundary and is idempotent.
        let d = Vec3::new(5.0, 3.0, 1.0);
        let p = a.project(&d);
        assert!((a.excess(&p)).abs() < 1e-12);
        assert!((a.project(&p) - p).norm() < 1e-12);
        // A uniform tau is a ball.
        let u = ToleranceSpec::uniform(1.0).admissible(&Point3::origin());
        assert!((u.project(&Vec3::new(3.0, 4.0, 0.0)) - Vec3::new(0.6, 0.8, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn validation_errors() {
        let mut s = spec();
        s.dimensions[0].lower_mm = 5.0;
        assert!(s
            .validate(None)
            .unwrap_err()
            .to_string()
            .contains("lower tolerance"));
        let mut s = spec();
        s.dimensions[1].levels = 1;
        assert!(s.validate(None).is_err());
        let mut s = spec();
        s.dimensions[1].direction = [0.0; 3];
        assert!(s
            .validate(None)
            .unwrap_err()
            .to_string()
            .contains("zero length"));
        let mut s = spec();
        s.dimensions[1].direction = [1.0, 1.0, 0.0];
        assert!(s.validate(None).is_err());
        let part = Aabb {
            min: Point3::new(-10.0, -50.0, 0.0),
            max: Point3::new(10.0, 50.0, 5.0),
        };
        assert!(spec()
            .validate(Some(&part))
            .unwrap_err()
            .to_string()
            .contains("outside the part"));
    }
}
