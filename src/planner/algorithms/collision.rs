//! The arm against its cell: the links (base, column, shoulder, upper arm,
//! elbow, forearm, wrist) as capsules between the joint points of
//! [`link_points`], the spindle and tool holder as a capsule from the
//! flange along the tool's axis to the file's free length short of the TCP,
//! each checked against the part's CAD, the table (a plane) and the
//! fixture's solids, closer than a clearance counting as meeting. The base
//! and the column stand on the floor: the table does not count for them.

use crate::planner::algorithms::kinematics::{forward, link_points, Joints};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::model::robot::{ArmData, CellSetup};
use parry3d_f64::shape::{Capsule, Cuboid, TriMesh};
use serde::Serialize;

/// The links' names, in [`link_points`]'s order, then the spindle.
pub const LINKS: [&str; 8] = [
    "base",
    "column",
    "shoulder",
    "upper arm",
    "elbow",
    "forearm",
    "wrist",
    "spindle",
];

/// The solids whose place the tool's pose alone sets (the wrist, the
/// spindle), wherever the arm's base stands.
pub const FOLLOWS_TOOL: [usize; 2] = [6, 7];

/// One solid of the arm: a capsule, robot world frame.
#[derive(Debug, Clone)]
pub struct Solid {
    pub link: usize,
    pub a: Point3,
    pub b: Point3,
    pub radius_mm: f64,
}

/// The arm's solids at joints `j` with its base at `world_from_base` and
/// the tool at `flange_from_tcp`.
pub fn arm_solids(
    arm: &ArmData,
    world_from_base: &Iso3,
    j: &Joints,
    flange_from_tcp: &Iso3,
    setup: &CellSetup,
) -> Vec<Solid> {
    let p = link_points(arm, j).map(|q| world_from_base * q);
    let radii = arm.link_radii_mm();
    let half_column = Point3::from((p[0].coords + p[1].coords) * 0.5);
    let ends = [
        (p[0], half_column),
        (half_column, p[1]),
        (p[1], p[2]),
        (p[2], p[3]),
        (p[3], p[4]),
        (p[4], p[5]),
        (p[5], p[6]),
    ];
    let mut out: Vec<Solid> = ends
        .iter()
        .enumerate()
        .map(|(k, (a, b))| Solid {
            link: k,
            a: *a,
            b: *b,
            radius_mm: radii[k],
        })
        .collect();
    // The spindle: its cap ends the file's free length short of the TCP.
    let tcp = world_from_base * forward(arm, j) * flange_from_tcp;
    let axis = tcp.rotation * Vec3::z();
    let tip = Point3::from(tcp.translation.vector);
    let length = (tcp.translation.vector - p[6].coords).norm();
    let end = tip - axis * (setup.stickout_mm(length) + setup.spindle_radius_mm);
    let flange = p[6];
    if (end - flange).dot(&axis) > 0.0 {
        out.push(Solid {
            link: 7,
            a: flange,
            b: end,
            radius_mm: setup.spindle_radius_mm,
        });
    }
    out
}

/// A solid meeting something.
#[derive(Debug, Clone, Serialize)]
pub struct Meeting {
    /// Whether the solid follows the tool ([`FOLLOWS_TOOL`]): no placement
    /// of the base moves it.
    pub follows_tool: bool,
    /// The link ([`LINKS`]) and what it meets ("the part", "the table",
    /// "fixture `post`").
    pub link: String,
    pub obstacle: String,
    /// Its distance from it, mm (negative: into it).
    pub gap_mm: f64,
}

impl Meeting {
    pub fn describe(&self, clearance_mm: f64) -> String {
        if self.gap_mm < 0.0 {
            format!(
                "the {} goes {:.1} mm into {}",
                self.link, -self.gap_mm, self.obstacle
            )
        } else {
            format!(
                "the {} comes within {:.1} mm of {} (clearance {clearance_mm} mm)",
                self.link, self.gap_mm, self.obstacle
            )
        }
    }
}

/// What the arm must keep clear of.
pub struct Obstacles {
    /// Meshes: the part's CAD where the part lies, a fixture mesh; each
    /// with its name, its pose in the world and its own bounds.
    pub meshes: Vec<MeshObstacle>,
    /// The table's top, world z, mm.
    pub table_z_mm: Option<f64>,
    /// Fixture boxes: name, centre pose, half extents.
    pub fixture: Vec<(String, Iso3, Cuboid)>,
    pub clearance_mm: f64,
}

/// A mesh the arm keeps clear of.
pub struct MeshObstacle {
    /// "the part", "fixture mesh `name`".
    pub name: String,
    pub mesh: TriMesh,
    pub world_from_mesh: Iso3,
    /// Its bounds, in its own frame.
    pub bounds: (Vec3, Vec3),
}

impl MeshObstacle {
    pub fn new(name: &str, mesh: TriMesh, world_from_mesh: Iso3) -> MeshObstacle {
        let bounds = mesh.vertices().iter().fold(
            (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), v| (lo.inf(&v.coords), hi.sup(&v.coords)),
        );
        MeshObstacle {
            name: name.into(),
            mesh,
            world_from_mesh,
            bounds,
        }
    }

