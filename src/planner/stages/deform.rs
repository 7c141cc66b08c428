//! The deform stage: the template deformed to the final segmentation's
//! non-burr points by plain NICP and by TC-NICP (both kept, so the viewer
//! can switch), the rigid baseline (no displacement), and the job's method
//! selected for the stages after it.

use crate::planner::algorithms::nicp::{Deformation, Field};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::Progress;
use crate::planner::geometry::math::Point3;
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::model::method::Method;
use crate::planner::model::params::DeformParams;
use crate::planner::model::params::VariantParams;
use crate::planner::stages::segment::SegmentOutput;
use parry3d_f64::query::PointQuery;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;

/// How well one method's model fits the scan.
#[derive(Debug, Clone, Serialize)]
pub struct MethodFit {
    pub method: String,
    /// RMS distance of the non-burr scan points to the deformed CAD (Zhou
    /// 2025 Table 2's point-cloud RMSE), over points within `limit_mm`, mm.
    pub pointcloud_rmse_mm: f64,
    /// Share of the non-burr points within `limit_mm` of the model.
    pub within_limit: f64,
    pub limit_mm: f64,
}

/// One method's result.
#[derive(Clone)]
pub struct MethodResult {
    pub method: Method,
    pub deformation: Arc<Deformation>,
    pub field: Arc<Field>,
    /// The CAD with every vertex moved by the field (part frame).
    pub mesh: Arc<TriMesh>,
    pub fit: MethodFit,
}

pub struct DeformOutput {
    pub segment: Arc<SegmentOutput>,
    /// Rigid, NICP, TC-NICP, in that order; then variants and hybrid when
    /// the job's method is one of those.
    pub methods: Vec<MethodResult>,
    /// The tolerance variants' ranking (variant and hybrid methods).
    pub variants: Option<crate::planner::algorithms::variants::VariantOutput>,
    /// The job's method: what the path stage uses.
    pub selected: Method,
    pub warnings: Vec<String>,
}

impl DeformOutput {
    pub fn get(&self, m: Method) -> Option<&MethodResult> {
        self.methods.iter().find(|r| r.method == m)
    }
    pub fn chosen(&self) -> Option<&MethodResult> {
        self.get(self.selected)
    }
    /// The same results with another method selected for the stages after
    /// (the evaluation plans every method from one deform run).
    pub fn with_selected(&self, m: Method) -> DeformOutput {
        DeformOutput {
            segment: self.segment.clone(),
            methods: self.methods.clone(),
            variants: self.variants.clone(),
            selected: m,
            warnings: self.warnings.clone(),
        }
    }
}

/// RMS distance of `points` to `mesh`, over those within `limit_mm`.
pub fn pointcloud_rmse(points: &[Point3], mesh: &TriMesh, limit_mm: f64) -> Result<(f64, f64)> {
    Ok(pointcloud_rmse_to(points, &mesh.to_parry()?, limit_mm))
}

/// [`pointcloud_rmse`] against a mesh already indexed for queries.
pub fn pointcloud_rmse_to(
    points: &[Point3],
    q: &parry3d_f64::shape::TriMesh,
    limit_mm: f64,
) -> (f64, f64) {
    let d: Vec<Option<f64>> = points
        .par_iter()
        .with_min_len(512)
        .map(|p| {
            q.project_local_point_with_max_dist(p, false, limit_mm)
                .map(|pr| (pr.point - p).norm())
        })
        .collect();
    let within: Vec<f64> = d.into_iter().flatten().collect();
    if within.is_empty() {
        return (f64::NAN, 0.0);
    }
    let rmse = (within.iter().map(|x| x * x).sum::<f64>() / within.len() as f64).sqrt();
    (rmse, within.len() as f64 / points.len().max(1) as f64)
}

/// Plain NICP continues from the segmentation's last fit (to the placed
/// views) only where no view was moved by more than this, mm.
const NICP_WARM_MAX_MOVE_MM: f64 = 0.5;

