//! Tolerance-variant detection (Kuss, Drust, Verl 2016): CAD variants from
//! the drawing's dimensional tolerances, each matched to the scan by GICP,
//! ranked by a similarity score; the best one is the model of the part.
//!
//! **Variant stretch.** A dimension `d` (direction `a`, datum planes at
//! `u = a·x` in `[u0, u1]`, nominal `w = u1 - u0`, centre `c`) at the value
//! `w_i` moves every point by `a * (w_i - w)/w * (a·x - c)`: a uniform scale
//! along `a` anchored at the centre of the extent, so both datum planes move
//! by `(w_i - w)/2` in opposite directions and the variant stays centred on
//! the nominal, as the part's best-fit placement does. Dimensions along
//! orthogonal directions compose (their stretches commute).

use crate::planner::algorithms::registration::{align, Kernel, LocalParams, Source, Target};
use crate::planner::algorithms::section;

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Task};
use crate::planner::geometry::math::{Iso3, Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::params::Cost;
use crate::planner::model::params::VariantParams;
use crate::planner::model::tolerance::{Dimension, ToleranceSpec};
use nalgebra::Matrix3;
use rayon::prelude::*;
use serde::Serialize;

/// The stretch of one dimension to the value `w_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stretch {
    pub axis: Vec3,
    pub centre: f64,
    /// `(w_i - w) / w`.
    pub strain: f64,
}

impl Stretch {
    pub fn of(d: &Dimension, value_mm: f64) -> Self {
        Stretch {
            axis: d.unit_direction(),
            centre: d.center_mm(),
            strain: (value_mm - d.nominal_mm) / d.nominal_mm,
        }
    }
    pub fn apply(&self, p: &Point3) -> Point3 {
        p + self.axis * (self.strain * (self.axis.dot(&p.coords) - self.centre))
    }
    /// Normals map by the inverse transpose of `I + s a aᵀ`.
    pub fn normal(&self, n: &Vec3) -> Vec3 {
        let k = self.strain / (1.0 + self.strain);
        (n - self.axis * (k * self.axis.dot(n)))
            .try_normalize(1e-12)
            .unwrap_or(*n)
    }
}

/// A variant: one level per varied dimension.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Variant {
    /// (dimension, level index 0..n, value mm) per varied dimension.
    pub levels: Vec<(String, usize, f64)>,
    #[serde(skip)]
    pub stretches: Vec<Stretch>,
}

