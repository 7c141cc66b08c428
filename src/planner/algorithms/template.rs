//! The deformation template: nodes sampled uniformly on the CAD with the
//! faces' normals, and the smoothness graph (symmetric k nearest
//! neighbours) NICP and TC-NICP deform.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use rayon::prelude::*;

/// The template: nodes sampled on the CAD with the faces' normals, and the
/// smoothness graph (symmetric k nearest neighbours).
#[derive(Debug, Clone)]
pub struct Template {
    pub nodes: Vec<Point3>,
    pub normals: Vec<Vec3>,
    /// Adjacency in CSR form: the neighbours of node `i` are
    /// `adj[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    adj: Vec<u32>,
}

impl Template {
    /// Nodes about `spacing_mm` apart on `mesh`: a dense area-uniform sample
    /// thinned to the sample nearest each voxel's centroid, so the nodes lie
    /// on the surface and are evenly spread. `graph_k` neighbours each.
    pub fn from_mesh(mesh: &TriMesh, spacing_mm: f64, graph_k: usize, seed: u64) -> Result<Self> {
        if !(spacing_mm.is_finite() && spacing_mm > 0.0) {
            return Err(Error::invalid(format!(
                "template spacing must be > 0 mm, got {spacing_mm}"
            )));
        }
        if graph_k < 2 {
            return Err(Error::invalid(format!(
                "the smoothness graph needs at least 2 neighbours per node, got {graph_k}"
            )));
        }
        let dense = mesh.sample_spacing(spacing_mm / 3.0, seed)?;
        let dn = dense
            .normals_of("the template's dense CAD samples")?
            .to_vec();
        let b = dense
            .aabb()
            .ok_or_else(|| Error::invalid("the CAD mesh has no surface to sample"))?;
        let key = |p: &Point3| {
            let q = (p - b.min) / spacing_mm;
            (q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64)
        };
        let mut cells = std::collections::BTreeMap::<(i64, i64, i64), (Vec3, Vec<u32>)>::new();
        for (i, p) in dense.points.iter().enumerate() {
            let e = cells.entry(key(p)).or_insert((Vec3::zeros(), Vec::new()));
            e.0 += p.coords;
            e.1.push(i as u32);
        }
        let mut nodes = Vec::with_capacity(cells.len());
        let mut normals = Vec::with_capacity(cells.len());
        for (sum, idx) in cells.values() {
            let c = sum / idx.len() as f64;
            let best = idx
                .iter()
                .min_by(|&&a, &&b| {
                    (dense.points[a as usize].coords - c)
                        .norm_squared()
                        .total_cmp(&(dense.points[b as usize].coords - c).norm_squared())
                })
                .copied()
                .unwrap_or(0) as usize;
            nodes.push(dense.points[best]);
            normals.push(dn.get(best).copied().unwrap_or_else(Vec3::z));
        }
        Template::new(nodes, normals, graph_k)
    }

    /// A template from given nodes; the graph joins each node to its
    /// `graph_k` nearest (made symmetric).
    pub fn new(nodes: Vec<Point3>, normals: Vec<Vec3>, graph_k: usize) -> Result<Self> {
        if nodes.len() < 4 || normals.len() != nodes.len() {
            return Err(Error::invalid(format!(
                "a template needs at least 4 nodes with one normal each, got {} nodes and {} normals",
                nodes.len(),
                normals.len()
            )));
        }
        let tree = KdTree::new(&nodes);
        let lists: Vec<Vec<u32>> = nodes
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                tree.knn(p, graph_k + 1)
                    .into_iter()
                    .filter(|n| n.index != i)
                    .take(graph_k)
                    .map(|n| n.index as u32)
                    .collect()
            })
            .collect();
        let mut sym: Vec<Vec<u32>> = vec![Vec::new(); nodes.len()];
        for (i, l) in lists.iter().enumerate() {
            for &j in l {
                sym[i].push(j);
                sym[j as usize].push(i as u32);
            }
        }
        let mut start = Vec::with_capacity(nodes.len() + 1);
        let mut adj = Vec::new();
        start.push(0u32);
        for mut l in sym {
            l.sort_unstable();
            l.dedup();
            adj.extend_from_slice(&l);
            start.push(adj.len() as u32);
        }
        Ok(Template {
            nodes,
            normals,
            start,
            adj,
        })
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.adj[self.start[i] as usize..self.start[i + 1] as usize]
    }
    /// Number of graph edges.
    pub fn edges(&self) -> usize {
        self.adj.len() / 2
    }
}
