//! Non-rigid registration of the CAD template to the scan (Zhou, Sun, Luo
//! 2025 §2.2, eq. 3-6; the stiffness schedule of Amberg et al. 2007), with and
//! without the tolerance constraint, and the displacement field `V(x)` the
//! later stages read.
//!
//! Each template node `x_i` (sampled uniformly on the CAD) gets a
//! displacement `v_i`. For a stiffness `beta` the energy
//!
//! `E = alpha * sum_i |x_i + v_i - c_i|²_D + beta * sum_(i,j) |v_i - v_j|²`
//!
//! is minimised by alternating correspondences `c_i` (the closest scan point,
//! rejected by distance and normal angle) with a sparse symmetric
//! positive-definite solve (conjugate gradient, block-Jacobi preconditioned,
//! warm-started). The data norm `D = (1-mu) n nᵀ + mu I` is mostly
//! point-to-plane (`n` the scan normal), so the template may slide along flat
//! faces, where a point-to-point pull toward the closest point would only add
//! noise; `mu` keeps a little point-to-point for stability. `beta` falls
//! geometrically from `beta_start` to `beta_end` (stiff to soft).
//!
//! **TC-NICP**: Zhou's penalty `gamma * sum H(|v_i| - tau)` is not
//! differentiable and cannot enter the linear solve. As in the paper, it is
//! realised by projecting each `v_i` into its admissible set after every
//! solve; the set comes from the tolerance spec
//! ([`crate::planner::model::tolerance::ToleranceSpec::admissible`]), of which the
//! paper's `v_i = tau * v_i / |v_i|` is the uniform-`tau` case. **NICP** is
//! the same solver without the projection.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::tolerance::{Admissible, ToleranceSpec};
use rayon::prelude::*;
use serde::Serialize;

use crate::planner::model::params::DeformParams;

pub use crate::planner::algorithms::field::Field;
pub use crate::planner::algorithms::template::Template;

/// What the scan offers as correspondences: points and normals in the part
/// frame, a tree over the points, and what they may be off by.
pub struct Target<'a> {
    pub points: &'a [Point3],
    pub normals: &'a [Vec3],
    pub tree: &'a KdTree,
    /// The data's measurement uncertainty, mm (twice the scan's measured
    /// scatter). TC-NICP takes a point as a node's match only where a part
    /// within its tolerances could put the node's surface there, within
    /// this ([`admissible_match`]).
    pub uncertainty_mm: f64,
}

impl<'a> Target<'a> {
    pub fn new(
        points: &'a [Point3],
        normals: &'a [Vec3],
        tree: &'a KdTree,
        uncertainty_mm: f64,
    ) -> Self {
        Target {
            points,
            normals,
            tree,
            uncertainty_mm,
        }
    }
}

/// One correspondence/solve round.
#[derive(Debug, Clone, Serialize)]
pub struct DeformIter {
    pub beta: f64,
    pub correspondences: usize,
    /// RMS point-to-plane residual of the accepted correspondences before the solve, mm.
    pub residual_rms_mm: f64,
    /// Largest and RMS node move in this round, mm.
    pub max_change_mm: f64,
    pub rms_change_mm: f64,
    pub cg_iterations: usize,
    pub projected: usize,
}

/// Summary of a non-rigid registration.
#[derive(Debug, Clone, Serialize, Default)]
pub struct DeformReport {
    pub method: String,
    pub nodes: usize,
    pub edges: usize,
    pub iterations: usize,
    pub converged: bool,
    /// Nodes whose displacement was projected onto their admissible set in
    /// the last round (at their bound).
    pub projected_nodes: usize,
    pub max_displacement_mm: f64,
    pub mean_displacement_mm: f64,
    /// Correspondences in the last round.
    pub correspondences: usize,
    /// TC-NICP: the rigid motion of the deformed template about which the
    /// admissible sets were applied (the located pose's correction):
    /// rotation, degrees, and translation, mm.
    pub rigid_correction_deg: f64,
    pub rigid_correction_mm: f64,
    /// TC-NICP and the hybrid: the views' placement on the tolerance model
    /// the data was corrected by (see [`views`]), where it was.
    pub view_placement: Option<crate::planner::algorithms::views::ViewFit>,
    pub seconds: f64,
}

