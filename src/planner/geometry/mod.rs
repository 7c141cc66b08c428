//! Geometry: f64 math and frames, point clouds, triangle meshes, spatial
//! indices (k-d tree, all-points k-NN grid) and the per-point operations on
//! clouds (voxel downsampling, outlier removal, normals). Imports only
//! [`crate::planner::core`].

pub mod cloud;
pub mod knn_grid;
pub mod math;
pub mod mesh;
pub mod normals;
pub mod outliers;
pub mod spatial;
pub mod voxel;

pub use cloud::PointCloud;
pub use math::{Aabb, Iso3, Plane, Point3, Vec3};
pub use mesh::{Polyline, TriMesh};