impl Variant {
    pub fn apply(&self, p: &Point3) -> Point3 {
        self.stretches.iter().fold(*p, |q, s| s.apply(&q))
    }
    pub fn normal(&self, n: &Vec3) -> Vec3 {
        self.stretches.iter().fold(*n, |m, s| s.normal(&m))
    }
    pub fn mesh(&self, m: &TriMesh) -> TriMesh {
        TriMesh::new(
            m.vertices.iter().map(|p| self.apply(p)).collect(),
            m.triangles.clone(),
        )
    }
    /// What the tolerances leave after this variant (the hybrid method's
    /// residual spec): each varied dimension within half a level step of
    /// the chosen level, the others and the profile as drawn.
    pub fn residual_spec(&self, spec: &ToleranceSpec) -> ToleranceSpec {
        let mut residual = spec.clone();
        for dim in &mut residual.dimensions {
            if self.levels.iter().any(|l| l.0 == dim.name) {
                let h = (dim.upper_mm - dim.lower_mm) / (dim.levels.max(2) - 1) as f64;
                dim.lower_mm = -0.5 * h;
                dim.upper_mm = 0.5 * h;
            }
        }
        residual
    }
    pub fn label(&self) -> String {
        self.levels
            .iter()
            .map(|(n, _, v)| format!("{n}={v:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// How far a dimension's tolerance band moves the contact contour.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Influence {
    pub dimension: String,
    /// Largest in-plane move of the contour at either end of the band, mm.
    pub contour_shift_mm: f64,
    pub varied: bool,
}

/// The contact contour of `mesh` by `plane`, resampled, by the path's own
/// rule ([`section::contour`]: coplanar faces handled, the loop of largest
/// area), so a dimension's influence is measured on the contour the path
/// follows (before issue 38 the variants took the longest loop).
fn contour(mesh: &TriMesh, plane: &Plane, spacing: f64) -> Vec<Point3> {
    section::contour(mesh, plane, spacing)
        .map(|c| c.0)
        .unwrap_or_default()
}

/// Each dimension's influence on the contact contour (plane ∩ CAD): the
/// largest distance from the nominal contour to the contour of the variant
/// at the band's lower and upper end.
pub fn influence(cad: &TriMesh, plane: &Plane, spec: &ToleranceSpec) -> Vec<(String, f64)> {
    let nominal = contour(cad, plane, 1.0);
    spec.dimensions
        .par_iter()
        .map(|d| {
            let mut shift: f64 = 0.0;
            for v in [d.nominal_mm + d.lower_mm, d.nominal_mm + d.upper_mm] {
                let s = Stretch::of(d, v);
                let m = TriMesh::new(
                    cad.vertices.iter().map(|p| s.apply(p)).collect(),
                    cad.triangles.clone(),
                );
                let c = contour(&m, plane, 0.1);
                if c.is_empty() || nominal.is_empty() {
                    continue;
                }
                let t = KdTree::new(&c);
                for p in &nominal {
                    if let Some(nb) = t.nearest(p) {
                        shift = shift.max(nb.dist);
                    }
                }
            }
            (d.name.clone(), shift)
        })
        .collect()
}

/// Which dimensions to vary, and each one's influence.
pub fn choose_dimensions(
    cad: &TriMesh,
    plane: &Plane,
    spec: &ToleranceSpec,
    p: &VariantParams,
) -> Result<(Vec<Influence>, Vec<Dimension>)> {
    for name in &p.dimensions {
        if !spec.dimensions.iter().any(|d| &d.name == name) {
            return Err(Error::invalid(format!(
                "variants: the spec has no dimension `{name}` (it has: {})",
                spec.dimensions
                    .iter()
                    .map(|d| d.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    let inf = influence(cad, plane, spec);
    let mut out = Vec::new();
    let mut dims = Vec::new();
    for (d, (name, shift)) in spec.dimensions.iter().zip(inf) {
        let varied = if p.dimensions.is_empty() {
            shift > p.influence_threshold_mm
        } else {
            p.dimensions.contains(&name)
        };
        if varied {
            dims.push(d.clone());
        }
        out.push(Influence {
            dimension: name,
            contour_shift_mm: shift,
            varied,
        });
    }
    Ok((out, dims))
}

/// How many variants `dims` make (the product of their levels).
pub fn count(dims: &[Dimension]) -> usize {
    dims.iter()
        .map(|d| d.levels.max(2))
        .try_fold(1usize, |a, n| a.checked_mul(n))
        .unwrap_or(usize::MAX)
}

/// Every combination of levels (Kuss 2016 eq. 1 per dimension), the first
/// dimension varying slowest. Errors when there are none or more than `cap`.
pub fn enumerate(dims: &[Dimension], cap: usize) -> Result<Vec<Variant>> {
    if dims.is_empty() {
        return Err(Error::invalid(
            "variants: no dimension to vary (none moves the contact contour by more than the threshold; name them in [params.variants] dimensions to force)",
        ));
    }
    let n = count(dims);
    if n > cap {
        return Err(Error::invalid(format!(
            "variants: the spec makes {n} variants ({}), more than the cap of {cap}; vary fewer dimensions or fewer levels, or raise max_variants",
            dims.iter()
                .map(|d| format!("{} x{}", d.name, d.levels))
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let values: Vec<Vec<f64>> = dims.iter().map(|d| d.variant_values()).collect();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let mut rest = k;
        let mut idx = vec![0usize; dims.len()];
        for j in (0..dims.len()).rev() {
            idx[j] = rest % values[j].len();
            rest /= values[j].len();
        }
        out.push(Variant {
            levels: dims
                .iter()
                .zip(&idx)
                .zip(&values)
                .map(|((d, &i), v)| (d.name.clone(), i, v[i]))
                .collect(),
            stretches: dims
                .iter()
                .zip(&idx)
                .zip(&values)
                .map(|((d, &i), v)| Stretch::of(d, v[i]))
                .collect(),
        });
    }
    Ok(out)
}

/// One variant's match to the scan.
#[derive(Debug, Clone, Serialize)]
pub struct VariantScore {
    pub variant: Variant,
    /// GICP's correction of the located pose (part frame): maps scan points
    /// (part frame) onto the variant.
    #[serde(rename = "T_variant_scan")]
    pub t_variant_scan: Iso3,
    pub iterations: usize,
    /// Point-to-plane distances of the scan's non-burr points to the
    /// variant after matching, over the correspondences within the limit:
    pub mean_mm: f64,
    pub rms_mm: f64,
    /// Share of scan points within `within_mm`.
    pub within: f64,
    /// The score (lower is better): RMS of the distances truncated at
    /// `score_truncation_mm`, over all scan points (a point with no
    /// correspondence counts as truncated), mm.
    pub score_mm: f64,
}

/// The variant method's result, ranked best first.
#[derive(Debug, Clone, Serialize)]
pub struct VariantOutput {
    pub influence: Vec<Influence>,
    pub count: usize,
    pub ranking: Vec<VariantScore>,
    pub seconds: f64,
}

impl VariantOutput {
    pub fn best(&self) -> Option<&VariantScore> {
        self.ranking.first()
    }
}

fn plane_cov(n: &Vec3) -> Matrix3<f64> {
    Matrix3::identity() - n * n.transpose() * (1.0 - 1e-3)
}

/// Generates, matches and ranks the variants. `(scan, normals)`: the scan's
/// non-burr points in the part frame (located by the rigid stage).
pub fn run(
    cad: &TriMesh,
    plane: &Plane,
    spec: &ToleranceSpec,
    (scan, normals): (&[Point3], &[Vec3]),
    p: &VariantParams,
    seed: u64,
    progress: &Progress,
) -> Result<VariantOutput> {
    let t0 = std::time::Instant::now();
    if scan.len() < 10 || normals.len() != scan.len() {
        return Err(Error::invalid(format!(
            "variants: need scan points with normals, got {} points",
            scan.len()
        )));
    }
    let (inf, dims) = choose_dimensions(cad, plane, spec, p)?;
    let variants = enumerate(&dims, p.max_variants.max(1))?;
    progress.report(
        Task::Variants,
        0.05,
        &format!(
            "{} variants of {}",
            variants.len(),
            dims.iter()
                .map(|d| d.name.as_str())
                .collect::<Vec<_>>()
                .join(" x ")
        ),
    );
    let reference = cad.sample_spacing(p.reference_spacing_mm, seed)?;
    let rn = reference
        .normals_of("the variant's reference cloud")?
        .to_vec();
    let stride = scan.len().div_ceil(p.match_points.max(100));
    let sub: Vec<Point3> = scan.iter().step_by(stride).copied().collect();
    let sub_n: Vec<Vec3> = normals.iter().step_by(stride).copied().collect();
    let scov: Vec<Matrix3<f64>> = sub_n.iter().map(plane_cov).collect();
    let source = Source {
        points: &sub,
        normals: Some(&sub_n),
        covariances: Some(&scov),
    };
    let lp = LocalParams {
        cost: Cost::Gicp,
        kernel: Kernel::Tukey {
            c: p.max_correspondence_mm,
        },
        max_correspondence_mm: p.max_correspondence_mm,
        max_iterations: p.max_iterations,
        max_normal_angle_deg: 45.0,
        ..Default::default()
    };
    let matcher = Matcher {
        reference: &reference.points,
        normals: &rn,
        source,
        lp,
        scan,
        p,
    };
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut scores: Vec<VariantScore> = variants
        .into_par_iter()
        .map(|v| -> Result<VariantScore> {
            progress.check()?;
            let s = matcher.score(v)?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress.report(
                Task::Variants,
                n as f64 / count(&dims) as f64,
                &format!("matched {n} variants"),
            );
            Ok(s)
        })
        .collect::<Result<Vec<_>>>()?;
    scores.sort_by(|a, b| a.score_mm.total_cmp(&b.score_mm));
    Ok(VariantOutput {
        influence: inf,
        count: scores.len(),
        ranking: scores,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// What every variant is matched with: the CAD's reference cloud and its
/// normals, the scan's subsample as the GICP source, the registration's
/// parameters, the whole scan it is scored on.
struct Matcher<'a> {
    reference: &'a [Point3],
    normals: &'a [Vec3],
    source: Source<'a>,
    lp: LocalParams,
    scan: &'a [Point3],
    p: &'a VariantParams,
}

impl Matcher<'_> {
    /// Variant `v` registered to the scan (GICP from the identity) and
    /// scored: the scan points' plane distances to it, truncated.
    fn score(&self, v: Variant) -> Result<VariantScore> {
        let (scan, p) = (self.scan, self.p);
        let trunc = p.score_truncation_mm.max(1e-6);
        let pts: Vec<Point3> = self.reference.iter().map(|q| v.apply(q)).collect();
        let nrm: Vec<Vec3> = self.normals.iter().map(|n| v.normal(n)).collect();
        let cov: Vec<Matrix3<f64>> = nrm.iter().map(plane_cov).collect();
        let tree = KdTree::new(&pts);
        let target = Target {
            points: &pts,
            tree: &tree,
            grid: None,
            normals: Some(&nrm),
            covariances: Some(&cov),
        };
        let r = align(
            &self.source,
            &target,
            &Iso3::identity(),
            &self.lp,
            &Progress::none(),
        )?;
        let t = r.t_target_from_source;
        let d: Vec<Option<f64>> = scan
            .iter()
            .map(|s| {
                let q = t * s;
                tree.nearest_within(&q, p.max_correspondence_mm)
                    .map(|nb| nrm[nb.index].dot(&(q - pts[nb.index])).abs())
            })
            .collect();
        let inl: Vec<f64> = d.iter().flatten().copied().collect();
        let k = inl.len().max(1) as f64;
        let trunc_sq: f64 = d
            .iter()
            .map(|x| x.map_or(trunc * trunc, |e| e.min(trunc).powi(2)))
            .sum();
        Ok(VariantScore {
            t_variant_scan: t,
            iterations: r.iterations,
            mean_mm: inl.iter().sum::<f64>() / k,
            rms_mm: (inl.iter().map(|e| e * e).sum::<f64>() / k).sqrt(),
            within: inl.iter().filter(|e| **e <= p.within_mm).count() as f64 / scan.len() as f64,
            score_mm: (trunc_sq / scan.len() as f64).sqrt(),
            variant: v,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dim(name: &str, axis: usize, levels: usize) -> Dimension {
        let mut dir = [0.0; 3];
        dir[axis] = 1.0;
        Dimension {
            name: name.into(),
            direction: dir,
            extent_mm: [-50.0, 50.0],
            nominal_mm: 100.0,
            lower_mm: -3.0,
            upper_mm: 3.0,
            levels,
        }
    }

    #[test]
    fn stretch_puts_the_datum_planes_at_the_variant_value() {
        let d = dim("length", 0, 5);
        let s = Stretch::of(&d, 103.0);
        assert!((s.apply(&Point3::new(50.0, 1.0, 2.0)).x - 51.5).abs() < 1e-12);
        assert!((s.apply(&Point3::new(-50.0, 1.0, 2.0)).x + 51.5).abs() < 1e-12);
        assert!((s.apply(&Point3::new(0.0, 1.0, 2.0)) - Point3::new(0.0, 1.0, 2.0)).norm() < 1e-12);
        // A slanted normal tilts as the stretched surface does.
        let n = s.normal(&Vec3::new(1.0, 0.0, 1.0).normalize());
        let want = Vec3::new(1.0 / 1.03, 0.0, 1.0).normalize();
        assert!((n - want).norm() < 1e-12);
    }

    #[test]
    fn the_grid_has_every_combination_and_the_cap_holds() {
        let dims = vec![dim("a", 0, 5), dim("b", 1, 3), dim("c", 2, 3)];
        assert_eq!(count(&dims), 45);
        let v = enumerate(&dims, 45).unwrap();
        assert_eq!(v.len(), 45);
        let mut seen: Vec<Vec<usize>> = v
            .iter()
            .map(|x| x.levels.iter().map(|l| l.1).collect())
            .collect();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 45);
        assert!((v[44].levels[0].2 - 103.0).abs() < 1e-12);
        assert!((v[0].levels[2].2 - 97.0).abs() < 1e-12);
        let e = enumerate(&dims, 44).unwrap_err().to_string();
        assert!(e.contains("45 variants") && e.contains("cap of 44"), "{e}");
        assert!(enumerate(&[], 10)
            .unwrap_err()
            .to_string()
            .contains("no dimension"));
    }
}