/// A solved deformation of a template.
#[derive(Debug, Clone)]
pub struct Deformation {
    pub displacement: Vec<Vec3>,
    /// The rigid motion (part frame) about which the admissible sets hold:
    /// node `i` is admissible when `datum⁻¹ (x_i + v_i) - x_i` lies in its
    /// set. TC-NICP and the hybrid: the best fit of the deformed nodes; the
    /// variants: the chosen variant's placement; identity otherwise (the
    /// export gate then fits one).
    pub datum: crate::planner::geometry::math::Iso3,
    /// Node at its bound after the last projection.
    pub at_bound: Vec<bool>,
    pub report: DeformReport,
    pub history: Vec<DeformIter>,
}

impl Deformation {
    /// No displacement at all (the rigid baseline).
    pub fn zero(t: &Template) -> Self {
        Deformation {
            displacement: vec![Vec3::zeros(); t.len()],
            datum: crate::planner::geometry::math::Iso3::identity(),
            at_bound: vec![false; t.len()],
            report: DeformReport {
                method: "rigid".into(),
                nodes: t.len(),
                edges: t.edges(),
                converged: true,
                ..Default::default()
            },
            history: Vec::new(),
        }
    }

    /// A displacement given per node (the tolerance variants' stretch),
    /// reported as `method`, its admissible sets held about `datum`.
    pub fn given(
        t: &Template,
        displacement: Vec<Vec3>,
        method: &str,
        datum: crate::planner::geometry::math::Iso3,
    ) -> Self {
        let mut d = Deformation::zero(t);
        let norms: Vec<f64> = displacement.iter().map(|v| v.norm()).collect();
        d.report.method = method.into();
        d.report.max_displacement_mm = norms.iter().copied().fold(0.0, f64::max);
        d.report.mean_displacement_mm = norms.iter().sum::<f64>() / norms.len().max(1) as f64;
        d.displacement = displacement;
        d.datum = datum;
        d
    }
}

/// A node's data term `D_i = a n nᵀ + m I` (point-to-plane weight `a`
/// along the correspondence's normal `n`, point-to-point weight `m`; both 0
/// for a node without a correspondence), kept as its three parts: the
/// solver reads a few thousand of these per product, and 40 bytes a node
/// instead of two 3x3 matrices keeps the system in cache.
#[derive(Clone, Copy, Default)]
struct DataTerm {
    n: Vec3,
    a: f64,
    m: f64,
}

impl DataTerm {
    fn apply(&self, x: &Vec3) -> Vec3 {
        self.n * (self.a * self.n.dot(x)) + x * self.m
    }
}

