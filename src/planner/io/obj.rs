//! OBJ reader: vertices (`v x y z [w]`) and faces (`f a b c ...`, each
//! corner `i`, `i/t`, `i//n` or `i/t/n`, negative indices counting back
//! from the last vertex so far), polygons split into fans; normals,
//! texture coordinates, groups, materials, lines and points ignored. All
//! objects in the file are one mesh. Every error names its line.

use super::Raw;
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::Point3;
use std::path::Path;

/// The vertex index of one face corner (`i`, `i/t`, `i//n`, `i/t/n`),
/// 0-based, given `nv` vertices so far.
fn corner(path: &Path, line: usize, tok: &str, nv: usize) -> Result<u32> {
    let at = Location::Line(line);
    let first = tok.split('/').next().unwrap_or("");
    let i: i64 = first.parse().map_err(|_| {
        Error::parse(
            path,
            at,
            format!("OBJ face corner `{tok}`: `{first}` is not a vertex index"),
        )
    })?;
    let idx = if i > 0 {
        i - 1
    } else if i < 0 {
        nv as i64 + i
    } else {
        -1
    };
    if idx < 0 || idx >= nv as i64 {
        return Err(Error::parse(
            path,
            at,
            format!("OBJ face corner `{tok}` names vertex {i}, but {nv} vertices come before it"),
        ));
    }
    u32::try_from(idx).map_err(|_| {
        Error::parse(
            path,
            Location::Line(line),
            "OBJ: more than 4 billion vertices",
        )
    })
}

pub(crate) fn read(path: &Path, bytes: &[u8]) -> Result<Raw> {
    let mut cloud = PointCloud::default();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let mut ignored = 0usize;
    for (k, raw_line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = k + 1;
        let text = std::str::from_utf8(raw_line).map_err(|_| {
            Error::parse(
                path,
                Location::Line(line),
                "OBJ: the line is not text (UTF-8)",
            )
        })?;
        let text = text.split('#').next().unwrap_or("").trim();
        let mut toks = text.split_whitespace();
        let Some(key) = toks.next() else {
            continue;
        };
        match key {
            "v" => {
                let mut p = [0.0f64; 3];
                for (a, v) in p.iter_mut().enumerate() {
                    let t = toks.next().ok_or_else(|| {
                        Error::parse(
                            path,
                            Location::Line(line),
                            format!("OBJ vertex has {a} coordinates, 3 are needed"),
                        )
                    })?;
                    *v = t.parse().map_err(|_| {
                        Error::parse(
                            path,
                            Location::Line(line),
                            format!("OBJ vertex coordinate `{t}` is not a number"),
                        )
                    })?;
                }
                super::check_finite(path, Location::Line(line), cloud.points.len(), p)?;
                cloud.points.push(Point3::new(p[0], p[1], p[2]));
            }
            "f" => {
                let nv = cloud.points.len();
                let c: Vec<u32> = toks
                    .map(|t| corner(path, line, t, nv))
                    .collect::<Result<_>>()?;
                if c.len() < 3 {
                    return Err(Error::parse(
                        path,
                        Location::Line(line),
                        format!("OBJ face has {} corners, 3 or more are needed", c.len()),
                    ));
                }
                for w in 1..c.len() - 1 {
                    tris.push([c[0], c[w], c[w + 1]]);
                }
            }
            "vn" | "vt" | "vp" | "o" | "g" | "s" | "usemtl" | "mtllib" | "l" | "p" => {}
            _ => ignored += 1,
        }
    }
    let mut notes = Vec::new();
    if ignored > 0 {
        notes.push(format!(
            "OBJ: {ignored} line(s) with statements deburr does not read were skipped"
        ));
    }
    Ok(Raw {
        cloud,
        triangles: Some(tris),
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_str(s: &str) -> Result<Raw> {
        read(Path::new("t.obj"), s.as_bytes())
    }

    #[test]
    fn faces_of_every_corner_form_and_polygons_as_fans() {
        let r = read_str(
            "# a quad and a triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -4//1 -3//1 -1//1\n",
        )
        .unwrap();
        assert_eq!(r.cloud.len(), 4);
        assert_eq!(r.triangles.unwrap(), vec![[0, 1, 2], [0, 2, 3], [0, 1, 3]]);
    }

    #[test]
    fn every_error_names_its_line() {
        for (text, line, what) in [
            ("v 0 0 0\nv 1 0\n", 2, "2 coordinates"),
            ("v 0 0 0\nv 1 x 0\n", 2, "`x` is not a number"),
            (
                "v 0 0 0\nv 1 1 0\nv 0 1 0\n\nf 1 2 4\n",
                5,
                "names vertex 4",
            ),
            ("v 0 0 0\nv 1 1 0\nf 1 2\n", 3, "2 corners"),
            ("v 0 0 0\nf 0 1 1\n", 2, "names vertex 0"),
            (
                "v 0 0 0\nv 1 1 0\nv 2 2 2\nf 1 2 -4\n",
                4,
                "names vertex -4",
            ),
            ("v 0 0 nan\n", 1, "finite"),
            ("v 0 0 0\nf a b c\n", 2, "not a vertex index"),
        ] {
            let e = read_str(text).unwrap_err().to_string();
            assert!(
                e.contains(&format!("line {line}")) && e.contains(what),
                "{text:?}: {e}"
            );
        }
        let bad = read(Path::new("t.obj"), b"v 0 0 0\n\xff\xfe\n").unwrap_err();
        assert!(bad.to_string().contains("line 2"), "{bad}");
    }
}
