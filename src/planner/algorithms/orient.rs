//! The tool's orientation along the path: the file's axis along the burr
//! plane's normal, the rotation about it constant.

use crate::planner::geometry::math::{plane_basis, Vec3};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

/// The tool frame at every target: z into the part's side (-a), x fixed in
/// the plane; quaternions without sign flips between neighbours.
pub fn tool_orientations(a: &Vec3, n: usize) -> Vec<UnitQuaternion<f64>> {
    let a = *a;
    let (u, _) = plane_basis(&a);
    let z = -a;
    let x = u;
    let y = z.cross(&x);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let q0 = UnitQuaternion::from_rotation_matrix(&rot);
    let mut orientation: Vec<UnitQuaternion<f64>> = Vec::with_capacity(n);
    for _ in 0..n {
        let mut q = q0;
        // Continuity: never a sign flip between neighbours.
        if let Some(prev) = orientation.last() {
            if prev.coords.dot(&q.coords) < 0.0 {
                q = UnitQuaternion::new_unchecked(-q.into_inner());
            }
        }
        orientation.push(q);
    }
    orientation
}
