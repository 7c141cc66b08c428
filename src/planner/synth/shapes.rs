//! The generated parts, as closed triangle meshes in the part frame (mm, z
//! up, bottom face on z = 0, flat parting plane z = const): the two families
//! the planner was built around (cover, flange) and five shapes that test
//! what it was not built around (issue 22): a featureless extrusion parted at
//! mid-height, a near-symmetric part, a plane beside a parallel face, a
//! narrow notch with concave corners, and a through-hole; and (issue 38)
//! a housing drafted 1°, 3° or 5° and a drafted boss (`super::draft`).
//!
//! Each part is a prism over a star-shaped outline with a height-field top:
//! the outline is sampled along its arc length, rings scaled toward a centre
//! point triangulate the top and bottom faces, and the side wall joins them.
//! A hole replaces the centre by a scaled copy of the outline with a wall of
//! its own; a mirrored part is the prism joined to its mirror image at
//! z = 0 (fillets top and bottom), then lifted onto z = 0. So the mesh is
//! watertight by construction, with outward normals.

pub use super::outline::distance_to_outline;
use super::outline::{densify, treated_polygon, Corner};
use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::Point3;
use crate::planner::geometry::mesh::TriMesh;
use serde::{Deserialize, Serialize};

/// Which generated part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PartKind {
    /// Molded cover, about 150 x 100 x 40 mm: curved top, fillets, a boss, a
    /// slot and one chamfered corner (so its pose is unique).
    Cover,
    /// L-shaped flange: convex and concave corners on the parting contour and
    /// a V locating notch.
    Flange,
    /// Extruded profile, 120 x 60 x 30 mm: flat faces, 3 mm fillets top and
    /// bottom, rounded corners (one 16 mm, three 6 mm: the only cue to its
    /// pose), parted at mid-height.
    Extrusion,
    /// Three-lobed disc, about 100 mm across: three-fold rotational and
    /// mirror symmetry, broken only by a small boss (5 mm radius, 3 mm high)
    /// off every mirror axis.
    Trilobe,
    /// Plate with a 10 mm ledge round a raised block: the parting plane lies
    /// 0.05 mm below the ledge face, which is parallel to it.
    Ledge,
    /// Cross of four 40 mm arms: four concave corners (two sharp, two 3 mm
    /// fillets) and a narrow V notch (6 mm mouth, 12 mm deep) in one arm.
    Cross,
    /// Plate with an off-centre through-hole across the parting plane.
    Holed,
    /// Molded housing, 120 x 80 x 36 mm, one corner chamfered (its pose),
    /// parted at z = 12: the walls drafted 1°, 3° or 5° away from the
    /// parting line both ways, as a two-part mould draws them.
    Housing1,
    Housing3,
    Housing5,
    /// Round boss, 60 mm across and 30 mm high with a key flat, parted at
    /// z = 10, its wall drafted 3°.
    Boss,
    /// The ledge's plate and ledge, the parting plane 0.05 mm *above* the
    /// ledge face: the mould splits at the raised block's foot, and the
    /// flash lies on the ledge face, inside the ledge's outer edge.
    #[serde(rename = "ledge_above")]
    #[value(name = "ledge_above")]
    // Last: the generator's random stream is keyed by the kind's index.
    LedgeAbove,
}

impl PartKind {
    pub fn name(self) -> &'static str {
        match self {
            PartKind::Cover => "cover",
            PartKind::Flange => "flange",
            PartKind::Extrusion => "extrusion",
            PartKind::Trilobe => "trilobe",
            PartKind::Ledge => "ledge",
            PartKind::LedgeAbove => "ledge_above",
            PartKind::Cross => "cross",
            PartKind::Holed => "holed",
            PartKind::Housing1 => "housing1",
            PartKind::Housing3 => "housing3",
            PartKind::Housing5 => "housing5",
            PartKind::Boss => "boss",
        }
    }
}

