//! The arm against its cell along a whole program ([`collision`]): every
//! pose of the chain in the configuration found, and the joint moves from
//! home to the first frame point and from the last back home.

use crate::planner::algorithms::collision::{self, Meeting, MeshObstacle, Obstacles};
use crate::planner::algorithms::kinematics::Joints;
use crate::planner::geometry::math::Iso3;
use crate::planner::model::robot::{ArmData, CellSetup};
use crate::planner::program::chain::place;
use rayon::prelude::*;
use serde::Serialize;

/// Steps of each joint move to and from home.
const HOME_STEPS: usize = 24;

/// Where the arm meets its cell.
#[derive(Debug, Clone, Serialize)]
pub struct Collision {
    /// The closest meeting along the program.
    pub meeting: Meeting,
    /// Where: a target (path index) or a frame point, in words.
    pub target: Option<usize>,
    pub at: String,
    /// Poses of the program (the chain and the moves home) that meet
    /// something, of how many checked; the targets among them.
    pub poses: usize,
    pub checked: usize,
    pub targets: Vec<usize>,
}

impl Collision {
    /// Whether one of the arm's links meets the cell (what follows the
    /// tool meets the same wherever the base stands).
    pub fn by_arm(&self) -> bool {
        !self.meeting.follows_tool
    }
}

/// A program's poses in one configuration, for the sweep.
pub struct Sweep<'a> {
    pub arm: &'a ArmData,
    pub home: Joints,
    /// The chain's joints and each pose's place in the sequence.
    pub joints: &'a [Joints],
    pub label: &'a [Option<usize>],
    pub seq: &'a [Result<usize, usize>],
    pub s_mm: &'a [f64],
    pub flange_from_tcp: &'a Iso3,
    pub setup: &'a CellSetup,
}

impl Sweep<'_> {
    /// The closest meeting of the arm with `obstacles` along the program
    /// with its base at `world_from_base`, if any. `arm_only`: the links up
    /// to the forearm alone (the wrist and the spindle follow the tool,
    /// wherever the base stands: a placement search leaves them out).
    pub fn run(
        &self,
        world_from_base: &Iso3,
        obstacles: &Obstacles,
        arm_only: bool,
    ) -> Option<Collision> {
        let (Some(first), Some(last)) = (self.joints.first(), self.joints.last()) else {
            return None;
        };
        let lerp = |a: &Joints, b: &Joints, t: f64| -> Joints {
            std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
        };
        // Each pose: its place (a chain index, or none for the moves home).
        let mut poses: Vec<(Option<usize>, Joints)> = Vec::new();
        poses.extend(
            (0..HOME_STEPS).map(|s| (None, lerp(&self.home, first, s as f64 / HOME_STEPS as f64))),
        );
        poses.extend(self.joints.iter().enumerate().map(|(i, j)| (Some(i), *j)));
        poses.extend(
            (1..=HOME_STEPS).map(|s| (None, lerp(last, &self.home, s as f64 / HOME_STEPS as f64))),
        );
        let met: Vec<(Option<usize>, Meeting)> = poses
            .par_iter()
            .filter_map(|(i, j)| {
                let mut solids = collision::arm_solids(
                    self.arm,
                    world_from_base,
                    j,
                    self.flange_from_tcp,
                    self.setup,
                );
                if arm_only {
                    solids.retain(|s| !collision::FOLLOWS_TOOL.contains(&s.link));
                }
                obstacles.meeting(&solids).map(|m| (*i, m))
            })
            .collect();
        // The closest meeting; of equals (a mesh met is 0 mm away wherever
        // the solid enters it) a pose of the program before the moves home.
        let (i, m) = met
            .iter()
            .min_by(|a, b| {
                (a.1.gap_mm.total_cmp(&b.1.gap_mm)).then(a.0.is_none().cmp(&b.0.is_none()))
            })?
            .clone();
        let (target, at) = match i {
            Some(i) => place(self.s_mm, self.seq, self.label, i),
            None => (None, "on a joint move to or from home".into()),
        };
        let mut targets: Vec<usize> = met
            .iter()
            .filter_map(|(i, _)| i.and_then(|i| self.label[i]))
            .filter_map(|k| self.seq[k].ok())
            .collect();
        targets.sort_unstable();
        targets.dedup();
        Some(Collision {
            meeting: m,
            target,
            at,
            poses: met.len(),
            checked: poses.len(),
            targets,
        })
    }
}

/// The cell's obstacles for a part whose CAD (part frame) lies at
/// `world_from_part`: the part itself, the table where the job sets it,
/// the fixture boxes and the fixture mesh (`fixture`, world frame).
pub fn obstacles(
    setup: &CellSetup,
    cad: &crate::planner::geometry::mesh::TriMesh,
    world_from_part: &Iso3,
    fixture: Option<&crate::planner::geometry::mesh::TriMesh>,
) -> Obstacles {
    let mut meshes = Vec::new();
    if let Ok(m) = cad.to_parry() {
        meshes.push(MeshObstacle::new("the part", m, *world_from_part));
    }
    if let Some(m) = fixture.and_then(|f| f.to_parry().ok()) {
        let name = (setup.fixture_mesh.as_ref())
            .and_then(|p| p.file_name())
            .map_or("fixture mesh".to_string(), |n| {
                format!("fixture mesh `{}`", n.to_string_lossy())
            });
        meshes.push(MeshObstacle::new(&name, m, Iso3::identity()));
    }
    Obstacles::new(setup, meshes)
}