/// Block-Jacobi preconditioned conjugate gradient on
/// `A v = D v + beta * L v + eps v`, warm-started from `v`.
/// Returns the iterations used.
///
/// Serial on purpose: a system of a few thousand nodes is memory-bound and
/// small enough that waking worker threads for each product costs more than
/// it saves (and the deform stage runs its two fits side by side). The
/// block preconditioner `(D_i + s I)⁻¹`, `s = beta deg_i + eps`, is applied in
/// closed form (Sherman-Morrison) rather than stored.
#[allow(clippy::too_many_arguments)]
fn solve(
    t: &Template,
    d: &[DataTerm],
    rhs: &[Vec3],
    beta: f64,
    eps: f64,
    v: &mut [Vec3],
    tol: f64,
    max_iter: usize,
) -> usize {
    let n = t.len();
    // (A x)_i.
    let a_row = |x: &[Vec3], i: usize| -> Vec3 {
        let nb = t.neighbours(i);
        let mut lap = x[i] * nb.len() as f64;
        for &j in nb {
            lap -= x[j as usize];
        }
        d[i].apply(&x[i]) + lap * beta + x[i] * eps
    };
    // (D_i + s I)⁻¹ r = (r - c n (n·r)) / (m + s), c = a / (m + s + a |n|²).
    let pre = |i: usize, r: &Vec3| -> Vec3 {
        let di = &d[i];
        let s = di.m + beta * t.neighbours(i).len() as f64 + eps;
        if s <= 0.0 {
            return *r;
        }
        let c = di.a / (s + di.a * di.n.norm_squared());
        (r - di.n * (c * di.n.dot(r))) / s
    };
    let mut r: Vec<Vec3> = (0..n).map(|i| rhs[i] - a_row(v, i)).collect();
    let bnorm = rhs.iter().map(|x| x.dot(x)).sum::<f64>().sqrt().max(1e-30);
    let mut z: Vec<Vec3> = (0..n).map(|i| pre(i, &r[i])).collect();
    let mut p = z.clone();
    let mut rz: f64 = r.iter().zip(&z).map(|(x, y)| x.dot(y)).sum();
    let mut rr: f64 = r.iter().map(|x| x.dot(x)).sum();
    let mut ap = vec![Vec3::zeros(); n];
    for it in 0..max_iter {
        if rr.sqrt() <= tol * bnorm {
            return it;
        }
        let mut pap = 0.0;
        for i in 0..n {
            ap[i] = a_row(&p, i);
            pap += p[i].dot(&ap[i]);
        }
        if pap.is_nan() || pap <= 0.0 {
            return it;
        }
        let a = rz / pap;
        let (mut rz1, mut rr1) = (0.0, 0.0);
        for i in 0..n {
            v[i] += p[i] * a;
            r[i] -= ap[i] * a;
            z[i] = pre(i, &r[i]);
            rz1 += r[i].dot(&z[i]);
            rr1 += r[i].dot(&r[i]);
        }
        let b = rz1 / rz.max(1e-300);
        rz = rz1;
        rr = rr1;
        for i in 0..n {
            p[i] = z[i] + p[i] * b;
        }
    }
    max_iter
}

/// TC-NICP (with `bounds`, the tolerance spec) or plain NICP of the
/// template onto `points`, from the nominal through the whole stiffness
/// schedule.
pub fn deform_to(
    template: &Template,
    points: &[Point3],
    normals: &[Vec3],
    dp: &DeformParams,
    bounds: Option<&ToleranceSpec>,
    progress: &Progress,
) -> Result<Deformation> {
    let tree = KdTree::new(points);
    let target = Target {
        points,
        normals,
        tree: &tree,
        uncertainty_mm: 2.0
            * crate::planner::geometry::spatial::sampling(points).map_or(0.0, |s| s.noise_mm),
    };
    fit(template, &target, dp, bounds, None, progress)
}

/// [`deform_to`] onto an indexed target; with `init` (a fit to nearly the
/// same points) continued from there at the schedule's final stiffness
/// only: the stiff steps exist to bring a cold start near the right
/// minimum, which a warm start already is.
pub fn fit(
    template: &Template,
    target: &Target,
    dp: &DeformParams,
    bounds: Option<&ToleranceSpec>,
    init: Option<&[Vec3]>,
    progress: &Progress,
) -> Result<Deformation> {
    let warm;
    let p = match init {
        Some(_) => {
            warm = DeformParams {
                beta_start: dp.beta_end,
                stiffness_steps: 1,
                ..dp.clone()
            };
            &warm
        }
        None => dp,
    };
    register(template, target, p, bounds, init, progress)
}