/// A part family's geometry description.
pub struct PartShape {
    /// Closed CCW outline (first point not repeated), star-shaped from `center`.
    pub outline: Vec<[f64; 2]>,
    pub center: [f64; 2],
    /// Height of the top surface at (x, y), given the distance to the outline.
    pub top: Box<dyn Fn(f64, f64, f64) -> f64 + Send + Sync>,
    /// Height of the flat parting plane (z), mm.
    pub parting_z: f64,
    /// Joined to its mirror image at z = 0 and lifted by the top's height:
    /// the part is twice as tall, symmetric about its mid-height.
    pub mirrored: bool,
    /// A through-hole: the outline scaled by this factor (0..1) about the
    /// centre.
    pub hole: Option<f64>,
    /// The wall's draft away from the parting plane, degrees (0: upright).
    pub draft_deg: f64,
}

impl PartShape {
    /// A plain prism (no mirror, no hole).
    pub fn prism(
        outline: Vec<[f64; 2]>,
        center: [f64; 2],
        top: Box<dyn Fn(f64, f64, f64) -> f64 + Send + Sync>,
        parting_z: f64,
    ) -> Self {
        PartShape {
            outline,
            center,
            top,
            parting_z,
            mirrored: false,
            hole: None,
            draft_deg: 0.0,
        }
    }
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Drop of a quarter-round fillet of radius r at distance d from the edge.
fn fillet_drop(r: f64, d: f64) -> f64 {
    if d >= r {
        0.0
    } else {
        let u = r - d;
        r - (r * r - u * u).max(0.0).sqrt()
    }
}

pub fn shape(kind: PartKind) -> PartShape {
    match kind {
        PartKind::Cover => cover(),
        PartKind::Flange => flange(),
        PartKind::Extrusion => extrusion(),
        PartKind::Trilobe => trilobe(),
        PartKind::Ledge => ledge(),
        PartKind::LedgeAbove => PartShape {
            parting_z: 10.05,
            ..ledge()
        },
        PartKind::Cross => cross(),
        PartKind::Holed => holed(),
        PartKind::Housing1 => housing(1.0),
        PartKind::Housing3 => housing(3.0),
        PartKind::Housing5 => housing(5.0),
        PartKind::Boss => boss(),
    }
}

/// The drafted housing.
fn housing(draft_deg: f64) -> PartShape {
    let corners = [
        ([-60.0, -40.0], Corner::Fillet(10.0)),
        ([60.0, -40.0], Corner::Fillet(10.0)),
        ([60.0, 40.0], Corner::Chamfer(14.0)),
        ([-60.0, 40.0], Corner::Fillet(10.0)),
    ];
    PartShape {
        outline: treated_polygon(&corners),
        center: [0.0, 0.0],
        parting_z: 12.0,
        mirrored: false,
        hole: None,
        draft_deg,
        top: Box::new(|_, _, d| 36.0 - fillet_drop(4.0, d)),
    }
}

/// The drafted boss: a circle of radius 30 with a flat 27 mm from the
/// centre.
fn boss() -> PartShape {
    let outline = (0..360)
        .map(|k| {
            let t = (k as f64).to_radians();
            let (x, y) = (30.0 * t.cos(), 30.0 * t.sin());
            [x.min(27.0), if x > 27.0 { 27.0 * t.tan() } else { y }]
        })
        .collect();
    PartShape {
        outline,
        center: [0.0, 0.0],
        parting_z: 10.0,
        mirrored: false,
        hole: None,
        draft_deg: 3.0,
        top: Box::new(|_, _, d| 30.0 - fillet_drop(3.0, d)),
    }
}

/// The cover.
fn cover() -> PartShape {
    let corners = [
        ([-75.0, -50.0], Corner::Fillet(12.0)),
        ([75.0, -50.0], Corner::Chamfer(16.0)),
        ([75.0, 50.0], Corner::Fillet(12.0)),
        ([-75.0, 50.0], Corner::Fillet(12.0)),
    ];
    let outline = treated_polygon(&corners);
    PartShape {
        outline,
        center: [0.0, 0.0],
        parting_z: 12.0,
        mirrored: false,
        hole: None,
        draft_deg: 0.0,
        top: Box::new(|x, y, d| {
            // Curved top (dome), a 5 mm edge fillet, a boss and a slot.
            let dome = 40.0 - 6.0 * ((x / 75.0).powi(2) + (y / 50.0).powi(2));
            let boss_r = ((x - 38.0).powi(2) + (y - 18.0).powi(2)).sqrt();
            let boss = 4.0 * (1.0 - smoothstep(8.0, 9.5, boss_r));
            // Capsule slot from (-50,-18) to (-22,-18), half-width 4.
            let sx = x.clamp(-50.0, -22.0);
            let slot_d = ((x - sx).powi(2) + (y + 18.0).powi(2)).sqrt();
            let slot = 4.0 * (1.0 - smoothstep(3.0, 4.5, slot_d));
            dome - fillet_drop(5.0, d) + boss - slot
        }),
    }
}

/// The flange.
fn flange() -> PartShape {
    let corners = [
        ([0.0, 0.0], Corner::Fillet(6.0)),
        ([130.0, 0.0], Corner::Fillet(6.0)),
        ([130.0, 14.0], Corner::Sharp),
        ([120.0, 20.0], Corner::Sharp),
        ([130.0, 26.0], Corner::Sharp),
        ([130.0, 40.0], Corner::Fillet(6.0)),
        ([40.0, 40.0], Corner::Fillet(5.0)),
        ([40.0, 90.0], Corner::Fillet(6.0)),
        ([0.0, 90.0], Corner::Fillet(6.0)),
    ];
    let outline = treated_polygon(&corners);
    PartShape {
        outline,
        center: [20.0, 20.0],
        parting_z: 8.0,
        mirrored: false,
        hole: None,
        draft_deg: 0.0,
        top: Box::new(|x, y, d| {
            let boss_r = ((x - 95.0).powi(2) + (y - 20.0).powi(2)).sqrt();
            let boss = 8.0 * (1.0 - smoothstep(6.0, 7.5, boss_r));
            16.0 - fillet_drop(2.0, d) + boss
        }),
    }
}

/// The extrusion.
fn extrusion() -> PartShape {
    let corners = [
        ([-60.0, -30.0], Corner::Fillet(6.0)),
        ([60.0, -30.0], Corner::Fillet(6.0)),
        ([60.0, 30.0], Corner::Fillet(16.0)),
        ([-60.0, 30.0], Corner::Fillet(6.0)),
    ];
    PartShape {
        outline: treated_polygon(&corners),
        center: [0.0, 0.0],
        parting_z: 15.0,
        mirrored: true,
        hole: None,
        draft_deg: 0.0,
        top: Box::new(|_, _, d| 15.0 - fillet_drop(3.0, d)),
    }
}

/// The trilobe.
fn trilobe() -> PartShape {
    let outline = (0..360)
        .map(|k| {
            let t = (k as f64).to_radians();
            let lobe = 0.5 + 0.5 * (3.0 * t).cos();
            let r = 38.0 + 12.0 * lobe * lobe;
            [r * t.cos(), r * t.sin()]
        })
        .collect();
    // The boss at 20 degrees: on no mirror axis (multiples of 60).
    let (bx, by) = (
        25.0 * 20f64.to_radians().cos(),
        25.0 * 20f64.to_radians().sin(),
    );
    PartShape {
        outline,
        center: [0.0, 0.0],
        parting_z: 5.0,
        mirrored: false,
        hole: None,
        draft_deg: 0.0,
        top: Box::new(move |x, y, d| {
            let boss_r = ((x - bx).powi(2) + (y - by).powi(2)).sqrt();
            14.0 - fillet_drop(2.0, d) + 3.0 * (1.0 - smoothstep(4.5, 5.5, boss_r))
        }),
    }
}

/// The ledge.
fn ledge() -> PartShape {
    let corners = [
        ([-55.0, -40.0], Corner::Fillet(5.0)),
        ([55.0, -40.0], Corner::Fillet(5.0)),
        ([55.0, 40.0], Corner::Fillet(5.0)),
        ([-55.0, 40.0], Corner::Chamfer(10.0)),
    ];
    PartShape {
        outline: treated_polygon(&corners),
        center: [0.0, 0.0],
        parting_z: 9.95,
        mirrored: false,
        hole: None,
        draft_deg: 0.0,
        // The ledge face is exactly z = 10 within 12 mm of the edge.
        top: Box::new(|_, _, d| 10.0 + 14.0 * smoothstep(12.0, 14.0, d)),
    }
}

/// The cross.
fn cross() -> PartShape {
    let corners = [
        ([20.0, -20.0], Corner::Sharp),
        ([60.0, -20.0], Corner::Fillet(4.0)),
        ([60.0, -3.0], Corner::Sharp),
        ([48.0, 0.0], Corner::Sharp),
        ([60.0, 3.0], Corner::Sharp),
        ([60.0, 20.0], Corner::Fillet(4.0)),
        ([20.0, 20.0], Corner::Fillet(3.0)),
        ([20.0, 60.0], Corner::Fillet(4.0)),
        ([-20.0, 60.0], Corner::Fillet(4.0)),
        ([-20.0, 20.0], Corner::Sharp),
        ([-60.0, 20.0], Corner::Fillet(4.0)),
        ([-60.0, -20.0], Corner::Fillet(4.0)),
        ([-20.0, -20.0], Corner::Fillet(3.0)),
        ([-20.0, -60.0], Corner::Fillet(4.0)),
        ([20.0, -60.0], Corner::Fillet(4.0)),
    ];
    PartShape {
        outline: treated_polygon(&corners),
        center: [0.0, 0.0],
        parting_z: 6.0,
        mirrored: false,
        hole: None,
        draft_deg: 0.0,
        top: Box::new(|_, _, d| 18.0 - fillet_drop(2.0, d)),
    }
}

/// The holed.
fn holed() -> PartShape {
    let corners = [
        ([-50.0, -35.0], Corner::Fillet(8.0)),
        ([50.0, -35.0], Corner::Fillet(8.0)),
        ([50.0, 35.0], Corner::Fillet(8.0)),
        ([-50.0, 35.0], Corner::Fillet(8.0)),
    ];
    PartShape {
        outline: treated_polygon(&corners),
        // Off the outline's centre: the hole breaks the symmetry.
        center: [15.0, 8.0],
        parting_z: 4.0,
        mirrored: false,
        hole: Some(0.3),
        draft_deg: 0.0,
        top: Box::new(|_, _, d| 12.0 - fillet_drop(1.5, d)),
    }
}

/// Star-shaped check: angles about the centre `c` strictly increase along
/// the outline, once round.
fn check_star(outline: &[[f64; 2]], c: [f64; 2]) -> Result<()> {
    let mut prev = f64::NEG_INFINITY;
    let mut turn = 0.0;
    for (j, p) in outline.iter().enumerate() {
        let a = (p[1] - c[1]).atan2(p[0] - c[0]);
        if j > 0 {
            let mut da = a - prev;
            while da <= -std::f64::consts::PI {
                da += std::f64::consts::TAU;
            }
            while da > std::f64::consts::PI {
                da -= std::f64::consts::TAU;
            }
            if da <= 0.0 {
                return Err(Error::invalid(format!(
                    "outline is not star-shaped from its centre at sample {j}"
                )));
            }
            turn += da;
        }
        prev = a;
    }
    if turn > std::f64::consts::TAU {
        return Err(Error::invalid("outline winds more than once"));
    }
    Ok(())
}

/// The hole's scale of the outline (0 without a hole), in (0, 0.9).
fn hole_scale(hole: Option<f64>) -> Result<f64> {
    match hole {
        Some(h) if h > 0.0 && h < 0.9 => Ok(h),
        Some(h) => Err(Error::invalid(format!(
            "hole scale {h} must be in (0, 0.9)"
        ))),
        None => Ok(0.0),
    }
}

/// Joins ring `a` to ring `b` (`m` vertices each), quads split in two.
fn band(tris: &mut Vec<[u32; 3]>, m: usize, a: u32, b: u32, flip: bool) {
    for j in 0..m {
        let (j0, j1) = (j as u32, ((j + 1) % m) as u32);
        if flip {
            tris.push([a + j0, a + j1, b + j1]);
            tris.push([a + j0, b + j1, b + j0]);
        } else {
            tris.push([a + j0, b + j0, b + j1]);
            tris.push([a + j0, b + j1, a + j1]);
        }
    }
}

/// A wall from z = 0 up to the ring `top_ring` (shared, `m` vertices),
/// outward or (for the hole) inward, in levels about `edge_mm` apart;
/// returns the base of its level 0.
fn wall(
    v: &mut Vec<Point3>,
    tris: &mut Vec<[u32; 3]>,
    m: usize,
    edge_mm: f64,
    top_ring: u32,
    inward: bool,
) -> u32 {
    let zmax = (0..m)
        .map(|j| v[(top_ring + j as u32) as usize].z)
        .fold(0.0, f64::max);
    let levels = (zmax / edge_mm).ceil().max(2.0) as usize;
    let base = v.len() as u32;
    for l in 0..levels {
        let f = l as f64 / levels as f64;
        for j in 0..m {
            let q = v[(top_ring + j as u32) as usize];
            v.push(Point3::new(q.x, q.y, f * q.z));
        }
    }
    let level = |l: usize| {
        if l == levels {
            top_ring
        } else {
            base + (l * m) as u32
        }
    };
    for l in 0..levels {
        band(tris, m, level(l), level(l + 1), !inward);
    }
    base
}

/// The mesh `v`, `tris` and its mirror image below z = 0, its faces turned;
/// the two walls' level 0 coincide and are welded; lifted onto z = 0.
fn mirrored(v: Vec<Point3>, tris: Vec<[u32; 3]>) -> TriMesh {
    let lower = TriMesh::new(
        v.iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect(),
        tris.iter().map(|t| [t[0], t[2], t[1]]).collect(),
    );
    let mut mesh = TriMesh::new(v, tris);
    let lift = mesh.aabb().map_or(0.0, |b| b.max.z);
    mesh.append(&lower);
    mesh.weld();
    mesh.transform(&crate::planner::geometry::math::Iso3::translation(
        0.0, 0.0, lift,
    ));
    mesh
}

/// Builds the closed mesh of a shape with edges of about `edge_mm`.
pub fn build_mesh(s: &PartShape, edge_mm: f64) -> Result<TriMesh> {
    let outline = densify(&s.outline, edge_mm);
    let m = outline.len();
    let c = s.center;
    check_star(&outline, c)?;
    let rmax = outline
        .iter()
        .map(|p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    let t_hole = hole_scale(s.hole)?;
    let rings = (((1.0 - t_hole) * rmax / edge_mm) * 1.2).ceil().max(4.0) as usize;
    // Ring parameter: denser toward the outline, where the fillet is.
    let ring_t = |k: usize| {
        let u = k as f64 / rings as f64;
        t_hole + (1.0 - t_hole) * (0.5 * u + 0.5 * (u * std::f64::consts::FRAC_PI_2).sin())
    };
    let ring_xy = |k: usize, p: &[f64; 2]| {
        let t = ring_t(k);
        (c[0] + t * (p[0] - c[0]), c[1] + t * (p[1] - c[1]))
    };
    let mut v: Vec<Point3> = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let top_at = |x: f64, y: f64| (s.top)(x, y, distance_to_outline(&s.outline, x, y));
    let nxt = |j: usize| (j + 1) % m;
    let band = |tris: &mut Vec<[u32; 3]>, a: u32, b: u32, flip: bool| band(tris, m, a, b, flip);
    // Top: a centre vertex (or the hole's rim, ring 0), then rings 1..=rings.
    let top_c = v.len() as u32;
    if s.hole.is_some() {
        for p in &outline {
            let (x, y) = ring_xy(0, p);
            v.push(Point3::new(x, y, top_at(x, y)));
        }
    } else {
        v.push(Point3::new(c[0], c[1], top_at(c[0], c[1])));
    }
    let ring_base = |k: usize| {
        if s.hole.is_some() {
            top_c + (k * m) as u32
        } else {
            top_c + 1 + ((k - 1) * m) as u32
        }
    };
    for k in 1..=rings {
        for p in &outline {
            let (x, y) = ring_xy(k, p);
            let z = if k == rings {
                (s.top)(x, y, 0.0)
            } else {
                top_at(x, y)
            };
            v.push(Point3::new(x, y, z));
        }
    }
    if s.hole.is_none() {
        for j in 0..m {
            tris.push([top_c, ring_base(1) + j as u32, ring_base(1) + nxt(j) as u32]);
        }
    }
    for k in (if s.hole.is_some() { 0 } else { 1 })..rings {
        band(&mut tris, ring_base(k), ring_base(k + 1), false);
    }
    let outer0 = wall(&mut v, &mut tris, m, edge_mm, ring_base(rings), false);
    let inner0 = s
        .hole
        .map(|_| wall(&mut v, &mut tris, m, edge_mm, ring_base(0), true));
    super::draft::apply_draft(&mut v, &s.outline, s.center, s.parting_z, s.draft_deg);
    let mesh = if s.mirrored {
        mirrored(v, tris)
    } else {
        // Bottom: a fan from a centre vertex to the wall's level 0, or
        // (with a hole) rings between the hole's wall and the outer wall.
        match inner0 {
            None => {
                let bot_c = v.len() as u32;
                v.push(Point3::new(c[0], c[1], 0.0));
                for j in 0..m {
                    tris.push([bot_c, outer0 + nxt(j) as u32, outer0 + j as u32]);
                }
            }
            Some(inner0) => {
                let mut prev = inner0;
                for k in 1..rings {
                    let base = v.len() as u32;
                    for p in &outline {
                        let (x, y) = ring_xy(k, p);
                        v.push(Point3::new(x, y, 0.0));
                    }
                    band(&mut tris, prev, base, true);
                    prev = base;
                }
                band(&mut tris, prev, outer0, true);
            }
        }
        TriMesh::new(v, tris)
    };
    mesh.validate()?;
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::geometry::math::{Plane, Vec3};
    use std::collections::HashMap;

    #[test]
    fn parts_are_closed_outward_and_sized() {
        for (kind, ext, loops) in [
            (PartKind::Cover, [150.0, 100.0, 40.0], 1),
            (PartKind::Flange, [130.0, 90.0, 24.0], 1),
            (PartKind::Extrusion, [120.0, 60.0, 30.0], 1),
            (PartKind::Trilobe, [88.0, 91.05, 17.0], 1),
            (PartKind::Ledge, [110.0, 80.0, 24.0], 1),
            (PartKind::LedgeAbove, [110.0, 80.0, 24.0], 1),
            (PartKind::Cross, [120.0, 120.0, 18.0], 1),
            (PartKind::Holed, [100.0, 70.0, 12.0], 2),
            (PartKind::Housing1, [120.0, 80.0, 36.0], 1),
            (PartKind::Housing5, [120.0, 80.0, 36.0], 1),
            (PartKind::Boss, [57.0, 60.0, 30.0], 1),
        ] {
            let s = shape(kind);
            let m = build_mesh(&s, 2.0).unwrap();
            // Watertight: every edge used exactly twice, in opposite directions.
            let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
            for t in &m.triangles {
                for k in 0..3 {
                    *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
                }
            }
            for (&(a, b), &n) in &edges {
                assert_eq!(n, 1, "{kind:?}: directed edge used {n} times");
                assert!(edges.contains_key(&(b, a)), "{kind:?}: open edge");
            }
            assert!(m.volume() > 0.0, "outward normals");
            let e = m.aabb().unwrap().extent();
            assert!(
                (e.x - ext[0]).abs() < 0.5 && (e.y - ext[1]).abs() < 0.5,
                "{kind:?} extent {e:?}"
            );
            assert!((e.z - ext[2]).abs() < 0.1 * ext[2], "{kind:?} extent {e:?}");
            // The parting plane cuts the wall in one loop.
            let pl =
                Plane::from_point_normal(&Point3::new(0.0, 0.0, s.parting_z), &Vec3::z()).unwrap();
            assert_eq!(m.section(&pl).len(), loops, "{kind:?}");
        }
    }
}
