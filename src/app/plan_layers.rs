//! The plan's layers: the contact contour and the tool centre point path
//! coloured by feed and burr height, the tool axes, the burr grid, what the
//! checks name (targets, the rival pose, the bridged contour), the place
//! chosen in a plot, the methods compared, and the arm.

use super::scene::{f3, mat4, mesh_geometry};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::render::colormap::Colormap;
use crate::render::layers::{ColourMode, Geometry, Layer};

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
    let mut out = vec![
        contact,
        tcp,
        tool_axes_layer(path),
        burr_grid_layer(h, model),
    ];
    out.extend(passes_layer(path));
    out.extend(check_layers(plan));
    out
}

/// A reach map over the floor (robot world frame): each cell where some
/// configuration takes a pose of the program, coloured by the worst margin
/// where one configuration takes all of it (-1°: none does), or by the
/// share of the poses reachable.
pub fn reach_map_layer(m: &crate::planner::algorithms::placement::ReachMap) -> Option<Layer> {
    let cells: Vec<_> = m.cells.iter().filter(|c| c.reachable > 0.0).collect();
    if cells.is_empty() {
        return None;
    }
    let ij: Vec<(i32, i32)> = cells.iter().map(|c| (c.i, c.j)).collect();
    let half = 0.5 * m.cell_mm;
    let o = glam::Vec3::new(
        (m.origin_mm[0] - half) as f32,
        (m.origin_mm[1] - half) as f32,
        m.z_mm as f32,
    );
    let geom =
        crate::render::layers::grid_cells(o, glam::Vec3::X, glam::Vec3::Y, m.cell_mm as f32, &ij);
    let per = |f: &dyn Fn(&crate::planner::algorithms::placement::ReachCell) -> f32| -> Vec<f32> {
        cells
            .iter()
            .flat_map(|c| std::iter::repeat_n(f(c), 6))
            .collect()
    };
    let margin = per(&|c| c.margin_deg.map_or(-1.0, |d| d.clamp(0.0, 30.0) as f32));
    let share = per(&|c| (100.0 * c.reachable) as f32);
    let one = cells.iter().filter(|c| c.margin_deg.is_some()).count();
    let mut l = Layer::new(
        "robot.reach_map",
        &format!(
            "Reach map ({one} of {} floor cells of {:.0} mm take the program in one configuration)",
            cells.len(),
            m.cell_mm
        ),
        geom,
        vec![
            ColourMode::scalar(
                "worst margin",
                margin,
                "°",
                Colormap::Turbo,
                Some([-1.0, 15.0]),
            ),
            ColourMode::scalar(
                "poses reachable",
                share,
                "%",
                Colormap::Viridis,
                Some([0.0, 100.0]),
            ),
        ],
    );
    l.opacity = 0.6;
    Some(l)
}

/// The smaller tools' passes' TCP paths (none without passes).
fn passes_layer(path: &crate::planner::stages::path::PathOutput) -> Option<Layer> {
    let segments: Vec<[[f32; 3]; 2]> = (path.passes.iter())
        .flat_map(|p| p.tcp.windows(2).map(|w| [f3(&w[0]), f3(&w[1])]))
        .collect();
    if segments.is_empty() {
        return None;
    }
    let names: Vec<String> = (path.passes.iter())
        .map(|p| format!("{} r {:.2} mm", p.tool.name, p.tool.radius_mm))
        .collect();
    let mut l = Layer::new(
        "path.passes",
        &format!("Smaller tools' passes ({})", names.join(", ")),
        Geometry::Lines {
            segments,
            width_px: 3.0,
        },
        vec![ColourMode::uniform("magenta", [230, 50, 200])],
    );
    l.model = mat4(&path.t_robot_from_part);
    Some(l)
}

/// Tool axes every ~10 mm: 15 mm from the tip toward the spindle (hidden).
fn tool_axes_layer(path: &crate::planner::stages::path::PathOutput) -> Layer {
    let n = path.contact.len();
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
    axes_l.model = mat4(&path.t_robot_from_part);
    axes_l.visible = false;
    axes_l
}

