//! Layers from the pipeline's results: the one place planner f64 becomes
//! render f32. Each stage adds what it can show.

use crate::planner::algorithms::burr_plane::BurrPlaneFit;
use crate::planner::geometry::math::{Iso3, Point3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::stages::inputs::Inputs;
use crate::render::colormap::Colormap;
use crate::render::layers::{ColourMode, Colours, Geometry, Layer, Legend};
use rayon::prelude::*;

pub fn f3(p: &Point3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

pub fn mat4(t: &Iso3) -> glam::Mat4 {
    let m = t.to_homogeneous();
    glam::Mat4::from_cols_array(&std::array::from_fn(|i| m[(i % 4, i / 4)] as f32))
}

/// The scan: RGB when the file has colours, height, view index.
pub fn scan_layer(i: &Inputs) -> Layer {
    let s = &i.scan;
    let positions: Vec<[f32; 3]> = s.points.iter().map(f3).collect();
    let mut modes = Vec::new();
    if let Some(c) = &s.colors {
        modes.push(ColourMode {
            name: "RGB".into(),
            colours: Colours::PerElement(c.clone()),
            legend: Legend::None,
            readout: None,
        });
    }
    let z: Vec<f32> = positions.iter().map(|p| p[2]).collect();
    modes.push(ColourMode::scalar(
        "height (Z)",
        z,
        "mm",
        Colormap::Viridis,
        None,
    ));
    if let Some(v) = &s.views {
        let mut ids: Vec<u32> = v.clone();
        ids.sort_unstable();
        ids.dedup();
        let dense: Vec<u32> = v
            .iter()
            .map(|x| ids.binary_search(x).unwrap_or(0) as u32)
            .collect();
        let labels: Vec<String> = ids.iter().map(|i| format!("view {i}")).collect();
        modes.push(ColourMode::categories("view", &dense, &labels));
    }
    let mut l = Layer::new("scan", "Scan", Geometry::Points { positions }, modes);
    l.pickable = true;
    l
}

/// A mesh as expanded triangles with face normals.
pub fn mesh_geometry(m: &TriMesh) -> Geometry {
    let fn_ = m.face_normals();
    let mut positions = Vec::with_capacity(m.triangles.len() * 3);
    let mut normals = Vec::with_capacity(m.triangles.len() * 3);
    for (t, n) in m.triangles.iter().zip(&fn_) {
        for &v in t {
            positions.push(f3(&m.vertices[v as usize]));
            normals.push([n.x as f32, n.y as f32, n.z as f32]);
        }
    }
    Geometry::Mesh { positions, normals }
}

pub fn cad_nominal_layer(i: &Inputs) -> Layer {
    let mut l = Layer::new(
        "cad.nominal",
        "CAD, nominal (part frame)",
        mesh_geometry(&i.cad),
        vec![ColourMode::uniform("grey", [170, 175, 185])],
    );
    l.visible = false;
    l
}

/// The CAD placed by registration, translucent over the scan.
pub fn cad_placed_layer(i: &Inputs, t_robot_from_part: &Iso3) -> Layer {
    let mut l = Layer::new(
        "cad.placed",
        "CAD, placed by registration",
        mesh_geometry(&i.cad),
        vec![ColourMode::uniform("blue-grey", [120, 150, 200])],
    );
    l.model = mat4(t_robot_from_part);
    l.opacity = 0.45;
    l
}

/// A reference grid in the part's base plane (the CAD's lowest z, part
/// frame), placed with the CAD: lines every 1, 2 or 5 x 10^k mm (about ten
/// across the part) over its footprint and one spacing more. Hidden at first.
pub fn base_grid_layer(i: &Inputs, t_robot_from_part: &Iso3) -> Option<Layer> {
    let b = i.cad.aabb()?;
    let e = b.extent();
    let step = crate::app::viewport::nice_length((e.x.max(e.y) / 10.0).max(1e-3) as f32) as f64;
    let lo = (
        (b.min.x / step).floor() - 1.0,
        (b.min.y / step).floor() - 1.0,
    );
    let hi = ((b.max.x / step).ceil() + 1.0, (b.max.y / step).ceil() + 1.0);
    let z = b.min.z;
    let mut segments = Vec::new();
    let mut x = lo.0;
    while x <= hi.0 + 1e-9 {
        segments.push([
            f3(&Point3::new(x * step, lo.1 * step, z)),
            f3(&Point3::new(x * step, hi.1 * step, z)),
        ]);
        x += 1.0;
    }
    let mut y = lo.1;
    while y <= hi.1 + 1e-9 {
        segments.push([
            f3(&Point3::new(lo.0 * step, y * step, z)),
            f3(&Point3::new(hi.0 * step, y * step, z)),
        ]);
        y += 1.0;
    }
    let mut l = Layer::new(
        "grid.base",
        &format!("Grid in the part's base plane ({step} mm)"),
        Geometry::Lines {
            segments,
            width_px: 1.0,
        },
        vec![ColourMode::uniform("grey", [150, 155, 165])],
    );
    l.model = mat4(t_robot_from_part);
    l.visible = false;
    Some(l)
}

/// Signed distance of every scan point to the placed CAD (outside +), mm;
/// NaN beyond `max_mm` (not part of the CAD's surface).
pub fn deviation_to_cad(i: &Inputs, t_robot_from_part: &Iso3, max_mm: f64) -> Vec<f32> {
    deviation_to_mesh(&i.cad, &i.scan.points, t_robot_from_part, max_mm)
}

/// Signed distance of `points` (robot frame) to `mesh` (part frame) placed
/// by `t_robot_from_part` (outside +), mm; NaN beyond `max_mm`.
pub fn deviation_to_mesh(
    mesh: &TriMesh,
    points: &[Point3],
    t_robot_from_part: &Iso3,
    max_mm: f64,
) -> Vec<f32> {
    use parry3d_f64::query::PointQuery;
    let Ok(mesh) = mesh.to_parry() else {
        return vec![f32::NAN; points.len()];
    };
    let inv = t_robot_from_part.inverse();
    points
        .par_iter()
        .map(|p| {
            let q = inv * p;
            let pr = mesh.project_local_point(&q, true);
            let d = (pr.point - q).norm();
            if d > max_mm {
                f32::NAN
            } else if pr.is_inside {
                -d as f32
            } else {
                d as f32
            }
        })
        .collect()
}

/// Adds the deviation mode to the scan layer (replacing an older one).
pub fn add_deviation_mode(scan: &mut Layer, dev: Vec<f32>) {
    add_distance_mode(scan, "distance to registered CAD", dev, |_| false, true);
}

/// Adds a signed-distance mode called `name` (removing modes `drop` names);
/// it becomes the active mode when `activate`, else the active one stays.
pub fn add_distance_mode(
    scan: &mut Layer,
    name: &str,
    dev: Vec<f32>,
    drop: impl Fn(&str) -> bool,
    activate: bool,
) {
    let active = scan.mode().map(|m| m.name.clone());
    scan.modes.retain(|m| m.name != name && !drop(&m.name));
    let r = crate::render::layers::robust_range(&dev);
    let m = r[0].abs().max(r[1].abs()).max(0.1);
    scan.modes.push(ColourMode::scalar(
        name,
        dev,
        "mm",
        Colormap::Turbo,
        Some([-m, m]),
    ));
    scan.active_mode = match active {
        Some(a) if !activate => scan
            .modes
            .iter()
            .position(|m| m.name == a)
            .unwrap_or(scan.modes.len() - 1),
        _ => scan.modes.len() - 1,
    };
    scan.version += 1;
}

/// Pick markers (drawn large) and the burr plane with its normal.
pub fn picks_layer(picks: &[Point3]) -> Layer {
    let mut l = Layer::new(
        "picks",
        "Burr-plane picks",
        Geometry::Points {
            positions: picks.iter().map(f3).collect(),
        },
        vec![ColourMode::uniform("yellow", [250, 215, 40])],
    );
    l.point_scale = 3.0;
    l
}

/// The fitted plane as a translucent square over the scan's extent, and
/// its normal as an arrow.
pub fn plane_layers(fit: &BurrPlaneFit, centre: Point3, half_mm: f64) -> [Layer; 2] {
    let pl = &fit.plane;
    let c = pl.project(&centre);
    let n = pl.normal.into_inner();
    let (u, v) = crate::planner::geometry::math::plane_basis(&n);
    let corner = |a: f64, b: f64| f3(&(c + u * a * half_mm + v * b * half_mm));
    let q = [
        corner(-1.0, -1.0),
        corner(1.0, -1.0),
        corner(1.0, 1.0),
        corner(-1.0, 1.0),
    ];
    let nf = [n.x as f32, n.y as f32, n.z as f32];
    let mut plane = Layer::new(
        "burr.plane",
        "Burr growth plane",
        Geometry::Mesh {
            positions: [0, 1, 2, 0, 2, 3].iter().map(|&i| q[i]).collect(),
            normals: vec![nf; 6],
        },
        vec![ColourMode::uniform("magenta", [220, 80, 200])],
    );
    plane.opacity = 0.3;
    let len = half_mm * 0.4;
    let tip = c + n * len;
    let (a, b) = (u * len * 0.12, n * len * 0.2);
    let segs = vec![
        [f3(&c), f3(&tip)],
        [f3(&tip), f3(&(tip - b + a))],
        [f3(&tip), f3(&(tip - b - a))],
    ];
    let arrow = Layer::new(
        "burr.normal",
        "Burr plane normal",
        Geometry::Lines {
            segments: segs,
            width_px: 3.0,
        },
        vec![ColourMode::uniform("magenta", [240, 110, 220])],
    );
    [plane, arrow]
}

/// The prepared scan's normals as arrows (3 mm), thinned with the zoom.
pub fn normals_layer(
    points: &[Point3],
    normals: &[crate::planner::geometry::math::Vec3],
    voxel_mm: f64,
) -> Layer {
    let starts: Vec<[f32; 3]> = points.iter().map(f3).collect();
    let vecs: Vec<[f32; 3]> = normals
        .iter()
        .map(|n| [n.x as f32 * 3.0, n.y as f32 * 3.0, n.z as f32 * 3.0])
        .collect();
    let (g, _) = crate::render::layers::arrows(&starts, &vecs, 1.0, 1);
    let mut l = Layer::new(
        "scan.normals",
        "Scan normals (prepared)",
        g,
        vec![ColourMode::uniform("cyan", [80, 210, 230])],
    );
    l.subsample = Some(crate::render::layers::Subsample {
        per_item: 3,
        spacing_mm: voxel_mm as f32,
        min_px: 10.0,
    });
    l.visible = false;
    l
}

/// Per scan point: the burr criterion `B` (NaN outside the band or
/// unmatched) and the label (0 outside the band, 1 surface, 2 burr).
pub fn burr_values(seg: &crate::planner::stages::segment::SegmentOutput) -> (Vec<f32>, Vec<u32>) {
    let n = seg.part.scan.len();
    let mut b = vec![f32::NAN; n];
    let mut label = vec![0u32; n];
    let f = &seg.features;
    for (k, &i) in f.band.iter().enumerate() {
        let i = i as usize;
        if f.matched[k] {
            b[i] = seg.score[k] as f32;
        }
        label[i] = if seg.burr[k] { 2 } else { 1 };
    }
    (b, label)
}

/// Adds (or replaces) the scan's burr modes: `B` and the mask.
/// The burr modes on the scan layer (replacing older ones): the mask is
/// made the active mode when they first arrive; on a re-run the mode the
/// operator was looking at stays.
pub fn add_burr_modes(
    scan: &mut Layer,
    b: Vec<f32>,
    label: &[u32],
    b_thr: f64,
    prefer: Option<&str>,
) {
    let names = ["burr criterion B", "burr mask"];
    let rerun = names
        .iter()
        .all(|n| scan.modes.iter().any(|m| m.name == *n));
    let was = scan.mode().map(|m| m.name.clone());
    scan.modes.retain(|m| !names.contains(&m.name.as_str()));
    let hi = crate::render::layers::robust_range(&b)[1].max(2.0 * b_thr as f32);
    scan.modes.push(ColourMode::scalar(
        names[0],
        b,
        "",
        Colormap::Turbo,
        Some([0.0, hi]),
    ));
    scan.modes.push(ColourMode::categories(
        names[1],
        label,
        &[
            "outside the band".to_string(),
            "surface".to_string(),
            format!("burr (B above {b_thr})"),
        ],
    ));
    // The job's saved view first, then (on a re-run) the mode shown.
    scan.active_mode = prefer
        .map(String::from)
        .or(was.filter(|_| rerun))
        .and_then(|w| scan.modes.iter().position(|m| m.name == w))
        .unwrap_or(scan.modes.len() - 1);
    scan.version += 1;
}

/// Displacement arrows are drawn this many times their length.
pub const ARROW_SCALE: f32 = 5.0;

/// One method's deformed CAD (placed by the registration), coloured by
/// |V| at each vertex; its displacement arrows (drawn [`ARROW_SCALE`] times
/// their length) and the nodes at their bound.
pub fn deformed_layers(
    key: &str,
    label: &str,
    m: &crate::planner::stages::deform::MethodResult,
    nominal: &TriMesh,
    nodes: &[Point3],
    spacing_mm: f64,
    t_robot_from_part: &Iso3,
) -> Vec<Layer> {
    let scale = ARROW_SCALE;
    let mesh = &m.mesh;
    let g = mesh_geometry(mesh);
    let d = &m.deformation;
    // |V| at each vertex: the displaced vertex minus the nominal one.
    let per_vertex: Vec<f32> = mesh
        .vertices
        .iter()
        .zip(&nominal.vertices)
        .map(|(a, b)| (a - b).norm() as f32)
        .collect();
    let vmag: Vec<f32> = mesh
        .triangles
        .iter()
        .flat_map(|t| t.iter().map(|&v| per_vertex[v as usize]))
        .collect();
    let mut surf = Layer::new(
        &format!("{key}.mesh"),
        &format!("CAD deformed by {label}"),
        g,
        vec![
            ColourMode::scalar("|V|", vmag, "mm", Colormap::Viridis, None),
            ColourMode::uniform("grey", [170, 175, 185]),
        ],
    );
    surf.model = mat4(t_robot_from_part);
    surf.opacity = 0.8;
    let starts: Vec<[f32; 3]> = nodes.iter().map(f3).collect();
    let vecs: Vec<[f32; 3]> = d
        .displacement
        .iter()
        .map(|v| [v.x as f32 * scale, v.y as f32 * scale, v.z as f32 * scale])
        .collect();
    let (ag, owner) = crate::render::layers::arrows(&starts, &vecs, 1.5, 2);
    let amag: Vec<f32> = owner
        .iter()
        .map(|&i| d.displacement[i].norm() as f32)
        .collect();
    let mut arrows = Layer::new(
        &format!("{key}.arrows"),
        &format!("{label} displacements (x{scale})"),
        ag,
        vec![ColourMode::scalar(
            "|v|",
            amag,
            "mm",
            Colormap::Viridis,
            None,
        )],
    );
    arrows.model = mat4(t_robot_from_part);
    arrows.visible = false;
    arrows.subsample = Some(crate::render::layers::Subsample {
        per_item: 3,
        spacing_mm: spacing_mm as f32,
        min_px: 14.0,
    });
    let bound: Vec<[f32; 3]> = nodes
        .iter()
        .zip(&d.displacement)
        .zip(&d.at_bound)
        .filter(|(_, b)| **b)
        .map(|((x, v), _)| f3(&(x + v)))
        .collect();
    let n_bound = bound.len();
    let mut at_bound = Layer::new(
        &format!("{key}.bound"),
        &format!("{label} nodes at their bound ({n_bound})"),
        Geometry::Points { positions: bound },
        vec![ColourMode::uniform("red", [235, 60, 50])],
    );
    at_bound.model = mat4(t_robot_from_part);
    at_bound.point_scale = 2.5;
    vec![surf, arrows, at_bound]
}

/// A tolerance variant's mesh (part frame) placed as its GICP match put it:
/// `x -> T⁻¹ variant(x)`.
pub fn variant_mesh(
    cad: &TriMesh,
    s: &crate::planner::algorithms::variants::VariantScore,
) -> TriMesh {
    let t = s.t_variant_scan.inverse();
    TriMesh::new(
        cad.vertices
            .iter()
            .map(|x| t * s.variant.apply(x))
            .collect(),
        cad.triangles.clone(),
    )
}

/// The layer of one variant, over the scan.
pub fn variant_layer(mesh: &TriMesh, rank: usize, label: &str, t_robot_from_part: &Iso3) -> Layer {
    let mut l = Layer::new(
        "variant.view",
        &format!("Variant {rank}: {label}"),
        mesh_geometry(mesh),
        vec![ColourMode::uniform("amber", [230, 170, 70])],
    );
    l.model = mat4(t_robot_from_part);
    l.opacity = 0.5;
    l
}

/// The planned path: the contact contour and the TCP path, each coloured by
/// feed rate or burr height; the tool axes; the burr grid cells in the
/// plane coloured by dilation layer. All placed by the located pose.
pub fn path_layers(plan: &crate::planner::pipeline::Plan) -> Vec<Layer> {
    let (f, h, path) = (&*plan.feed, &*plan.heights, &*plan.path);
    let model = mat4(&path.t_robot_from_part);
    let n = path.contact.len();
    let segs = if path.closed { n } else { n.saturating_sub(1) };
    let polyline = |pts: &[Point3]| -> Vec<[[f32; 3]; 2]> {
        (0..segs)
            .map(|i| [f3(&pts[i]), f3(&pts[(i + 1) % n])])
            .collect()
    };
    let feed: Vec<f32> = (0..segs).map(|i| f.feed_mm_s[i] as f32).collect();
    let height: Vec<f32> = (0..segs).map(|i| h.height_mm[i] as f32).collect();
    // The feed's legend spans the feeds planned (not from 0).
    let fmax = f.feed_mm_s.iter().copied().fold(0.0, f64::max) as f32;
    let fmin = f.feed_mm_s.iter().copied().fold(f64::INFINITY, f64::min) as f32;
    let fmin = if fmin.is_finite() { fmin } else { 0.0 };
    let hmax = (h.max_height_mm as f32).max(h.grid.cell_mm as f32);
    let modes = || {
        vec![
            ColourMode::scalar(
                "feed rate",
                feed.clone(),
                "mm/s",
                Colormap::Turbo,
                Some([fmin, fmax.max(fmin + 0.1)]),
            ),
            ColourMode::scalar(
                "burr height",
                height.clone(),
                "mm",
                Colormap::Viridis,
                Some([0.0, hmax]),
            ),
        ]
    };
    let mut contact = Layer::new(
        "path.contact",
        "Contact contour",
        Geometry::Lines {
            segments: polyline(&path.contact),
            width_px: 3.0,
        },
        modes(),
    );
    contact.model = model;
    let mut tcp = Layer::new(
        "path.tcp",
        "Tool centre point path",
        Geometry::Lines {
            segments: polyline(&path.tcp),
            width_px: 2.0,
        },
        modes(),
    );
    tcp.model = model;
    // Tool axes every ~10 mm: 15 mm from the tip toward the spindle.
    let a = path.axis();
    let every = ((10.0 / path.params.spacing_mm).round() as usize).max(1);
    let axes: Vec<[[f32; 3]; 2]> = (0..n)
        .step_by(every)
        .map(|i| [f3(&path.tcp[i]), f3(&(path.tcp[i] + a * 15.0))])
        .collect();
    let mut axes_l = Layer::new(
        "path.axes",
        "Tool axes",
        Geometry::Lines {
            segments: axes,
            width_px: 1.5,
        },
        vec![ColourMode::uniform("white", [235, 235, 235])],
    );
    axes_l.model = model;
    axes_l.visible = false;
    let g = &h.grid;
    let cells: Vec<usize> = (0..g.burr.len()).filter(|&k| g.burr[k]).collect();
    let ij: Vec<(i32, i32)> = cells
        .iter()
        .map(|&k| ((k % g.nx) as i32, (k / g.nx) as i32))
        .collect();
    let o = g.origin + g.u * g.u0 + g.v * g.v0;
    let geom = crate::render::layers::grid_cells(
        glam::Vec3::from(f3(&o)),
        glam::Vec3::new(g.u.x as f32, g.u.y as f32, g.u.z as f32),
        glam::Vec3::new(g.v.x as f32, g.v.y as f32, g.v.z as f32),
        g.cell_mm as f32,
        &ij,
    );
    let layer_of: Vec<f32> = cells
        .iter()
        .flat_map(|&k| std::iter::repeat_n(g.layer[k].max(0) as f32, 6))
        .collect();
    let lmax = layer_of.iter().copied().fold(1.0, f32::max);
    let mut grid = Layer::new(
        "heights.grid",
        &format!("Burr grid ({} cells of {:.2} mm)", cells.len(), g.cell_mm),
        geom,
        vec![ColourMode::scalar(
            "dilation layer",
            layer_of,
            "layer",
            Colormap::Viridis,
            Some([0.0, lmax]),
        )],
    );
    grid.model = model;
    grid.opacity = 0.7;
    grid.visible = false;
    let mut out = vec![contact, tcp, axes_l, grid];
    out.extend(check_layers(plan));
    out
}

/// Red for a failed check, amber for a marginal one (the export dialog's
/// colours), orange for the spans the tool bridges.
const FAILED_RGB: [u8; 3] = [235, 60, 50];
const MARGINAL_RGB: [u8; 3] = [240, 170, 30];
const BRIDGED_RGB: [u8; 3] = [255, 120, 0];

/// Where the plan checks point: the targets a failed (red) or marginal
/// (amber) check or a gate finding names, at their tool centre points;
/// and the contour
/// spans the tool bridges (orange), each along the contact contour.
pub fn check_layers(plan: &crate::planner::pipeline::Plan) -> Vec<Layer> {
    use crate::planner::stages::export::checks::Verdict;
    let path = &*plan.path;
    let model = mat4(&path.t_robot_from_part);
    let mut out = Vec::new();
    // Each target once, failed before marginal.
    let mut mark: Vec<Option<bool>> = vec![None; path.tcp.len()];
    for c in &plan.export.gate.checks {
        let failed = match c.verdict {
            Verdict::Fail => true,
            Verdict::Marginal => false,
            Verdict::Pass => continue,
        };
        for &t in &c.targets {
            if let Some(m) = mark.get_mut(t) {
                *m = Some(m.unwrap_or(false) || failed);
            }
        }
    }
    // The gate's per-target findings refuse the plan as a failed check does.
    for f in &plan.export.gate.findings {
        if let Some(m) = mark.get_mut(f.index) {
            *m = Some(true);
        }
    }
    let (positions, colours): (Vec<[f32; 3]>, Vec<[u8; 3]>) = mark
        .iter()
        .enumerate()
        .filter_map(|(t, m)| {
            m.map(|failed| {
                let rgb = if failed { FAILED_RGB } else { MARGINAL_RGB };
                (f3(&path.tcp[t]), rgb)
            })
        })
        .unzip();
    if !positions.is_empty() {
        let failed = colours.iter().filter(|c| **c == FAILED_RGB).count();
        let mut l = Layer::new(
            "checks.targets",
            &format!(
                "Targets the checks name ({failed} failed, {} marginal)",
                positions.len() - failed
            ),
            Geometry::Points { positions },
            vec![ColourMode {
                name: "verdict".into(),
                colours: crate::render::layers::Colours::PerElement(colours),
                legend: crate::render::layers::Legend::Categories(vec![
                    (FAILED_RGB, "failed check".into()),
                    (MARGINAL_RGB, "marginal check".into()),
                ]),
                readout: None,
            }],
        );
        l.model = model;
        l.point_scale = 4.0;
        out.push(l);
    }
    // The pose the part could be confused with, where the check doubts the
    // located one: the CAD there, beside the located CAD.
    let doubted = plan
        .export
        .gate
        .checks
        .iter()
        .any(|c| c.id == "localisation.pose_margin" && c.verdict != Verdict::Pass);
    if let Some(e) = plan.rigid.pose_evidence.as_ref().filter(|_| doubted) {
        let mut l = Layer::new(
            "checks.rival_pose",
            &format!(
                "CAD at the pose it could be confused with: {} ({} scan points for it, {} for the located pose)",
                e.rival, e.rival_only, e.pose_only
            ),
            mesh_geometry(&plan.inputs.cad),
            vec![ColourMode::uniform("red", FAILED_RGB)],
        );
        l.model = mat4(&e.rival_pose.inverse());
        l.opacity = 0.45;
        out.push(l);
    }
    let c = &path.contour;
    let s = &path.contour_s_mm;
    let mut segments = Vec::new();
    for span in &path.unreachable {
        let inside = |k: usize| {
            let x = s[k];
            if span.from_s_mm <= span.to_s_mm {
                (span.from_s_mm..=span.to_s_mm).contains(&x)
            } else {
                // A span across the contour's start.
                x >= span.from_s_mm || x <= span.to_s_mm
            }
        };
        let n = c.len().min(s.len());
        let last = if path.closed { n } else { n.saturating_sub(1) };
        for k in 0..last {
            let k1 = (k + 1) % n;
            if inside(k) && inside(k1) {
                segments.push([f3(&c[k]), f3(&c[k1])]);
            }
        }
    }
    if !segments.is_empty() {
        let mut l = Layer::new(
            "checks.bridged",
            &format!(
                "Contour the tool bridges ({} span(s), {:.1} mm)",
                path.unreachable.len(),
                path.unreachable.iter().map(|u| u.length_mm).sum::<f64>()
            ),
            Geometry::Lines {
                segments,
                width_px: 5.0,
            },
            vec![ColourMode::uniform("orange", BRIDGED_RGB)],
        );
        l.model = model;
        out.push(l);
    }
    out
}

/// The burr mask for other weights or threshold, from a segmentation's
/// features (no new correspondences): per scan point `B` (NaN outside the
/// band or unmatched) and the label, and the burr count. What the panel
/// shows at once while the full re-run follows.
pub fn burr_preview(
    seg: &crate::planner::stages::segment::SegmentOutput,
    w1: f64,
    w2: f64,
    b_thr: f64,
) -> (Vec<f32>, Vec<u32>, usize) {
    let n = seg.part.scan.len();
    let f = &seg.features;
    // The segmentation's own rule (`BurrFeatures::mask`), not a copy of it.
    let (score, mask) = (f.score(w1, w2), f.mask(w1, w2, b_thr));
    let mut b = vec![f32::NAN; n];
    let mut label = vec![0u32; n];
    for (k, &i) in f.band.iter().enumerate() {
        let i = i as usize;
        if f.matched[k] {
            b[i] = score[k] as f32;
        }
        label[i] = if mask[k] { 2 } else { 1 };
    }
    (b, label, mask.iter().filter(|m| **m).count())
}

/// A marker at a place along the path (robot frame), from a plot click.
pub fn highlight_layer(p: &Point3) -> Layer {
    let mut l = Layer::new(
        "highlight",
        "Selected place on the path",
        Geometry::Points {
            positions: vec![f3(p)],
        },
        vec![ColourMode::uniform("magenta", [255, 60, 220])],
    );
    l.point_scale = 5.0;
    l
}

/// One method's planned contact path (robot frame) in its colour, for the
/// comparison.
pub fn compare_layer(
    m: crate::planner::model::method::Method,
    pts: &[Point3],
    closed: bool,
    rgb: [u8; 3],
) -> Layer {
    let n = pts.len();
    let segs = if closed { n } else { n.saturating_sub(1) };
    let segments = (0..segs)
        .map(|i| [f3(&pts[i]), f3(&pts[(i + 1) % n])])
        .collect();
    let name = m.name();
    Layer::new(
        &format!("compare.{name}"),
        &format!("Path by {name}"),
        Geometry::Lines {
            segments,
            width_px: 2.0,
        },
        vec![ColourMode::uniform(name, rgb)],
    )
}

/// A box from `a` to `b`, `half` wide each side: 12 flat-shaded triangles.
fn push_box(a: &Point3, b: &Point3, half: f64, pos: &mut Vec<[f32; 3]>, nor: &mut Vec<[f32; 3]>) {
    use crate::planner::geometry::math::Vec3;
    let d = b - a;
    if d.norm() < 1e-9 {
        return;
    }
    let d = d.normalize();
    let (u, v) = crate::planner::geometry::math::plane_basis(&d);
    let (u, v) = (u * half, v * half);
    let c = |p: &Point3, su: f64, sv: f64| p + u * su + v * sv;
    let corners = [
        c(a, -1.0, -1.0),
        c(a, 1.0, -1.0),
        c(a, 1.0, 1.0),
        c(a, -1.0, 1.0),
        c(b, -1.0, -1.0),
        c(b, 1.0, -1.0),
        c(b, 1.0, 1.0),
        c(b, -1.0, 1.0),
    ];
    let faces: [([usize; 4], Vec3); 6] = [
        ([0, 3, 2, 1], -d),
        ([4, 5, 6, 7], d),
        ([0, 1, 5, 4], -v.normalize()),
        ([2, 3, 7, 6], v.normalize()),
        ([1, 2, 6, 5], u.normalize()),
        ([3, 0, 4, 7], -u.normalize()),
    ];
    for (q, n) in faces {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            for k in t {
                pos.push(f3(&corners[k]));
                nor.push([n.x as f32, n.y as f32, n.z as f32]);
            }
        }
    }
}

/// The arm at joints `j` (its base where the job puts it), its links as
/// boxes between the joints, the flange and the tool to its tip; red when
/// the pose is one the plan is refused for.
pub fn arm_layer(
    cell: &crate::planner::model::robot::RobotCell,
    j: &crate::planner::algorithms::kinematics::Joints,
    tool_length_mm: f64,
    refused: bool,
) -> Layer {
    use crate::planner::algorithms::kinematics::{forward, link_points};
    let arm = cell.model.data();
    let p = link_points(&arm, j);
    let tip = forward(&arm, j) * Point3::new(0.0, 0.0, tool_length_mm);
    // Widths in proportion to the arm (the IRB 2600's upper arm 700 mm).
    let s = arm.c2 / 700.0;
    let (mut pos, mut nor) = (Vec::new(), Vec::new());
    let base_top = Point3::new(0.0, 0.0, arm.c1 * 0.45);
    push_box(&p[0], &base_top, 160.0 * s, &mut pos, &mut nor);
    push_box(&base_top, &p[1], 110.0 * s, &mut pos, &mut nor);
    for (k, half) in [(1, 90.0), (2, 70.0), (3, 60.0), (4, 50.0), (5, 35.0)] {
        push_box(&p[k], &p[k + 1], half * s, &mut pos, &mut nor);
    }
    push_box(&p[6], &tip, 18.0, &mut pos, &mut nor);
    let rgb = if refused { FAILED_RGB } else { [215, 215, 220] };
    let mut l = Layer::new(
        "robot.arm",
        &format!("Robot: {}", arm.name),
        Geometry::Mesh {
            positions: pos,
            normals: nor,
        },
        vec![ColourMode::uniform(
            if refused { "refused" } else { "grey" },
            rgb,
        )],
    );
    let base = crate::planner::geometry::math::iso_from_rows(&cell.t_world_from_base)
        .unwrap_or_else(|_| Iso3::identity());
    l.model = mat4(&base);
    l.pickable = false;
    l
}
