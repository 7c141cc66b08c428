//! Voxel-grid downsampling to voxel centroids (Zhou 2025 §2.1.1), parallel
//! with rayon and deterministic (the output order does not depend on the
//! thread count).

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::knn_grid::counting_sort;
use crate::planner::geometry::math::{Point3, Vec3};
use rayon::prelude::*;

/// Voxel-grid downsampling: one point per occupied voxel of edge `voxel_mm`,
/// at the centroid of the voxel's points (normals averaged and renormalised,
/// colours averaged, the view of the voxel's first point kept). The output is
/// ordered by voxel.
///
/// The points are first split into slabs along x (a counting sort of each
/// fixed-size chunk of the input, in parallel), then each slab is reduced on
/// its own with a small hash table that stays in cache: a hash table or a
/// sort over the whole cloud costs a cache miss per point. Each voxel's sums
/// run in point order, so the result does not depend on the thread count.
pub fn voxel_downsample(cloud: &PointCloud, voxel_mm: f64) -> Result<PointCloud> {
    if voxel_mm.is_nan() || voxel_mm <= 0.0 {
        return Err(Error::invalid(format!(
            "voxel size must be > 0 mm, got {voxel_mm}"
        )));
    }
    let Some(bb) = cloud.aabb() else {
        return Ok(PointCloud::default());
    };
    let inv = 1.0 / voxel_mm;
    let ext = bb.extent() * inv;
    if ext.max() >= (1u64 << 21) as f64 {
        return Err(Error::invalid(format!(
            "voxel {voxel_mm} mm is too small for a cloud {:.0} mm across (over 2 million voxels per axis)",
            bb.extent().max()
        )));
    }
    let nx = ext.x as u64 + 1;
    let mut shift = 0;
    while (nx - 1) >> shift >= VOXEL_SLABS {
        shift += 1;
    }
    let n_slabs = (((nx - 1) >> shift) + 1) as usize;
    let slab_of = |p: &Point3| ((((p.x - bb.min.x) * inv) as u64) >> shift) as usize;
    let key = |p: &Point3| {
        let q = (p - bb.min) * inv;
        ((q.x as u64) << 42) | ((q.y as u64) << 21) | (q.z as u64)
    };
    // Each chunk's points ordered by slab, in input order within a slab.
    let parts: Vec<SlabPart> = cloud
        .points
        .par_chunks(VOXEL_CHUNK)
        .enumerate()
        .map(|(c, ch)| {
            let slab: Vec<u32> = ch.iter().map(|p| slab_of(p) as u32).collect();
            let (starts, order) = counting_sort(&slab, n_slabs);
            let base = (c * VOXEL_CHUNK) as u32;
            let points = order.iter().map(|&j| (ch[j as usize], base + j)).collect();
            SlabPart { points, starts }
        })
        .collect();
    let normals_in = cloud.normals.as_deref();
    let colors_in = cloud.colors.as_deref();
    let slabs: Vec<Vec<VoxelSum>> = (0..n_slabs)
        .into_par_iter()
        .map(|s| {
            let mut table = VoxelTable::new();
            let mut acc: Vec<VoxelSum> = Vec::new();
            for &(p, i) in parts.iter().flat_map(|c| c.slab(s)) {
                let k = key(&p);
                let v = table.get_or_insert(k, acc.len() as u32) as usize;
                if v == acc.len() {
                    acc.push(VoxelSum {
                        key: k,
                        sum: Vec3::zeros(),
                        normal: Vec3::zeros(),
                        color: [0; 3],
                        count: 0,
                        first: i,
                    });
                }
                let a = &mut acc[v];
                a.sum += p.coords;
                a.count += 1;
                if let Some(ns) = normals_in {
                    let (n, first) = (ns[i as usize], ns[a.first as usize]);
                    a.normal += if n.dot(&first) < 0.0 { -n } else { n };
                }
                if let Some(cs) = colors_in {
                    for (sum, &c) in a.color.iter_mut().zip(&cs[i as usize]) {
                        *sum += c as u32;
                    }
                }
            }
            acc.sort_unstable_by_key(|a| a.key);
            acc
        })
        .collect();
    Ok(cloud_of(&slabs, cloud))
}

/// The voxels' cloud: each voxel's centroid, mean normal (signed like its
/// first point's), mean colour, and its first point's view.
fn cloud_of(slabs: &[Vec<VoxelSum>], cloud: &PointCloud) -> PointCloud {
    let normals_in = cloud.normals.as_deref();
    let colors_in = cloud.colors.as_deref();
    let voxels: Vec<&VoxelSum> = slabs.iter().flatten().collect();
    let points = voxels
        .iter()
        .map(|a| Point3::from(a.sum / a.count as f64))
        .collect();
    let normals = normals_in.map(|ns| {
        voxels
            .iter()
            .map(|a| {
                let first = ns[a.first as usize];
                a.normal.try_normalize(1e-12).unwrap_or(first)
            })
            .collect()
    });
    let colors = colors_in.map(|_| {
        voxels
            .iter()
            .map(|a| {
                let (s, n) = (a.color, a.count);
                [(s[0] / n) as u8, (s[1] / n) as u8, (s[2] / n) as u8]
            })
            .collect()
    });
    let views = cloud
        .views
        .as_ref()
        .map(|vs| voxels.iter().map(|a| vs[a.first as usize]).collect());
    PointCloud {
        points,
        normals,
        colors,
        views,
        viewpoints: cloud.viewpoints.clone(),
    }
}

