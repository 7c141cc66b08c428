//! The displacement field `V(x)` of a deformed template, for any point
//! (Zhou 2025 §2.1.3), and its gradient: what the path stage carries the
//! contour and its normals by.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{kabsch, Iso3, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use nalgebra::Matrix3;
use rayon::prelude::*;

/// The displacement field `V(x)` for any point (Zhou 2025 §2.1.3): inverse
/// distance weighting of the `k` nearest nodes, `w_i = (1/d_i) / sum_j (1/d_j)`,
/// and its gradient `J = dV/dx` by a weighted least-squares affine fit over the
/// same nodes (`V(p_i) ≈ V̄ + J (p_i - p̄)`, exact for a linear field), so
/// normals map as `n' ∝ (I + J)^-T n`.
pub struct Field {
    nodes: Vec<Point3>,
    displacement: Vec<Vec3>,
    tree: KdTree,
    k: usize,
}

impl Field {
    pub fn new(nodes: &[Point3], displacement: &[Vec3], k: usize) -> Result<Self> {
        if nodes.is_empty() || nodes.len() != displacement.len() {
            return Err(Error::invalid(format!(
                "a displacement field needs nodes with one displacement each, got {} and {}",
                nodes.len(),
                displacement.len()
            )));
        }
        Ok(Field {
            nodes: nodes.to_vec(),
            displacement: displacement.to_vec(),
            tree: KdTree::new(nodes),
            k: k.max(1),
        })
    }

    /// `V(x)` by inverse-distance weighting.
    pub fn at(&self, x: &Point3) -> Vec3 {
        let nb = self.tree.knn(x, self.k);
        if let Some(f) = nb.first() {
            if f.dist < 1e-9 {
                return self.displacement[f.index];
            }
        }
        let (mut s, mut w) = (Vec3::zeros(), 0.0);
        for n in &nb {
            let wi = 1.0 / n.dist;
            s += self.displacement[n.index] * wi;
            w += wi;
        }
        if w > 0.0 {
            s / w
        } else {
            Vec3::zeros()
        }
    }

    /// `V(x)` and `J = dV/dx`. Directions the nodes do not span (across a
    /// flat face) get no gradient.
    pub fn with_gradient(&self, x: &Point3) -> (Vec3, Matrix3<f64>) {
        let v = self.at(x);
        let nb = self.tree.knn(x, self.k.max(4));
        let ws: Vec<f64> = nb.iter().map(|n| 1.0 / n.dist.max(1e-6)).collect();
        let wsum: f64 = ws.iter().sum();
        if wsum <= 0.0 {
            return (v, Matrix3::zeros());
        }
        let (mut pbar, mut vbar) = (Vec3::zeros(), Vec3::zeros());
        for (n, w) in nb.iter().zip(&ws) {
            pbar += self.nodes[n.index].coords * *w;
            vbar += self.displacement[n.index] * *w;
        }
        pbar /= wsum;
        vbar /= wsum;
        let (mut m, mut c) = (Matrix3::zeros(), Matrix3::zeros());
        for (n, w) in nb.iter().zip(&ws) {
            let dp = self.nodes[n.index].coords - pbar;
            let dv = self.displacement[n.index] - vbar;
            m += dp * dp.transpose() * *w;
            c += dv * dp.transpose() * *w;
        }
        // Pseudo-inverse of M over the directions the nodes span.
        let e = m.symmetric_eigen();
        let top = e.eigenvalues.iter().copied().fold(0.0, f64::max);
        let mut pinv = Matrix3::zeros();
        for k in 0..3 {
            let l = e.eigenvalues[k];
            if l > 1e-6 * top && l > 0.0 {
                let u = e.eigenvectors.column(k);
                pinv += u * u.transpose() / l;
            }
        }
        (v, c * pinv)
    }

    /// A normal carried by the field: `n' ∝ (I + J)^-T n`.
    pub fn normal(&self, x: &Point3, n: &Vec3) -> Vec3 {
        let (_, j) = self.with_gradient(x);
        let f = Matrix3::identity() + j;
        match f.try_inverse() {
            Some(inv) => (inv.transpose() * n).try_normalize(1e-12).unwrap_or(*n),
            None => *n,
        }
    }

    /// The rigid motion the field carries (the least-squares rigid fit of
    /// the nodes to the nodes moved, each node one weight: they sample the
    /// CAD uniformly). The tolerances bound the shape about it (the datum
    /// frame), as the TC-NICP projection does.
    pub fn rigid_part(&self) -> Result<Iso3> {
        let moved: Vec<Point3> = self
            .nodes
            .iter()
            .zip(&self.displacement)
            .map(|(x, v)| x + v)
            .collect();
        kabsch(&self.nodes, &moved, None)
    }

    /// The mesh with every vertex moved by the field.
    pub fn deform_mesh(&self, mesh: &TriMesh) -> TriMesh {
        let vertices: Vec<Point3> = mesh.vertices.par_iter().map(|p| p + self.at(p)).collect();
        TriMesh::new(vertices, mesh.triangles.clone())
    }
}