/// The admissible sets TC-NICP keeps the nodes in.
#[derive(Clone, Copy)]
pub struct Bounds<'a> {
    /// The drawing's spec: every node's displacement stays in its set.
    pub spec: &'a ToleranceSpec,
    /// Hybrid: a tighter spec for what is left after a base displacement per
    /// node (the chosen tolerance variant's stretch): the node's
    /// displacement is `base + r` with `r` in the residual's set (and the
    /// whole still in the drawing's set).
    pub residual: Option<(&'a ToleranceSpec, &'a [Vec3])>,
}

/// The non-rigid registration. `bounds`: `Some(spec)` for TC-NICP (every
/// node's displacement kept in its admissible set), `None` for plain NICP.
/// `init` warm-starts the displacements.
pub fn register(
    template: &Template,
    target: &Target,
    p: &DeformParams,
    bounds: Option<&ToleranceSpec>,
    init: Option<&[Vec3]>,
    progress: &Progress,
) -> Result<Deformation> {
    let b = bounds.map(|spec| Bounds {
        spec,
        residual: None,
    });
    register_with(template, target, p, b, init, progress)
}

/// Every node's admissible set, and for the hybrid its residual set and the
/// base displacements the residual is measured from.
struct NodeBounds<'a> {
    admissible: Option<Vec<Admissible>>,
    residual: Option<(Vec<Admissible>, &'a [Vec3])>,
}

impl<'a> NodeBounds<'a> {
    fn new(template: &Template, bounds: Option<Bounds<'a>>) -> Result<Self> {
        let n = template.len();
        let sets = |spec: &ToleranceSpec| -> Vec<Admissible> {
            template.nodes.iter().map(|x| spec.admissible(x)).collect()
        };
        let admissible = bounds.map(|b| sets(b.spec));
        let residual = bounds
            .and_then(|b| b.residual)
            .map(|(s, base)| (sets(s), base));
        if let Some((_, base)) = &residual {
            if base.len() != n {
                return Err(Error::invalid(format!(
                    "hybrid bounds: {} base displacements for {n} nodes",
                    base.len()
                )));
            }
        }
        Ok(NodeBounds {
            admissible,
            residual,
        })
    }
}

/// The stiffness of step `s`: geometric from `beta_start` to `beta_end`.
fn stiffness(p: &DeformParams, s: usize) -> f64 {
    let steps = p.stiffness_steps;
    if steps == 1 {
        p.beta_end
    } else {
        p.beta_start * (p.beta_end / p.beta_start).powf(s as f64 / (steps - 1) as f64)
    }
}

/// The state the iterations carry.
struct Solve {
    v: Vec<Vec3>,
    at_bound: Vec<bool>,
    correction: crate::planner::geometry::math::Iso3,
}

/// One iteration at stiffness `beta`: correspondences, the linear solve,
/// the projection onto the bounds.
fn iterate(
    template: &Template,
    target: &Target,
    p: &DeformParams,
    beta: f64,
    nb: &NodeBounds,
    st: &mut Solve,
) -> Result<DeformIter> {
    let n = template.len();
    let eps = 1e-6 * p.alpha;
    let gate = nb.admissible.as_deref();
    let DataTerms {
        d,
        rhs,
        k,
        sq,
        beyond,
    } = data_terms(template, target, &st.v, p, gate, &st.correction);
    if k == 0 {
        return Err(Error::invalid(format!(
            "non-rigid registration: no template node has a scan point within {} mm and {}° (is the part located?)",
            p.max_correspondence_mm, p.max_normal_angle_deg
        )));
    }
    let before = st.v.clone();
    let cg = solve(template, &d, &rhs, beta, eps, &mut st.v, 1e-3, 400);
    let mut projected = 0;
    if let Some(adm) = &nb.admissible {
        let res = nb.residual.as_ref().map(|(r, b)| (&r[..], *b));
        (st.correction, projected) = project(template, &mut st.v, adm, res, &mut st.at_bound)?;
        // A node whose data asks for more than its set allows is held at
        // its bound as much as one the projection clipped: the data there
        // is beyond what the tolerances explain.
        (st.at_bound.iter_mut().zip(&beyond)).for_each(|(a, b)| *a |= *b);
    }
    let (change, change_sq) =
        st.v.iter()
            .zip(&before)
            .map(|(a, b)| (a - b).norm())
            .fold((0.0, 0.0), |(m, s), c| (f64::max(m, c), s + c * c));
    Ok(DeformIter {
        beta,
        correspondences: k,
        residual_rms_mm: (sq / k as f64).sqrt(),
        max_change_mm: change,
        rms_change_mm: (change_sq / n as f64).sqrt(),
        cg_iterations: cg,
        projected,
    })
}

