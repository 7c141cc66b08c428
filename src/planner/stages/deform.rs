//! The deform stage: the template deformed to the final segmentation's
//! non-burr points by plain NICP and by TC-NICP (both kept, so the viewer
//! can switch), the rigid baseline (no displacement), and the job's method
//! selected for the stages after it.

use crate::planner::algorithms::localise::deformed::{self, DeformedEvidence};
use crate::planner::algorithms::mesh_fit::{pointcloud_rmse, pointcloud_rmse_to};
use crate::planner::algorithms::nicp::{Deformation, Field, Target};
use crate::planner::algorithms::variants::VariantOutput;
use crate::planner::algorithms::views::ViewFit;
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::method::Method;
use crate::planner::model::params::DeformParams;
use crate::planner::model::params::VariantParams;
use crate::planner::model::tolerance::ToleranceSpec;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::rigid::RigidOutput;
use crate::planner::stages::segment::SegmentOutput;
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

/// The deform stage's output: every method's deformation of the template.
pub struct DeformOutput {
    /// Rigid, NICP, TC-NICP, in that order; then variants and hybrid when
    /// the job's method is one of those.
    pub methods: Vec<MethodResult>,
    /// The tolerance variants' ranking (variant and hybrid methods).
    pub variants: Option<VariantOutput>,
    /// The job's method: what the path stage uses.
    pub selected: Method,
    /// The pose against its rival after each was deformed within the
    /// tolerances: only where the rigid stage's evidence was not clear.
    pub pose_deformed: Option<DeformedEvidence>,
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
            methods: self.methods.clone(),
            variants: self.variants.clone(),
            selected: m,
            pose_deformed: self.pose_deformed.clone(),
            warnings: self.warnings.clone(),
        }
    }
}

/// Plain NICP continues from the segmentation's last fit (to the placed
/// views) only where no view was moved by more than this, mm.
const NICP_WARM_MAX_MOVE_MM: f64 = 0.5;

/// What the deform stage reads: the CAD and the tolerances, and the
/// segmentation (its part-frame scan, template and non-burr points).
#[derive(Clone, Copy)]
pub struct DeformInput<'a> {
    pub inputs: &'a Inputs,
    pub segment: &'a SegmentOutput,
    /// The located pose and its rival (where the rigid stage could not
    /// tell them apart, they are compared again after the deformation).
    pub rigid: Option<&'a RigidOutput>,
    /// The scan's measured scatter, mm (the cap of that comparison).
    pub scatter_mm: f64,
}

/// What every fit of the stage shares.
struct Fits<'a> {
    seg: &'a SegmentOutput,
    cad: &'a TriMesh,
    spec: &'a ToleranceSpec,
    p: &'a DeformParams,
    /// Point-cloud RMSE over the data points within this, mm.
    limit: f64,
    progress: &'a Progress,
}

impl Fits<'_> {
    /// NICP (`bounded` false) or TC-NICP of the template to `t`, from
    /// `init` where given.
    fn fit(&self, t: &Target, bounded: bool, init: Option<&[Vec3]>) -> Result<Deformation> {
        let tpl = &self.seg.part.template;
        let bounds = bounded.then_some(self.spec);
        crate::planner::algorithms::nicp::fit(tpl, t, self.p, bounds, init, self.progress)
    }

    /// A method's field, mesh and point-cloud RMSE.
    fn finish(&self, m: Method, d: Deformation) -> Result<MethodResult> {
        let ps = &self.seg.part;
        let field = Field::new(&ps.template.nodes, &d.displacement, self.p.field_k)?;
        // The rigid baseline's model is the CAD, indexed once per part scan.
        let (mesh, (rmse, within)) = if m == Method::Rigid {
            let fit = pointcloud_rmse_to(&self.seg.data_points, &ps.cad_query, self.limit);
            (self.cad.clone(), fit)
        } else {
            let mesh = field.deform_mesh(self.cad);
            let fit = pointcloud_rmse(&self.seg.data_points, &mesh, self.limit)?;
            (mesh, fit)
        };
        Ok(self.result(m, d, field, mesh, (rmse, within)))
    }

    fn result(
        &self,
        m: Method,
        d: Deformation,
        field: Field,
        mesh: TriMesh,
        (rmse, within): (f64, f64),
    ) -> MethodResult {
        MethodResult {
            method: m,
            deformation: Arc::new(d),
            field: Arc::new(field),
            mesh: Arc::new(mesh),
            fit: MethodFit {
                method: m.name().into(),
                pointcloud_rmse_mm: rmse,
                within_limit: within,
                limit_mm: self.limit,
            },
        }
    }
}

