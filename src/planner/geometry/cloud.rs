//! Point clouds: positions in mm, optional normals, colours and view indices.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Aabb, Iso3, Point3, Vec3};

#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    pub points: Vec<Point3>,
    /// Unit normals, one per point, when known.
    pub normals: Option<Vec<Vec3>>,
    /// 8-bit RGB, one per point, when known.
    pub colors: Option<Vec<[u8; 3]>>,
    /// Which view (scan) each point came from, for stitched scans.
    pub views: Option<Vec<u32>>,
    /// Sensor positions by view index (same frame as the points), where
    /// known: normals of a scan are oriented toward its sensor.
    pub viewpoints: Vec<(u32, Point3)>,
}

impl PointCloud {
    pub fn from_points(points: Vec<Point3>) -> Self {
        PointCloud {
            points,
            ..Default::default()
        }
    }
    /// The normals, or an error naming `what` where the cloud has none.
    pub fn normals_of(&self, what: &str) -> Result<&[Vec3]> {
        self.normals
            .as_deref()
            .ok_or_else(|| Error::invalid(format!("{what} has no normals")))
    }
    pub fn len(&self) -> usize {
        self.points.len()
    }
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    pub fn aabb(&self) -> Option<Aabb> {
        Aabb::of_slice(&self.points)
    }

    /// Checks the attribute lengths and that every coordinate is finite.
    pub fn validate(&self) -> Result<()> {
        let n = self.points.len();
        let check = |name: &str, len: Option<usize>| match len {
            Some(l) if l != n => Err(Error::invalid(format!(
                "cloud has {n} points but {l} {name}"
            ))),
            _ => Ok(()),
        };
        check("normals", self.normals.as_ref().map(Vec::len))?;
        check("colours", self.colors.as_ref().map(Vec::len))?;
        check("view indices", self.views.as_ref().map(Vec::len))?;
        if let Some((v, _)) = self
            .viewpoints
            .iter()
            .find(|(_, p)| !p.coords.iter().all(|x| x.is_finite()))
        {
            return Err(Error::invalid(format!(
                "the viewpoint of view {v} has a non-finite coordinate"
            )));
        }
        if let Some(i) = self
            .points
            .iter()
            .position(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(Error::invalid(format!(
                "point {i} has a non-finite coordinate"
            )));
        }
        Ok(())
    }

    /// Applies a rigid transform to points and normals.
    pub fn transform(&mut self, t: &Iso3) {
        for p in &mut self.points {
            *p = t * *p;
        }
        if let Some(ns) = &mut self.normals {
            for n in ns {
                *n = t.rotation * *n;
            }
        }
        for (_, v) in &mut self.viewpoints {
            *v = t * *v;
        }
    }

    /// The sensor position of every point (its view's viewpoint; a cloud
    /// without view indices is one view, 0), or `None` unless every point's
    /// view has one.
    pub fn point_viewpoints(&self) -> Option<Vec<Point3>> {
        if self.viewpoints.is_empty() {
            return None;
        }
        let of = |v: u32| self.viewpoints.iter().find(|x| x.0 == v).map(|x| x.1);
        match &self.views {
            None => of(0).map(|p| vec![p; self.len()]),
            Some(vs) => {
                let mut cache: Vec<(u32, Point3)> = Vec::new();
                let mut out = Vec::with_capacity(vs.len());
                for &v in vs {
                    let p = match cache.iter().find(|c| c.0 == v) {
                        Some(c) => c.1,
                        None => {
                            let p = of(v)?;
                            cache.push((v, p));
                            p
                        }
                    };
                    out.push(p);
                }
                Some(out)
            }
        }
    }

    /// Scales positions (unit conversion); normals are unchanged.
    pub fn scale(&mut self, s: f64) {
        for p in &mut self.points {
            p.coords *= s;
        }
        for (_, v) in &mut self.viewpoints {
            v.coords *= s;
        }
    }

    /// Appends another cloud. Attributes present on only one side are dropped.
    pub fn append(&mut self, other: &PointCloud) {
        let was_empty = self.is_empty();
        fn join<T: Clone>(a: &mut Option<Vec<T>>, b: &Option<Vec<T>>, first: bool) {
            match (a.as_mut(), b) {
                (Some(a), Some(b)) => a.extend_from_slice(b),
                (None, Some(b)) if first => *a = Some(b.clone()),
                _ => *a = None,
            }
        }
        join(&mut self.normals, &other.normals, was_empty);
        join(&mut self.colors, &other.colors, was_empty);
        join(&mut self.views, &other.views, was_empty);
        self.viewpoints.extend_from_slice(&other.viewpoints);
        self.points.extend_from_slice(&other.points);
    }

    /// The indices of each view's points, views in increasing order (one
    /// group, view 0, when the cloud has no view labels).
    pub fn view_groups(&self) -> Vec<(u32, Vec<usize>)> {
        match &self.views {
            Some(v) => view_groups(v),
            None => vec![(0, (0..self.len()).collect())],
        }
    }

    /// The points with the given indices (attributes kept).
    pub fn select(&self, idx: &[usize]) -> PointCloud {
        PointCloud {
            points: idx.iter().map(|&i| self.points[i]).collect(),
            normals: self
                .normals
                .as_ref()
                .map(|v| idx.iter().map(|&i| v[i]).collect()),
            colors: self
                .colors
                .as_ref()
                .map(|v| idx.iter().map(|&i| v[i]).collect()),
            views: self
                .views
                .as_ref()
                .map(|v| idx.iter().map(|&i| v[i]).collect()),
            viewpoints: self.viewpoints.clone(),
        }
    }
}

/// The indices of each view's points (`views[i]` the view of point `i`),
/// views in increasing order.
pub fn view_groups(views: &[u32]) -> Vec<(u32, Vec<usize>)> {
    let mut map = std::collections::BTreeMap::<u32, Vec<usize>>::new();
    for (i, &k) in views.iter().enumerate() {
        map.entry(k).or_default().push(i);
    }
    map.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_catches_nan_and_length_mismatch() {
        let mut c = PointCloud::from_points(vec![Point3::new(1.0, 2.0, 3.0); 3]);
        assert!(c.validate().is_ok());
        c.normals = Some(vec![Vec3::z(); 2]);
        assert!(c.validate().is_err());
        c.normals = None;
        c.points[1].y = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("point 1"));
    }

    #[test]
    fn transform_moves_points_and_rotates_normals() {
        let mut c = PointCloud::from_points(vec![Point3::new(1.0, 0.0, 0.0)]);
        c.normals = Some(vec![Vec3::x()]);
        let t = Iso3::new(
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        c.transform(&t);
        assert!((c.points[0] - Point3::new(0.0, 1.0, 1.0)).norm() < 1e-12);
        assert!((c.normals.as_ref().unwrap()[0] - Vec3::y()).norm() < 1e-12);
    }
}