/// [`register`] with general bounds (the hybrid method's residual ones).
pub fn register_with(
    template: &Template,
    target: &Target,
    p: &DeformParams,
    bounds: Option<Bounds>,
    init: Option<&[Vec3]>,
    progress: &Progress,
) -> Result<Deformation> {
    let t0 = std::time::Instant::now();
    let n = template.len();
    check_fit(target, p)?;
    let nb = NodeBounds::new(template, bounds)?;
    let mut st = Solve {
        v: match init {
            Some(i) if i.len() == n => i.to_vec(),
            _ => vec![Vec3::zeros(); n],
        },
        at_bound: vec![false; n],
        correction: crate::planner::geometry::math::Iso3::identity(),
    };
    let steps = p.stiffness_steps;
    let mut history: Vec<DeformIter> = Vec::new();
    let mut converged = false;
    for s in 0..steps {
        let beta = stiffness(p, s);
        converged = false;
        for _ in 0..p.max_iterations {
            progress.check()?;
            let it = iterate(template, target, p, beta, &nb, &mut st)?;
            progress.report(
                Stage::Deform,
                (s as f64 + 0.5) / steps as f64,
                &format!("stiffness {beta:.3}: moved {:.4} mm", it.max_change_mm),
            );
            let done = it.rms_change_mm < p.epsilon_mm;
            history.push(it);
            if done {
                converged = true;
                break;
            }
        }
    }
    let Solve {
        v,
        at_bound,
        correction,
    } = st;
    if v.iter().any(|x| !x.iter().all(|c| c.is_finite())) {
        return Err(Error::invalid(
            "non-rigid registration diverged (non-finite displacement)",
        ));
    }
    let norms: Vec<f64> = v.iter().map(|x| x.norm()).collect();
    let report = DeformReport {
        method: match bounds {
            Some(Bounds {
                residual: Some(_), ..
            }) => "hybrid",
            Some(_) => "tcnicp",
            None => "nicp",
        }
        .into(),
        nodes: n,
        edges: template.edges(),
        iterations: history.len(),
        converged,
        projected_nodes: at_bound.iter().filter(|b| **b).count(),
        max_displacement_mm: norms.iter().copied().fold(0.0, f64::max),
        mean_displacement_mm: norms.iter().sum::<f64>() / n.max(1) as f64,
        correspondences: history.last().map_or(0, |h| h.correspondences),
        rigid_correction_deg: correction.rotation.angle().to_degrees(),
        rigid_correction_mm: correction.translation.vector.norm(),
        view_placement: None,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok(Deformation {
        displacement: v,
        datum: correction,
        at_bound,
        report,
        history,
    })
}

/// The fit's input and parameters checked.
fn check_fit(target: &Target, p: &DeformParams) -> Result<()> {
    if target.points.is_empty() || target.normals.len() != target.points.len() {
        return Err(Error::invalid(format!(
            "non-rigid registration needs scan points with normals, got {} points and {} normals",
            target.points.len(),
            target.normals.len()
        )));
    }
    let vals = [
        p.alpha,
        p.beta_start,
        p.beta_end,
        p.epsilon_mm,
        p.max_correspondence_mm,
        p.point_to_point,
    ];
    if vals.iter().any(|v| !v.is_finite() || *v < 0.0) || p.alpha <= 0.0 {
        return Err(Error::invalid(
            "deform: alpha must be > 0 and beta, epsilon, the correspondence limit and mu finite and >= 0",
        ));
    }
    if p.stiffness_steps == 0 || p.max_iterations == 0 {
        return Err(Error::invalid(
            "deform: stiffness_steps and max_iterations must be >= 1",
        ));
    }
    Ok(())
}

/// How far the match of the template node at `x` to scan point `c` with
/// normal `nc` lies outside what the tolerances allow the node (`adm`, its
/// displacement's set about the datum frame `datum`), mm (0 within): a
/// point-to-plane match fixes only the displacement along the normal, so
/// that is read against the set's range along it ([`Admissible::along`]).
pub fn match_excess(
    adm: &Admissible,
    datum: &crate::planner::geometry::math::Iso3,
    x: &Point3,
    (c, nc): (&Point3, &Vec3),
) -> f64 {
    let n = datum.rotation.inverse() * nc;
    let r = n.dot(&(datum.inverse_transform_point(c) - x));
    let (lo, hi) = adm.along(&n);
    (lo - r).max(r - hi).max(0.0)
}

/// Whether scan point `c` (normal `nc`) can be the surface of the template
/// node at `x`: the displacement along the normal it asks for lies within
/// what the tolerances allow the node, or outside by no more than the
/// measurement's uncertainty ([`match_excess`]). A point farther out
/// belongs to another surface (a neighbouring wall seen where this one is
/// hidden, a flash's end face): matched, it would pull the node, and the
/// wall round it, toward what no part within its tolerances could be; the
/// bounds would then only clip it at their edge.
pub fn admissible_match(
    adm: &Admissible,
    datum: &crate::planner::geometry::math::Iso3,
    x: &Point3,
    c: (&Point3, &Vec3),
    uncertainty_mm: f64,
) -> bool {
    match_excess(adm, datum, x, c) <= uncertainty_mm
}

/// Each deformed node's data term from its closest scan point (none where
/// there is none within the limit, the normals disagree, the point lies
/// off to the side, or, for TC-NICP (`gate`: the nodes' admissible sets),
/// no part within its tolerances could put the node there), the right-hand side, how many nodes have one and their squared
/// point-to-plane residuals' sum.
fn data_terms(
    template: &Template,
    target: &Target,
    v: &[Vec3],
    p: &DeformParams,
    gate: Option<&[Admissible]>,
    datum: &crate::planner::geometry::math::Iso3,
) -> DataTerms {
    let n = template.len();
    let cos_max = p.max_normal_angle_deg.to_radians().cos();
    let mu = p.point_to_point.clamp(0.0, 1.0);
    // Each node's closest point, where it can take one at all.
    let found: Vec<Option<(Point3, Vec3)>> = (0..n)
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            let y = template.nodes[i] + v[i];
            let nb = target.tree.nearest_within(&y, p.max_correspondence_mm)?;
            let (c, nc) = (target.points[nb.index], target.normals[nb.index]);
            // A closest point off to the side, not under the node: the node
            // lies beyond the edge of the scanned area (occluded, or out of
            // view), where it would be dragged toward the data's rim.
            let off = c - y;
            let aside = (off - nc * nc.dot(&off)).norm() > p.max_tangential_mm;
            (nc.dot(&template.normals[i]) >= cos_max && !aside).then_some((c, nc))
        })
        .collect();
    // TC-NICP: the tolerances bound the shape about the part's placement,
    // so the matches are read about a rigid fit of their own (the located
    // pose's error is no deformation): from the deformed nodes' datum,
    // refitted on the matches weighted by how far each lies outside its
    // node's set (a smooth weight, so matches just either side of the edge
    // count alike and a symmetric excess stays balanced).
    let datum = gate.map(|adm| {
        let mut t = *datum;
        let s = target.uncertainty_mm.max(MIN_EXCESS_SCALE_MM);
        let at: Vec<usize> = (0..n).filter(|i| found[*i].is_some()).collect();
        let x: Vec<Point3> = at.iter().map(|&i| template.nodes[i]).collect();
        let c: Vec<(Point3, Vec3)> = at.iter().filter_map(|&i| found[i]).collect();
        let cp: Vec<Point3> = c.iter().map(|(p, _)| *p).collect();
        for _ in 0..DATUM_REFITS {
            let w: Vec<f64> = (at.iter().zip(&x).zip(&c))
                .map(|((&i, x), (p, q))| {
                    let e = match_excess(&adm[i], &t, x, (p, q)) / s;
                    1.0 / (1.0 + e * e)
                })
                .collect();
            match crate::planner::geometry::math::kabsch(&x, &cp, Some(&w)) {
                Ok(next) => t = next,
                Err(_) => break,
            }
        }
        (adm, t)
    });
    let mut out = DataTerms {
        d: vec![DataTerm::default(); n],
        rhs: vec![Vec3::zeros(); n],
        k: 0,
        sq: 0.0,
        beyond: vec![false; n],
    };
    for (i, f) in found.into_iter().enumerate() {
        let Some((c, nc)) = f else { continue };
        if let Some((adm, t)) = &datum {
            if !admissible_match(
                &adm[i],
                t,
                &template.nodes[i],
                (&c, &nc),
                target.uncertainty_mm,
            ) {
                out.beyond[i] = true;
                continue;
            }
        }
        let dm = DataTerm {
            n: nc,
            a: p.alpha * (1.0 - mu),
            m: p.alpha * mu,
        };
        let r = nc.dot(&(c - (template.nodes[i] + v[i])));
        out.d[i] = dm;
        out.rhs[i] = dm.apply(&(c - template.nodes[i]));
        out.k += 1;
        out.sq += r * r;
    }
    out
}