/// The deform stage.
pub fn run(
    input: &DeformInput,
    p: &DeformParams,
    vp: &VariantParams,
    method: Method,
    seed: u64,
    progress: &Progress,
) -> Result<DeformOutput> {
    let seg = input.segment;
    let mut warnings = Vec::new();
    let spec = &input.inputs.tolerances;
    if spec.dimensions.is_empty() && spec.profile_mm == 0.0 {
        warnings.push(
            "the tolerance spec allows no deformation (no dimensions, profile 0 mm): TC-NICP can only refine the rigid pose".into(),
        );
    }
    let fits = Fits {
        seg,
        cad: &input.inputs.cad,
        spec,
        p,
        limit: p.max_correspondence_mm.max(1.0) * 2.0,
        progress,
    };
    progress.check()?;
    progress.report(Stage::Deform, 0.0, "NICP and TC-NICP");
    // One index over the data for every fit of this stage.
    let tree = KdTree::new(&seg.data_points);
    let u = 2.0 * input.scatter_mm;
    let target = Target::new(&seg.data_points, &seg.data_normals, &tree, u);
    // TC-NICP and the hybrid deform to the views placed on the tolerance
    // model (plain NICP, the baseline, to the scan as it is).
    let view_fit = seg.view_fit.as_ref().map(|f| (**f).clone());
    let placed = seg
        .view_fit
        .as_ref()
        .zip(seg.data_views.as_ref())
        .map(|(f, views)| f.place(&seg.data_points, &seg.data_normals, views.iter().copied()));
    let placed_tree = placed.as_ref().map(|(pts, _)| KdTree::new(pts));
    let tc_target = match (&placed, &placed_tree) {
        (Some((pts, nrm)), Some(tree)) => Target::new(pts, nrm, tree, u),
        _ => Target::new(&seg.data_points, &seg.data_normals, &tree, u),
    };
    let mut methods = rigid_nicp_tcnicp(&fits, &target, &tc_target, &view_fit)?;
    let mut variants = None;
    if matches!(method, Method::Variants | Method::Hybrid) {
        let (v, more) = variants_and_hybrid(
            &fits,
            &tc_target,
            &view_fit,
            method == Method::Hybrid,
            vp,
            seed,
        )?;
        methods.extend(more);
        variants = Some(v);
    }
    let pose_deformed = match methods.iter().find(|m| m.method == Method::Tcnicp) {
        Some(tc) => deformed::after_deformation(
            input.rigid.and_then(RigidOutput::evidence_to_weigh),
            &seg.part.t_part_from_robot,
            &deformed::Located {
                template: &seg.part.template,
                cad: fits.cad,
                points: &seg.data_points,
                normals: &seg.data_normals,
                mesh: &tc.mesh,
                uncertainty_mm: u,
            },
            (spec, p),
            input.scatter_mm,
            progress,
        )?,
        None => None,
    };
    progress.report(Stage::Deform, 1.0, "done");
    Ok(DeformOutput {
        methods,
        variants,
        selected: method,
        pose_deformed,
        warnings,
    })
}

/// The rigid baseline, plain NICP (to `target`) and TC-NICP (to
/// `tc_target`, the placed views where there are), in that order.
fn rigid_nicp_tcnicp(
    fits: &Fits,
    target: &Target,
    tc_target: &Target,
    view_fit: &Option<ViewFit>,
) -> Result<Vec<MethodResult>> {
    let seg = fits.seg;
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
    let tc = || {
        let d = fits.fit(tc_target, true, warm)?;
        let mut d = if warm.is_some() && d.history.iter().any(|h| h.projected > 0) {
            fits.fit(tc_target, true, None)?
        } else {
            d
        };
        d.report.view_placement = view_fit.clone();
        Ok::<_, Error>(d)
    };
    // The two fits are independent (and each deterministic): side by side,
    // since each is mostly sequential (the solver's small systems); the
    // rigid baseline's fit after TC-NICP's.
    let (nicp, (tcnicp, rigid)) = rayon::join(
        || fits.finish(Method::Nicp, fits.fit(target, false, nicp_warm)?),
        || {
            let t = tc().and_then(|d| fits.finish(Method::Tcnicp, d));
            let zero = Deformation::zero(&seg.part.template);
            (t, fits.finish(Method::Rigid, zero))
        },
    );
    fits.progress
        .report(Stage::Deform, 0.9, "deformed meshes and their fit");
    Ok(vec![rigid?, nicp?, tcnicp?])
}

/// The tolerance variants matched to the non-burr points and the best one
/// as a method; with `hybrid`, TC-NICP from the best variant too.
fn variants_and_hybrid(
    fits: &Fits,
    tc_target: &Target,
    view_fit: &Option<ViewFit>,
    hybrid: bool,
    vp: &VariantParams,
    seed: u64,
) -> Result<(VariantOutput, Vec<MethodResult>)> {
    let (seg, cad, spec, p) = (fits.seg, fits.cad, fits.spec, fits.p);
    let ps = &seg.part;
    let progress = fits.progress;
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
    let disp: Vec<Vec3> = nodes.iter().map(|x| model(x) - x).collect();
    // The variant's displacement about its own placement is its stretch,
    // which the tolerances allow by construction: that placement is the
    // datum the admissible sets hold about.
    let mut d = Deformation::given(&ps.template, disp.clone(), "variants", t_inv);
    d.report.seconds = v.seconds;
    let field = Field::new(nodes, &disp, p.field_k)?;
    let mesh = TriMesh::new(
        cad.vertices.iter().map(model).collect(),
        cad.triangles.clone(),
    );
    let fit = pointcloud_rmse(&seg.data_points, &mesh, fits.limit)?;
    let mut methods = vec![fits.result(Method::Variants, d, field, mesh, fit)];
    if hybrid {
        progress.report(Stage::Deform, 0.9, "hybrid: TC-NICP from the best variant");
        let residual = best.variant.residual_spec(spec);
        // The base is the variant's stretch alone (its pose is the
        // rigid part the projection refits).
        let base: Vec<Vec3> = nodes.iter().map(|x| best.variant.apply(x) - x).collect();
        let mut h = crate::planner::algorithms::nicp::register_with(
            &ps.template,
            tc_target,
            p,
            Some(crate::planner::algorithms::nicp::Bounds {
                spec,
                residual: Some((&residual, &base)),
            }),
            Some(&disp),
            progress,
        )?;
        h.report.view_placement = view_fit.clone();
        methods.push(fits.finish(Method::Hybrid, h)?);
    }
    Ok((v, methods))
}