    /// The distance of capsule `a`-`b` (radius `r`, world frame) from the
    /// mesh where it comes within `clearance` of it (else none).
    fn gap(&self, a: &Point3, b: &Point3, r: f64, clearance: f64) -> Option<f64> {
        // Far from the mesh's box: clear. Else the capsule grown by the
        // clearance tested first (cheaper than the distance).
        let inv = self.world_from_mesh.inverse();
        let (a, b) = (inv * a, inv * b);
        let reach = r + clearance;
        let lo = a.coords.inf(&b.coords).add_scalar(-reach);
        let hi = a.coords.sup(&b.coords).add_scalar(reach);
        if (0..3).any(|k| lo[k] > self.bounds.1[k] || hi[k] < self.bounds.0[k]) {
            return None;
        }
        let id = Iso3::identity();
        let grown = Capsule::new(a, b, reach);
        if !parry3d_f64::query::intersection_test(&id, &grown, &id, &self.mesh).unwrap_or(true) {
            return None;
        }
        parry3d_f64::query::distance(&id, &Capsule::new(a, b, r), &id, &self.mesh).ok()
    }
}

impl Obstacles {
    /// From the job's cell and its meshes (the located part's CAD, a
    /// fixture mesh: [`MeshObstacle`]).
    pub fn new(setup: &CellSetup, meshes: Vec<MeshObstacle>) -> Obstacles {
        let table_z_mm = setup.table_z_mm.filter(|z| z.is_finite());
        let fixture = setup
            .fixture
            .iter()
            .map(|f| {
                let c = Vec3::from(f.min_mm).lerp(&Vec3::from(f.max_mm), 0.5);
                let h = (Vec3::from(f.max_mm) - Vec3::from(f.min_mm)) * 0.5;
                (
                    f.name.clone(),
                    Iso3::translation(c.x, c.y, c.z),
                    Cuboid::new(h),
                )
            })
            .collect();
        Obstacles {
            meshes,
            table_z_mm,
            fixture,
            clearance_mm: setup.clearance_mm,
        }
    }

    /// The closest meeting of `solids` with anything, if one is within the
    /// clearance.
    pub fn meeting(&self, solids: &[Solid]) -> Option<Meeting> {
        let mut worst: Option<Meeting> = None;
        let mut take = |link: usize, obstacle: String, gap: f64| {
            if gap < self.clearance_mm && worst.as_ref().is_none_or(|w| gap < w.gap_mm) {
                worst = Some(Meeting {
                    follows_tool: FOLLOWS_TOOL.contains(&link),
                    link: LINKS[link].to_string(),
                    obstacle,
                    gap_mm: gap,
                });
            }
        };
        for s in solids {
            if let Some(z) = self.table_z_mm {
                if s.link >= 2 {
                    take(
                        s.link,
                        "the table".into(),
                        s.a.z.min(s.b.z) - s.radius_mm - z,
                    );
                }
            }
            let cap = Capsule::new(s.a, s.b, s.radius_mm);
            for (name, at, cuboid) in &self.fixture {
                // The contact's distance: negative, how deep, where they overlap.
                let c = parry3d_f64::query::contact(
                    &Iso3::identity(),
                    &cap,
                    at,
                    cuboid,
                    self.clearance_mm,
                );
                if let Ok(Some(c)) = c {
                    take(s.link, format!("fixture `{name}`"), c.dist);
                }
            }
            for m in &self.meshes {
                if let Some(d) = m.gap(&s.a, &s.b, s.radius_mm, self.clearance_mm) {
                    take(s.link, m.name.clone(), d);
                }
            }
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::algorithms::reach::tool_mount;
    use crate::planner::model::robot::{FixtureBox, RobotModel};

    #[test]
    fn a_post_beside_the_forearm_is_met_and_named_and_a_clear_cell_is_not() {
        let arm = RobotModel::default().data();
        let setup = CellSetup {
            table_z_mm: Some(-100.0),
            tool_stickout_mm: Some(50.0),
            ..CellSetup::default()
        };
        let mount = tool_mount(150.0, 0.0);
        let j = [0.0, 0.3, 0.2, 0.0, 0.8, 0.0];
        let solids = arm_solids(&arm, &Iso3::identity(), &j, &mount, &setup);
        assert_eq!(solids.len(), 8);
        let clear = Obstacles::new(&setup, Vec::new());
        assert!(clear.meeting(&solids).is_none());
        // A post through the forearm's middle.
        let p = link_points(&arm, &j);
        let mid = (p[4].coords + p[5].coords) * 0.5;
        let post = FixtureBox {
            name: "post".into(),
            min_mm: [mid.x - 20.0, mid.y - 20.0, -100.0],
            max_mm: [mid.x + 20.0, mid.y + 20.0, mid.z + 10.0],
        };
        let with_post = CellSetup {
            fixture: vec![post],
            ..setup.clone()
        };
        let m = Obstacles::new(&with_post, Vec::new())
            .meeting(&solids)
            .expect("the post meets the forearm");
        assert_eq!(m.link, "forearm");
        assert_eq!(m.obstacle, "fixture `post`");
        assert!(m.gap_mm < 0.0);
        // A table above the wrist meets it; the base and column never.
        let high = CellSetup {
            table_z_mm: Some(p[5].z),
            ..CellSetup::default()
        };
        let m = Obstacles::new(&high, Vec::new()).meeting(&solids).unwrap();
        assert_eq!(m.obstacle, "the table");
        assert!(!["base", "column"].contains(&m.link.as_str()));
    }
}