/// How often TC-NICP refits the datum its matches are read about.
const DATUM_REFITS: usize = 3;
/// The least scale of the datum's weights, mm (a scan of no measured
/// scatter still reads its matches this finely).
const MIN_EXCESS_SCALE_MM: f64 = 0.05;

/// The data terms of one iteration: per node its term and right-hand side,
/// how many nodes have one and their squared point-to-plane residuals' sum,
/// and the nodes whose closest point asks for more than the tolerances
/// allow.
struct DataTerms {
    d: Vec<DataTerm>,
    rhs: Vec<Vec3>,
    k: usize,
    sq: f64,
    beyond: Vec<bool>,
}

/// The tolerances bound the part's shape about its best-fit placement (the
/// datum frame), not the located pose, which carries the rigid
/// registration's error: fits the rigid motion T of the deformed nodes,
/// projects what is left in T's frame onto each node's admissible set (for
/// the hybrid: the residual set about `base`, inside the whole set), and
/// moves back. Returns T and how many nodes the projection moved.
fn project(
    template: &Template,
    v: &mut [Vec3],
    adm: &[Admissible],
    residual: Option<(&[Admissible], &[Vec3])>,
    at_bound: &mut [bool],
) -> Result<(crate::planner::geometry::math::Iso3, usize)> {
    let n = template.len();
    let y: Vec<Point3> = (0..n).map(|i| template.nodes[i] + v[i]).collect();
    let t = crate::planner::geometry::math::kabsch(&template.nodes, &y, None)?;
    let mut projected = 0;
    for i in 0..n {
        let x = template.nodes[i];
        let d = t.inverse_transform_point(&y[i]) - x;
        let q = match residual {
            Some((res, base)) => adm[i].project(&(base[i] + res[i].project(&(d - base[i])))),
            None => adm[i].project(&d),
        };
        at_bound[i] = (q - d).norm() > 1e-9;
        if at_bound[i] {
            projected += 1;
        }
        v[i] = t * (x + q) - x;
    }
    Ok((t, projected))
}

#[cfg(test)]
#[path = "nicp_tests.rs"]
mod tests;