/// The deform stage.
pub fn run(
    seg: &Arc<SegmentOutput>,
    p: &DeformParams,
    vp: &VariantParams,
    method: Method,
    seed: u64,
    progress: &Progress,
) -> Result<DeformOutput> {
    let ps = &seg.part;
    let cad = &ps.located.inputs.cad;
    let mut warnings = Vec::new();
    let spec = &ps.located.inputs.tolerances;
    if spec.dimensions.is_empty() && spec.profile_mm == 0.0 {
        warnings.push(
            "the tolerance spec allows no deformation (no dimensions, profile 0 mm): TC-NICP can only refine the rigid pose".into(),
        );
    }
    let limit = p.max_correspondence_mm.max(1.0) * 2.0;
    progress.check()?;
    progress.report("deform", 0.0, "NICP and TC-NICP");
    // One index over the data for every fit of this stage.
    let tree = crate::planner::geometry::spatial::KdTree::new(&seg.data_points);
    let target = crate::planner::algorithms::nicp::Target {
        points: &seg.data_points,
        normals: &seg.data_normals,
        tree: &tree,
    };
    // TC-NICP and the hybrid deform to the views placed on the tolerance
    // model (plain NICP, the baseline, to the scan as it is).
    let view_fit = seg.view_fit.as_ref().map(|f| (**f).clone());
    let placed = seg
        .view_fit
        .as_ref()
        .zip(seg.data_views.as_ref())
        .map(|(f, views)| f.place(&seg.data_points, &seg.data_normals, views.iter().copied()));
    let placed_tree = placed
        .as_ref()
        .map(|(pts, _)| crate::planner::geometry::spatial::KdTree::new(pts));
    let tc_target = match (&placed, &placed_tree) {
        (Some((pts, nrm)), Some(tree)) => crate::planner::algorithms::nicp::Target {
            points: pts,
            normals: nrm,
            tree,
        },
        _ => crate::planner::algorithms::nicp::Target {
            points: &seg.data_points,
            normals: &seg.data_normals,
            tree: &tree,
        },
    };
    // Where the rounds' fits never met a bound, they were plain NICP fits
    // as well, to nearly the same points (the last round's differ by the
    // band points whose label it changed): both methods continue from the
    // last one at the final stiffness (the 20 parts of `deburr eval`: mean
    // trajectory RMSE within 0.001 mm of the whole schedule's), TC-NICP only
    // while it stays clear of its bounds. Where the projection acts, a
    // continuation stops in a worse minimum than the whole schedule from the
    // nominal (views misplaced by 2 mm: 1.10 against 1.04 mm displacement
    // error), so both start from the nominal.
    let warm = seg
        .template_deformation
        .as_ref()
        .filter(|_| !seg.projection_acted)
        .map(|d| &d.displacement[..]);
    // The rounds deformed to the placed views: plain NICP continues from
    // there only where they barely moved.
    let moved = seg.view_fit.as_ref().map_or(0.0, |f| {
        f.views.iter().map(|v| v.max_move_mm).fold(0.0, f64::max)
    });
    let nicp_warm = warm.filter(|_| moved < NICP_WARM_MAX_MOVE_MM);
    let fit = |t: &crate::planner::algorithms::nicp::Target,
               bounded: bool,
               init: Option<&[crate::planner::geometry::math::Vec3]>| {
        crate::planner::stages::segment::fit(ps, t, p, bounded, init, progress)
    };
    let tc = || {
        let d = fit(&tc_target, true, warm)?;
        let mut d = if warm.is_some() && d.history.iter().any(|h| h.projected > 0) {
            fit(&tc_target, true, None)?
        } else {
            d
        };
        d.report.view_placement = view_fit.clone();
        Ok::<_, Error>(d)
    };
    // Each method's field, mesh and point-cloud RMSE.
    let finish = |m: Method, d: Deformation| -> Result<MethodResult> {
        let field = Field::new(&ps.template.nodes, &d.displacement, p.field_k)?;
        // The rigid baseline's model is the CAD, indexed once per part scan.
        let (mesh, (rmse, within)) = if m == Method::Rigid {
            let fit = pointcloud_rmse_to(&seg.data_points, &ps.cad_query, limit);
            (cad.clone(), fit)
        } else {
            let mesh = field.deform_mesh(cad);
            let fit = pointcloud_rmse(&seg.data_points, &mesh, limit)?;
            (mesh, fit)
        };
        Ok(MethodResult {
            method: m,
            deformation: Arc::new(d),
            field: Arc::new(field),
            mesh: Arc::new(mesh),
            fit: MethodFit {
                method: m.name().into(),
                pointcloud_rmse_mm: rmse,
                within_limit: within,
                limit_mm: limit,
            },
        })
    };
    // The two fits are independent (and each deterministic): side by side,
    // since each is mostly sequential (the solver's small systems); the
    // rigid baseline's fit after TC-NICP's.
    let (nicp, (tcnicp, rigid)) = rayon::join(
        || finish(Method::Nicp, fit(&target, false, nicp_warm)?),
        || {
            let t = tc().and_then(|d| finish(Method::Tcnicp, d));
            (t, finish(Method::Rigid, Deformation::zero(&ps.template)))
        },
    );
    progress.report("deform", 0.9, "deformed meshes and their fit");
    let mut methods = vec![rigid?, nicp?, tcnicp?];
    let mut variants = None;
    if matches!(method, Method::Variants | Method::Hybrid) {
        let v = crate::planner::algorithms::variants::run(
            cad,
            &ps.plane.plane,
            spec,
            (&seg.data_points, &seg.data_normals),
            vp,
            seed,
            progress,
        )?;
        let best = v
            .best()
            .ok_or_else(|| Error::invalid("variants: no variant was matched"))?;
        // The chosen variant, placed as GICP put it: x -> T⁻¹ variant(x).
        let t_inv = best.t_variant_scan.inverse();
        let model = |x: &Point3| t_inv * best.variant.apply(x);
        let nodes = &ps.template.nodes;
        let disp: Vec<crate::planner::geometry::math::Vec3> =
            nodes.iter().map(|x| model(x) - x).collect();
        let mut d = Deformation::zero(&ps.template);
        d.displacement = disp.clone();
        d.report.method = "variants".into();
        // The variant's displacement about its own placement is its stretch,
        // which the tolerances allow by construction: that placement is the
        // datum the admissible sets hold about.
        d.datum = t_inv;
        d.report.max_displacement_mm = disp.iter().map(|v| v.norm()).fold(0.0, f64::max);
        d.report.mean_displacement_mm =
            disp.iter().map(|v| v.norm()).sum::<f64>() / disp.len().max(1) as f64;
        d.report.seconds = v.seconds;
        let field = Field::new(nodes, &disp, p.field_k)?;
        let mesh = TriMesh::new(
            cad.vertices.iter().map(model).collect(),
            cad.triangles.clone(),
        );
        let (rmse, within) = pointcloud_rmse(&seg.data_points, &mesh, limit)?;
        methods.push(MethodResult {
            method: Method::Variants,
            deformation: Arc::new(d),
            field: Arc::new(field),
            mesh: Arc::new(mesh),
            fit: MethodFit {
                method: "variants".into(),
                pointcloud_rmse_mm: rmse,
                within_limit: within,
                limit_mm: limit,
            },
        });
        if method == Method::Hybrid {
            progress.report("deform", 0.9, "hybrid: TC-NICP from the best variant");
            // What is left after the variant: each varied dimension within
            // half a level step of the chosen level, the profile as drawn.
            let mut residual = spec.clone();
            for dim in &mut residual.dimensions {
                if best.variant.levels.iter().any(|l| l.0 == dim.name) {
                    let h = (dim.upper_mm - dim.lower_mm) / (dim.levels.max(2) - 1) as f64;
                    dim.lower_mm = -0.5 * h;
                    dim.upper_mm = 0.5 * h;
                }
            }
            // The base is the variant's stretch alone (its pose is the
            // rigid part the projection refits).
            let base: Vec<crate::planner::geometry::math::Vec3> =
                nodes.iter().map(|x| best.variant.apply(x) - x).collect();
            let mut h = crate::planner::algorithms::nicp::register_with(
                &ps.template,
                &tc_target,
                p,
                Some(crate::planner::algorithms::nicp::Bounds {
                    spec,
                    residual: Some((&residual, &base)),
                }),
                Some(&disp),
                progress,
            )?;
            h.report.view_placement = view_fit.clone();
            let field = Field::new(nodes, &h.displacement, p.field_k)?;
            let mesh = field.deform_mesh(cad);
            let (rmse, within) = pointcloud_rmse(&seg.data_points, &mesh, limit)?;
            methods.push(MethodResult {
                method: Method::Hybrid,
                deformation: Arc::new(h),
                field: Arc::new(field),
                mesh: Arc::new(mesh),
                fit: MethodFit {
                    method: "hybrid".into(),
                    pointcloud_rmse_mm: rmse,
                    within_limit: within,
                    limit_mm: limit,
                },
            });
        }
        variants = Some(v);
    }
    progress.report("deform", 1.0, "done");
    Ok(DeformOutput {
        segment: seg.clone(),
        methods,
        variants,
        selected: method,
        warnings,
    })
}

/// The displacement of a vertex of the CAD as a method estimates it, in the
/// robot frame: where the method puts the (real) vertex.
pub fn placed_vertex(out: &DeformOutput, m: &MethodResult, v: &Point3) -> Point3 {
    let t = out.segment.part.t_part_from_robot.inverse();
    t * (v + m.field.at(v))
}
