//! Picking: the scan point nearest the cursor's ray within a few pixels
//! (front-most among those), and ray casts against meshes (parry).

use super::camera::{project_with, Camera};
use glam::{Mat4, Vec2, Vec3};
use rayon::prelude::*;

/// A picked point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointPick {
    pub index: usize,
    /// World position.
    pub world: Vec3,
    /// Distance from the cursor on screen, px.
    pub px: f32,
    /// Depth (0 near .. 1 far).
    pub depth: f32,
}

/// The visible point under the cursor: of the points (of `positions`,
/// placed by `model`) that project within `radius_px` of `cursor`, those
/// not hidden (no other point in their 2 px cell more than 1 mm plus 8 px'
/// width in front), and of these the one nearest the cursor; ties by index.
pub fn pick_point(
    positions: &[[f32; 3]],
    model: &Mat4,
    camera: &Camera,
    size: Vec2,
    cursor: Vec2,
    radius_px: f32,
) -> Option<PointPick> {
    let vp = camera.view_proj(size) * *model;
    let (o, dir) = camera.ray(cursor, size);
    // (pick, distance along the ray, 2 px cell of the screen offset).
    let cands: Vec<(PointPick, f32, (i32, i32))> = positions
        .par_iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let (s, depth) = project_with(&vp, Vec3::from(*p), size)?;
            let d = (s - cursor).length();
            if d > radius_px || !(0.0..=1.0).contains(&depth) {
                return None;
            }
            let world = model.transform_point3(Vec3::from(*p));
            Some((
                PointPick {
                    index: i,
                    world,
                    px: d,
                    depth,
                },
                (world - o).dot(dir),
                (
                    ((s.x - cursor.x) / 2.0).floor() as i32,
                    ((s.y - cursor.y) / 2.0).floor() as i32,
                ),
            ))
        })
        .collect();
    if cands.is_empty() {
        return None;
    }
    // A small depth buffer over the pick disc (2 px cells): a candidate is
    // visible when nothing in its cell is clearly in front of it.
    let mut front: std::collections::HashMap<(i32, i32), f32> = std::collections::HashMap::new();
    for c in &cands {
        let e = front.entry(c.2).or_insert(f32::INFINITY);
        *e = e.min(c.1);
    }
    let per_px_at = |t: f32| {
        if camera.orthographic {
            camera.units_per_px(size.y)
        } else {
            camera.units_per_px(size.y) * (t.max(0.0) / camera.distance.max(1e-6))
        }
    };
    cands
        .into_iter()
        .filter(|c| {
            let t0 = front.get(&c.2).copied().unwrap_or(c.1);
            c.1 <= t0 + 1.0 + 8.0 * per_px_at(t0)
        })
        .map(|c| c.0)
        .min_by(|a, b| a.px.total_cmp(&b.px).then(a.index.cmp(&b.index)))
}

/// Where the ray through `cursor` first hits `mesh` (placed by
/// `world_from_mesh`), in world coordinates.
pub fn pick_mesh(
    mesh: &parry3d_f64::shape::TriMesh,
    world_from_mesh: &nalgebra::Isometry3<f64>,
    camera: &Camera,
    size: Vec2,
    cursor: Vec2,
) -> Option<[f64; 3]> {
    use parry3d_f64::query::{Ray, RayCast};
    let (o, d) = camera.ray(cursor, size);
    let to = |v: Vec3| nalgebra::Vector3::new(v.x as f64, v.y as f64, v.z as f64);
    let inv = world_from_mesh.inverse();
    let ray = Ray::new(inv * nalgebra::Point3::from(to(o)), inv * to(d));
    let toi = mesh.cast_local_ray(&ray, 1e12, false)?;
    let hit = world_from_mesh * ray.point_at(toi);
    Some([hit.x, hit.y, hit.z])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_front_point_under_the_cursor() {
        let size = Vec2::new(640.0, 480.0);
        let mut cam = Camera::default();
        cam.fit(Vec3::ZERO, 50.0);
        // A point, and one straight behind it along the view ray.
        let eye = cam.eye();
        let front = Vec3::new(5.0, -3.0, 2.0);
        let back = front + (front - eye).normalize() * 30.0;
        let other = Vec3::new(-20.0, 10.0, 0.0);
        let pts = vec![back.to_array(), other.to_array(), front.to_array()];
        let (px, _) = cam.project(front, size).unwrap();
        let p = pick_point(
            &pts,
            &Mat4::IDENTITY,
            &cam,
            size,
            px + Vec2::new(2.0, -1.0),
            6.0,
        )
        .unwrap();
        assert_eq!(p.index, 2);
        assert!((p.world - front).length() < 1e-4);
        // Nothing within the radius.
        assert!(pick_point(
            &pts,
            &Mat4::IDENTITY,
            &cam,
            size,
            px + Vec2::new(40.0, 0.0),
            6.0
        )
        .is_none());
        // Placement applies.
        let m = Mat4::from_translation(Vec3::new(0.0, 0.0, 10.0));
        let (px2, _) = cam
            .project(front + Vec3::new(0.0, 0.0, 10.0), size)
            .unwrap();
        let p = pick_point(&pts, &m, &cam, size, px2, 3.0).unwrap();
        assert!((p.world - (front + Vec3::new(0.0, 0.0, 10.0))).length() < 1e-4);
    }

    #[test]
    fn mesh_ray_cast_hits_the_visible_face() {
        use parry3d_f64::math::Point;
        let size = Vec2::new(640.0, 480.0);
        let mut cam = Camera::default();
        cam.fit(Vec3::ZERO, 20.0);
        cam.preset(super::super::camera::ViewPreset::Top);
        // A square at z = 5, seen from above.
        let v = vec![
            Point::new(-10.0, -10.0, 5.0),
            Point::new(10.0, -10.0, 5.0),
            Point::new(10.0, 10.0, 5.0),
            Point::new(-10.0, 10.0, 5.0),
        ];
        let m = parry3d_f64::shape::TriMesh::new(v, vec![[0, 1, 2], [0, 2, 3]]).unwrap();
        let target = Vec3::new(3.0, -4.0, 5.0);
        let (px, _) = cam.project(target, size).unwrap();
        let hit = pick_mesh(&m, &nalgebra::Isometry3::identity(), &cam, size, px).unwrap();
        assert!(
            (hit[0] - 3.0).abs() < 1e-3
                && (hit[1] + 4.0).abs() < 1e-3
                && (hit[2] - 5.0).abs() < 1e-6,
            "{hit:?}"
        );
    }
}