/// Points per chunk in [`voxel_downsample`]'s split (the chunk and its sorted
/// copy stay in cache).
const VOXEL_CHUNK: usize = 1 << 14;
/// Slabs along x in [`voxel_downsample`] (at most).
const VOXEL_SLABS: u64 = 64;

/// One chunk of the cloud ordered by slab: `points[starts[s]..starts[s + 1]]`
/// are the chunk's points in slab `s` with their indices, in input order.
struct SlabPart {
    points: Vec<(Point3, u32)>,
    starts: Vec<u32>,
}

impl SlabPart {
    fn slab(&self, s: usize) -> &[(Point3, u32)] {
        &self.points[self.starts[s] as usize..self.starts[s + 1] as usize]
    }
}

/// One occupied voxel's running sums.
struct VoxelSum {
    key: u64,
    sum: Vec3,
    /// Normals flipped to agree with the first point's.
    normal: Vec3,
    color: [u32; 3],
    count: u32,
    /// The voxel's first point (lowest index).
    first: u32,
}

/// Open-addressing (linear probing) map from a packed voxel key to the
/// voxel's index; grows at half load.
struct VoxelTable {
    slots: Vec<(u64, u32)>,
    len: usize,
    bits: u32,
}

impl VoxelTable {
    const EMPTY: u64 = u64::MAX;

    fn new() -> Self {
        let bits = 8;
        Self {
            slots: vec![(Self::EMPTY, 0); 1 << bits],
            len: 0,
            bits,
        }
    }

    /// The slot holding `key`, or the empty one where it would go.
    fn find(&self, key: u64) -> usize {
        let mask = self.slots.len() - 1;
        let mut s = (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - self.bits)) as usize;
        while self.slots[s].0 != key && self.slots[s].0 != Self::EMPTY {
            s = (s + 1) & mask;
        }
        s
    }

    /// The index stored for `key`, or `value` after storing it.
    fn get_or_insert(&mut self, key: u64, value: u32) -> u32 {
        let s = self.find(key);
        if self.slots[s].0 == key {
            return self.slots[s].1;
        }
        self.slots[s] = (key, value);
        self.len += 1;
        if 2 * self.len > self.slots.len() {
            let old = std::mem::take(&mut self.slots);
            self.bits += 1;
            self.slots = vec![(Self::EMPTY, 0); 1 << self.bits];
            for (k, v) in old.into_iter().filter(|&(k, _)| k != Self::EMPTY) {
                let s = self.find(k);
                self.slots[s] = (k, v);
            }
        }
        value
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::core::rng::Rng;

    #[test]
    fn voxel_centroids_match_brute_force() {
        // Several chunks and slabs (two voxel layers per slab along x), with
        // normals, colours and views, against a map over the voxels.
        let mut r = Rng::new(5);
        let n = 3 * VOXEL_CHUNK + 123;
        let pts: Vec<Point3> = (0..n)
            .map(|_| Point3::new(r.range(0.0, 100.0), r.range(0.0, 10.0), r.range(0.0, 3.0)))
            .collect();
        let normals: Vec<Vec3> = (0..n)
            .map(|_| {
                let s = if r.uniform() < 0.3 { -1.0 } else { 1.0 };
                Vec3::new(0.2 * r.normal(), 0.2 * r.normal(), s).normalize()
            })
            .collect();
        let colors: Vec<[u8; 3]> = (0..n)
            .map(|_| [r.below(256) as u8, r.below(256) as u8, r.below(256) as u8])
            .collect();
        let views: Vec<u32> = (0..n).map(|_| r.below(4) as u32).collect();
        let mut c = PointCloud::from_points(pts.clone());
        c.normals = Some(normals.clone());
        c.colors = Some(colors.clone());
        c.views = Some(views.clone());
        let d = voxel_downsample(&c, 1.0).unwrap();
        type Sums = (Vec3, Vec3, [u32; 3], usize, usize);
        let mut map = std::collections::BTreeMap::<(i64, i64, i64), Sums>::new();
        let b = c.aabb().unwrap();
        for (i, p) in pts.iter().enumerate() {
            let q = p - b.min;
            let e = map
                .entry((q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64))
                .or_insert((Vec3::zeros(), Vec3::zeros(), [0; 3], 0, i));
            e.0 += p.coords;
            let first = normals[e.4];
            e.1 += if normals[i].dot(&first) < 0.0 {
                -normals[i]
            } else {
                normals[i]
            };
            for (sum, &c) in e.2.iter_mut().zip(&colors[i]) {
                *sum += c as u32;
            }
            e.3 += 1;
        }
        // Ordered by voxel: the map's order.
        assert_eq!(d.len(), map.len());
        let (dn, dc, dv) = (d.normals.unwrap(), d.colors.unwrap(), d.views.unwrap());
        for (j, (s, ns, cs, n, first)) in map.values().enumerate() {
            assert!((d.points[j] - Point3::from(s / *n as f64)).norm() < 1e-12);
            assert!((dn[j] - ns.normalize()).norm() < 1e-12);
            let n = *n as u32;
            assert_eq!(
                dc[j],
                [(cs[0] / n) as u8, (cs[1] / n) as u8, (cs[2] / n) as u8]
            );
            assert_eq!(dv[j], views[*first]);
        }
        assert!(voxel_downsample(&c, 0.0).is_err());
        assert!(voxel_downsample(&c, f64::NAN).is_err());
        assert_eq!(
            voxel_downsample(&PointCloud::default(), 1.0).unwrap().len(),
            0
        );
    }
}