/// The burr grid's burr cells, coloured by dilation layer (hidden).
fn burr_grid_layer(h: &crate::planner::stages::heights::HeightOutput, model: glam::Mat4) -> Layer {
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
    grid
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
    [
        checked_targets_layer(plan),
        rival_pose_layer(plan),
        bridged_layer(&plan.path),
        suggested_views_layer(plan),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The targets the checks name, each once, failed before marginal (the
/// gate's per-target findings refuse the plan as a failed check does).
fn checked_targets_layer(plan: &crate::planner::pipeline::Plan) -> Option<Layer> {
    use crate::planner::stages::export::checks::Verdict;
    let path = &*plan.path;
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
    if positions.is_empty() {
        return None;
    }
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
    l.model = mat4(&path.t_robot_from_part);
    l.point_scale = 4.0;
    Some(l)
}

/// The pose the part could be confused with, where the check doubts the
/// located one: the CAD there, beside the located CAD.
fn rival_pose_layer(plan: &crate::planner::pipeline::Plan) -> Option<Layer> {
    use crate::planner::stages::export::checks::Verdict;
    let doubted = plan
        .export
        .gate
        .checks
        .iter()
        .any(|c| c.id == "localisation.pose_margin" && c.verdict != Verdict::Pass);
    let e = plan.rigid.pose_evidence.as_ref().filter(|_| doubted)?;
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
    Some(l)
}

/// The stretches of the contour the tool bridges.
fn bridged_layer(path: &crate::planner::stages::path::PathOutput) -> Option<Layer> {
    let c = &path.contour;
    let s = &path.contour_s_mm;
    let mut segments = Vec::new();
    for span in &path.unreachable {
        let inside = |k: usize| span.contains(s[k]);
        let n = c.len().min(s.len());
        let last = if path.closed { n } else { n.saturating_sub(1) };
        for k in 0..last {
            let k1 = (k + 1) % n;
            if inside(k) && inside(k1) {
                segments.push([f3(&c[k]), f3(&c[k1])]);
            }
        }
    }
    if segments.is_empty() {
        return None;
    }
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
    l.model = mat4(&path.t_robot_from_part);
    Some(l)
}

/// The views the remedies suggest, each as a frustum from the scanner's eye
/// to a square round where it looks (a 40° field), robot frame.
fn suggested_views_layer(plan: &crate::planner::pipeline::Plan) -> Option<Layer> {
    use crate::planner::model::remedy::Action;
    let mut segments = Vec::new();
    for r in plan.export.gate.remedies() {
        let Action::AddView {
            eye_mm, look_at_mm, ..
        } = &r.action
        else {
            continue;
        };
        let (e, c) = (Vec3::from(*eye_mm), Vec3::from(*look_at_mm));
        let d = c - e;
        let half = d.norm() * (20f64).to_radians().tan();
        let Some(f) = d.try_normalize(1e-9) else {
            continue;
        };
        let u = if f.z.abs() < 0.9 {
            Vec3::z()
        } else {
            Vec3::x()
        };
        let (s, u) = (f.cross(&u).normalize(), f.cross(&f.cross(&u)).normalize());
        let corners: Vec<Point3> = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|(a, b)| Point3::from(c + (s * *a + u * *b) * half))
            .collect();
        for k in 0..4 {
            segments.push([f3(&Point3::from(e)), f3(&corners[k])]);
            segments.push([f3(&corners[k]), f3(&corners[(k + 1) % 4])]);
        }
    }
    if segments.is_empty() {
        return None;
    }
    let n = segments.len() / 8;
    Some(Layer::new(
        "checks.views",
        &format!("Suggested view(s) to scan ({n})"),
        Geometry::Lines {
            segments,
            width_px: 2.0,
        },
        vec![ColourMode::uniform("cyan", [60, 200, 230])],
    ))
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
    flange_from_tcp: &crate::planner::geometry::math::Iso3,
    refused: bool,
) -> Layer {
    use crate::planner::algorithms::kinematics::{forward, link_points};
    let arm = cell.model.data();
    let p = link_points(&arm, j);
    let tip = forward(&arm, j) * flange_from_tcp * Point3::origin();
    // The links as the collision check sees them (their radii).
    let r = arm.link_radii_mm();
    let (mut pos, mut nor) = (Vec::new(), Vec::new());
    let base_top = Point3::new(0.0, 0.0, arm.c1 * 0.5);
    push_box(&p[0], &base_top, r[0], &mut pos, &mut nor);
    push_box(&base_top, &p[1], r[1], &mut pos, &mut nor);
    for k in 1..6 {
        push_box(&p[k], &p[k + 1], r[k + 1], &mut pos, &mut nor);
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
    // Out of the way in the part's views: hidden until asked for ("Fit
    // cell" or its checkbox), translucent when shown.
    l.visible = false;
    l.opacity = 0.5;
    l
}
