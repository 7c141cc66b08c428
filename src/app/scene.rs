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
/// The picks as markers: yellow, or red where `off[k]` (a pick farther
/// from the fitted plane than the picks' tolerance).
pub fn picks_layer(picks: &[Point3], off: &[bool]) -> Layer {
    const PICK: [u8; 3] = [250, 215, 40];
    const OFF: [u8; 3] = [230, 60, 60];
    let mode = if off.iter().any(|&o| o) {
        let c = (0..picks.len())
            .map(|k| if off.get(k) == Some(&true) { OFF } else { PICK })
            .collect();
        ColourMode {
            name: "on / off the plane".into(),
            colours: Colours::PerElement(c),
            legend: Legend::Categories(vec![
                (PICK, "on the plane".into()),
                (OFF, "off the plane (over the picks' tolerance)".into()),
            ]),
            readout: None,
        }
    } else {
        ColourMode::uniform("yellow", PICK)
    };
    let mut l = Layer::new(
        "picks",
        "Burr-plane picks",
        Geometry::Points {
            positions: picks.iter().map(f3).collect(),
        },
        vec![mode],
    );
    l.point_scale = 3.0;
    l
}

/// The section the burr plane cuts through the located CAD (part-frame
/// polylines placed by `t`), drawn before the path stage runs.
pub fn section_preview_layer(
    lines: &[crate::planner::geometry::mesh::Polyline],
    t: &Iso3,
) -> Layer {
    let mut segments = Vec::new();
    for pl in lines {
        let pts: Vec<[f32; 3]> = pl.points.iter().map(|p| f3(&(t * p))).collect();
        segments.extend(pts.windows(2).map(|w| [w[0], w[1]]));
        if pl.closed && pts.len() > 2 {
            segments.push([pts[pts.len() - 1], pts[0]]);
        }
    }
    Layer::new(
        "burr.section",
        "Plane-CAD section (preview)",
        Geometry::Lines {
            segments,
            width_px: 2.0,
        },
        vec![ColourMode::uniform("cyan", [60, 220, 230])],
    )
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
