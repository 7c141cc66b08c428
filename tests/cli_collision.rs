//! Issue 39, arm collision: the cover plans clear of its cell (the part, a
//! table at its lowest point); a fixture post put where the forearm passes
//! at the middle of the program refuses it by `robot.collision`, naming the
//! forearm, the post and the target, with a remedy that moves the base;
//! applied, the program plans clear of the post.

#[path = "common/cli.rs"]
mod cli;
use cli::{deburr, report, text};

use deburr::planner::algorithms::kinematics::link_points;
use deburr::planner::model::robot::RobotModel;
use std::path::Path;
use std::process::Output;

fn plan(job: &Path, out: &Path) -> Output {
    deburr()
        .arg("plan")
        .arg(job)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn check<'a>(r: &'a serde_json::Value, id: &str) -> &'a serde_json::Value {
    (r["gate"]["checks"].as_array().unwrap().iter())
        .find(|c| c["id"] == id)
        .unwrap_or_else(|| panic!("no {id} check"))
}

/// A box `lo`..`hi` as a closed mesh, outward normals.
fn box_mesh(lo: [f64; 3], hi: [f64; 3]) -> deburr::planner::geometry::mesh::TriMesh {
    use deburr::planner::geometry::math::Point3;
    let v: Vec<Point3> = (0..8)
        .map(|k| {
            let c = |b: usize, a: usize| if k & (1 << b) == 0 { lo[a] } else { hi[a] };
            Point3::new(c(0, 0), c(1, 1), c(2, 2))
        })
        .collect();
    let t = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    deburr::planner::geometry::mesh::TriMesh::new(v, t)
}

/// The cover's job in `dir`, planned clear, and the post by the forearm at
/// its middle target: its corners.
fn cover_and_post(dir: &Path) -> (std::path::PathBuf, [f64; 3], [f64; 3]) {
    let out = deburr()
        .args([
            "synth", "--part", "cover", "--seed", "1", "--merged", "--out",
        ])
        .arg(dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let job = dir.join("cover.deburr.toml");
    let clear = dir.join("clear");
    let out = plan(&job, &clear);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let r = report(&clear);
    assert_eq!(check(&r, "robot.collision")["verdict"], "pass");
    // A post by the forearm's upper end at the program's middle target (the
    // base at the world's origin; the forearm comes down steeply to the
    // part, so its lower half is over the part whichever way the arm
    // stands).
    let order = r["robot"]["frame"]["order"].as_array().unwrap();
    let mid = order[order.len() / 2].as_u64().unwrap() as usize;
    let j: Vec<f64> = (r["robot"]["target_joints"][mid].as_array().unwrap().iter())
        .map(|v| v.as_f64().unwrap())
        .collect();
    let p = link_points(
        &RobotModel::default().data(),
        &[j[0], j[1], j[2], j[3], j[4], j[5]],
    );
    let m = p[4].coords + (p[5].coords - p[4].coords) * 0.15;
    let lo = [m.x - 30.0, m.y - 30.0, m.z - 300.0];
    let hi = [m.x + 30.0, m.y + 30.0, m.z + 20.0];
    (job, lo, hi)
}

/// `job` planned into `out`: refused by `robot.collision`, which names
/// `link`, `what` it meets and where (`at`: "target " for a target); its
/// report.
fn refused_by_collision(
    job: &Path,
    out: &Path,
    (link, what, at): (&str, &str, &str),
) -> serde_json::Value {
    let o = plan(job, out);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let r = report(out);
    let c = check(&r, "robot.collision");
    assert_eq!(c["verdict"], "fail", "{c}");
    let detail = c["detail"].as_str().unwrap();
    assert!(detail.contains(link) && detail.contains(what), "{detail}");
    assert!(detail.contains(at), "{detail}");
    r
}

#[test]
fn a_fixture_post_in_the_forearms_way_is_named_and_the_base_moves_clear_of_it() {
    let dir = tempfile::tempdir().unwrap();
    let (job, lo, hi) = cover_and_post(dir.path());
    let post = format!(
        "fixture = [{{ name = \"post\", min_mm = [{}, {}, {}], max_mm = [{}, {}, {}] }}]",
        lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
    );
    let s = std::fs::read_to_string(&job).unwrap();
    assert!(s.contains("fixture = []"));
    std::fs::write(&job, s.replace("fixture = []", &post)).unwrap();

    let r = refused_by_collision(
        &job,
        &dir.path().join("hit"),
        ("the forearm", "fixture `post`", "target "),
    );
    let remedies = r["remedies"].as_array().unwrap();
    assert_eq!(remedies[0]["check"], "robot.collision", "{remedies:?}");
    assert_eq!(remedies[0]["kind"], "move_base", "{remedies:?}");

    let apply = deburr().arg("remedy").arg(&job).arg("1").output().unwrap();
    assert!(apply.status.success(), "{}", text(&apply));
    let moved = dir.path().join("moved");
    let out = plan(&job, &moved);
    assert_eq!(
        out.status.code(),
        Some(0),
        "after the remedy: {}",
        text(&out)
    );
    let r = report(&moved);
    assert_eq!(check(&r, "robot.collision")["verdict"], "pass");
    assert_eq!(
        r["robot"]["robot"]["T_world_from_base"],
        remedies[0]["T_world_from_base"]
    );
}

/// The same post as a mesh file (`[cell] fixture_mesh`, an STL in the
/// robot world frame): the plan is refused naming the link and the file.
#[test]
fn a_fixture_mesh_file_in_the_forearms_way_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (job, lo, hi) = cover_and_post(dir.path());
    deburr::planner::io::write_mesh_stl(&dir.path().join("post.stl"), &box_mesh(lo, hi)).unwrap();
    let s = std::fs::read_to_string(&job).unwrap();
    assert!(s.contains("fixture = []"));
    std::fs::write(
        &job,
        s.replace("fixture = []", "fixture = []\nfixture_mesh = \"post.stl\""),
    )
    .unwrap();
    // (A mesh is met 0 mm away wherever a link enters it: the first such
    // pose is named, here the upper arm through the post's lower part.)
    refused_by_collision(
        &job,
        &dir.path().join("hit"),
        ("the ", "fixture mesh `post.stl`", " poses checked"),
    );
    // A file that is not there is an error naming it, before any stage.
    std::fs::remove_file(dir.path().join("post.stl")).unwrap();
    let out = plan(&job, &dir.path().join("gone"));
    assert_ne!(out.status.code(), Some(0));
    assert!(text(&out).contains("post.stl"), "{}", text(&out));
}
