//! STL reader, binary and ascii (several `solid` blocks in one file allowed).
//! The triangle soup is welded on exact coordinates.

use super::{check_count, check_finite, Bin, Raw};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::Point3;
use crate::planner::geometry::mesh::TriMesh;
use std::path::Path;

pub(crate) fn read(path: &Path, bytes: &[u8]) -> Result<Raw> {
    let binary_size_matches = bytes.len() >= 84 && {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        84 + 50 * n == bytes.len() as u64
    };
    let looks_ascii = bytes.starts_with(b"solid")
        && bytes[..bytes.len().min(1024)]
            .iter()
            .all(|&b| b == b'\n' || b == b'\r' || b == b'\t' || (32..127).contains(&b));
    let mut mesh = if looks_ascii && !binary_size_matches {
        read_ascii(path, bytes)?
    } else {
        read_binary(path, bytes)?
    };
    mesh.weld();
    Ok(Raw {
        cloud: PointCloud::from_points(mesh.vertices),
        triangles: Some(mesh.triangles),
        notes: Vec::new(),
    })
}

fn read_binary(path: &Path, bytes: &[u8]) -> Result<TriMesh> {
    let mut b = Bin::new(path, bytes, 0);
    b.take(80, "STL header")?;
    let n = u32::from_le_bytes(b.array::<4>("triangle count")?);
    let count = check_count(
        path,
        Location::Byte(80),
        "triangles",
        n as u64,
        50,
        b.remaining() as u64,
    )?;
    // Extra bytes after the triangles are tolerated (some exporters pad);
    // fewer were refused by check_count.
    let mut m = TriMesh::default();
    m.vertices.reserve(count * 3);
    m.triangles.reserve(count);
    for t in 0..count {
        let rec = b.take(50, "triangle record")?;
        let f = |k: usize| f32::from_le_bytes([rec[k], rec[k + 1], rec[k + 2], rec[k + 3]]) as f64;
        for v in 0..3 {
            let o = 12 + 12 * v;
            let p = [f(o), f(o + 4), f(o + 8)];
            check_finite(path, Location::Byte((84 + 50 * t + o) as u64), t * 3 + v, p)?;
            m.vertices.push(Point3::new(p[0], p[1], p[2]));
        }
        let base = (t * 3) as u32;
        m.triangles.push([base, base + 1, base + 2]);
    }
    Ok(m)
}

fn read_ascii(path: &Path, bytes: &[u8]) -> Result<TriMesh> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        Error::parse(
            path,
            Location::Byte(e.valid_up_to() as u64),
            "ascii STL is not text",
        )
    })?;
    let mut m = TriMesh::default();
    let mut in_facet = false;
    let mut facet_verts = 0usize;
    let mut facet_line = 0usize;
    let mut solids = 0usize;
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        let err = |msg: String| Error::parse(path, Location::Line(ln), msg);
        let mut tok = line.split_whitespace();
        match tok.next() {
            None => {}
            Some("solid") => solids += 1,
            Some("endsolid") | Some("outer") | Some("endloop") => {}
            Some("facet") => {
                if in_facet {
                    return Err(err("`facet` inside a facet (missing `endfacet`)".into()));
                }
                in_facet = true;
                facet_verts = 0;
                facet_line = ln;
            }
            Some("vertex") => {
                if !in_facet {
                    return Err(err("`vertex` outside a facet".into()));
                }
                let mut p = [0.0; 3];
                for c in &mut p {
                    let t = tok
                        .next()
                        .ok_or_else(|| err("vertex needs 3 coordinates".into()))?;
                    *c = t
                        .parse()
                        .map_err(|_| err(format!("`{t}` is not a number")))?;
                }
                check_finite(path, Location::Line(ln), m.vertices.len(), p)?;
                m.vertices.push(Point3::new(p[0], p[1], p[2]));
                facet_verts += 1;
            }
            Some("endfacet") => {
                if !in_facet {
                    return Err(err("`endfacet` without `facet`".into()));
                }
                if facet_verts < 3 {
                    return Err(Error::parse(
                        path,
                        Location::Line(facet_line),
                        format!("facet has {facet_verts} vertices, needs 3"),
                    ));
                }
                // Polygons with more than 3 vertices: fan.
                let base = (m.vertices.len() - facet_verts) as u32;
                for j in 1..facet_verts as u32 - 1 {
                    m.triangles.push([base, base + j, base + j + 1]);
                }
                in_facet = false;
            }
            Some(other) => return Err(err(format!("unexpected `{other}` in ascii STL"))),
        }
    }
    if in_facet {
        return Err(Error::parse(
            path,
            Location::Line(facet_line),
            "file ends inside a facet (truncated)",
        ));
    }
    if solids == 0 {
        return Err(Error::parse(
            path,
            Location::Line(1),
            "ascii STL has no `solid` line",
        ));
    }
    Ok(m)
}
