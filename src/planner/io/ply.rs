//! PLY reader: ascii, binary little- and big-endian. Reads vertex x,y,z
//! (float or double), optional nx,ny,nz, red,green,blue and view; faces as
//! lists of any index type (polygons fan-triangulated). Other elements and
//! properties are skipped.

use super::{check_count, check_finite, Bin, Raw};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Point3, Vec3};
use std::path::Path;

/// Source of property values, ascii or binary.
trait Values {
    fn scalar(&mut self, t: Ty) -> Result<f64>;
    /// Called at the end of each element instance (ascii: one per line).
    fn end_record(&mut self) -> Result<()>;
    fn location(&self) -> Location;
    /// Called before each element instance (ascii: moves to the next line).
    fn begin_record(&mut self, line_offset: usize) -> Result<()>;
    fn err(&self, msg: String) -> Error;
}

use super::ply_header::{parse_header, value, Element, Enc, Header, Prop, Ty};
pub(crate) use super::ply_header::{vertex_layout, VertexLayout};

struct BinValues<'a> {
    bin: Bin<'a>,
    be: bool,
}

impl Values for BinValues<'_> {
    fn scalar(&mut self, t: Ty) -> Result<f64> {
        let b = self.bin.take(t.size(), "property value")?;
        Ok(value(t, b, self.be))
    }
    fn end_record(&mut self) -> Result<()> {
        Ok(())
    }
    fn location(&self) -> Location {
        Location::Byte(self.bin.pos as u64)
    }
    fn begin_record(&mut self, _: usize) -> Result<()> {
        Ok(())
    }
    fn err(&self, msg: String) -> Error {
        self.bin.err(msg)
    }
}

struct AsciiValues<'a> {
    path: &'a Path,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    line_no: usize,
    tokens: std::str::SplitWhitespace<'a>,
}

impl<'a> AsciiValues<'a> {
    fn next_line(&mut self) -> Result<()> {
        loop {
            let Some((i, l)) = self.lines.next() else {
                return Err(Error::parse(
                    self.path,
                    Location::Line(self.line_no + 1),
                    "file ends before all elements in the header were read",
                ));
            };
            self.line_no = i;
            if !l.trim().is_empty() {
                self.tokens = l.split_whitespace();
                return Ok(());
            }
        }
    }
}

impl Values for AsciiValues<'_> {
    fn scalar(&mut self, t: Ty) -> Result<f64> {
        let tok = match self.tokens.next() {
            Some(t) => t,
            None => {
                return Err(Error::parse(
                    self.path,
                    self.location(),
                    "line has fewer values than the header's properties",
                ))
            }
        };
        let v: f64 = tok.parse().map_err(|_| {
            Error::parse(
                self.path,
                self.location(),
                format!("`{tok}` is not a number"),
            )
        })?;
        if t.is_int() && v.fract() != 0.0 {
            return Err(Error::parse(
                self.path,
                self.location(),
                format!("`{tok}` is not an integer"),
            ));
        }
        Ok(v)
    }
    fn end_record(&mut self) -> Result<()> {
        if self.tokens.next().is_some() {
            return Err(Error::parse(
                self.path,
                self.location(),
                "line has more values than the header's properties",
            ));
        }
        Ok(())
    }
    fn location(&self) -> Location {
        Location::Line(self.line_no + 1)
    }
    fn begin_record(&mut self, line_offset: usize) -> Result<()> {
        self.next_line()?;
        self.line_no += line_offset;
        Ok(())
    }
    fn err(&self, msg: String) -> Error {
        Error::parse(self.path, self.location(), msg)
    }
}

pub(crate) fn read(path: &Path, bytes: &[u8]) -> Result<Raw> {
    let h = parse_header(path, bytes)?;
    let available = (bytes.len() - h.body) as u64;
    // Ascii needs at least 2 bytes per record (a value and a newline).
    for el in &h.elements {
        let min = if h.enc == Enc::Ascii {
            2
        } else {
            el.min_record_bytes()
        };
        check_count(
            path,
            Location::Byte(h.body as u64),
            &format!("`{}` records", el.name),
            el.count,
            min,
            available,
        )?;
    }
    match h.enc {
        Enc::Ascii => {
            let text = std::str::from_utf8(&bytes[h.body..]).map_err(|e| {
                Error::parse(
                    path,
                    Location::Byte((h.body + e.valid_up_to()) as u64),
                    "ascii PLY body is not text",
                )
            })?;
            let header_lines = bytes[..h.body].iter().filter(|&&b| b == b'\n').count();
            let lines = text.lines().enumerate();
            let mut v = AsciiValues {
                path,
                lines,
                line_no: 0,
                tokens: "".split_whitespace(),
            };
            read_body(path, &h, &mut v, header_lines)
        }
        Enc::Le | Enc::Be => {
            let mut v = BinValues {
                bin: Bin::new(path, bytes, h.body),
                be: h.enc == Enc::Be,
            };
            read_body(path, &h, &mut v, 0)
        }
    }
}

fn read_body<V: Values>(path: &Path, h: &Header, v: &mut V, line_offset: usize) -> Result<Raw> {
    let mut cloud = PointCloud::default();
    let mut triangles: Option<Vec<[u32; 3]>> = None;
    let mut notes = Vec::new();
    let mut nverts: Option<usize> = None;
    for el in &h.elements {
        let count = el.count as usize;
        match el.name.as_str() {
            "vertex" => {
                cloud = read_vertices(path, h, el, v, line_offset)?;
                nverts = Some(count);
            }
            "face" => triangles = Some(read_faces(path, el, nverts, v, line_offset)?),
            other => {
                skip_element(el, v, line_offset)?;
                if count > 0 {
                    notes.push(format!("skipped element `{other}` ({count} records)"));
                }
            }
        }
    }
    Ok(Raw {
        cloud,
        triangles,
        notes,
    })
}

/// The vertex element: x, y, z, and normals, colours and the view index
/// where it has them.
fn read_vertices<V: Values>(
    path: &Path,
    h: &Header,
    el: &Element,
    v: &mut V,
    line_offset: usize,
) -> Result<PointCloud> {
    let count = el.count as usize;
    let mut cloud = PointCloud::default();
    let xyz = [
        el.index_of(&["x"]),
        el.index_of(&["y"]),
        el.index_of(&["z"]),
    ];
    let [Some(ix), Some(iy), Some(iz)] = xyz else {
        return Err(Error::parse(
            path,
            Location::File,
            "vertex element lacks x, y or z",
        ));
    };
    let nrm = [
        el.index_of(&["nx", "normal_x"]),
        el.index_of(&["ny", "normal_y"]),
        el.index_of(&["nz", "normal_z"]),
    ];
    let rgb = [
        el.index_of(&["red", "r", "diffuse_red"]),
        el.index_of(&["green", "g", "diffuse_green"]),
        el.index_of(&["blue", "b", "diffuse_blue"]),
    ];
    let iview = el.index_of(&["view"]);
    let has_n = nrm.iter().all(Option::is_some);
    let has_c = rgb.iter().all(Option::is_some);
    cloud.points.reserve(count);
    let mut normals = Vec::with_capacity(if has_n { count } else { 0 });
    let mut colors = Vec::with_capacity(if has_c { count } else { 0 });
    let mut views = Vec::with_capacity(if iview.is_some() { count } else { 0 });
    let mut vals = vec![0.0f64; el.props.len()];
    for i in 0..count {
        v.begin_record(line_offset)?;
        let at = v.location();
        for (k, p) in el.props.iter().enumerate() {
            vals[k] = match p {
                Prop::Scalar(t, _) => v.scalar(*t)?,
                Prop::List(c, t, _) => {
                    skip_list(v, *c, *t)?;
                    0.0
                }
            };
        }
        v.end_record()?;
        let p = [vals[ix], vals[iy], vals[iz]];
        check_finite(path, at, i, p)?;
        cloud.points.push(Point3::new(p[0], p[1], p[2]));
        if has_n {
            let n = Vec3::new(
                vals[nrm[0].unwrap_or(0)],
                vals[nrm[1].unwrap_or(0)],
                vals[nrm[2].unwrap_or(0)],
            );
            normals.push(n.try_normalize(0.0).unwrap_or_else(Vec3::zeros));
        }
        if has_c {
            let c = |k: Option<usize>| vals[k.unwrap_or(0)].clamp(0.0, 255.0) as u8;
            colors.push([c(rgb[0]), c(rgb[1]), c(rgb[2])]);
        }
        if let Some(k) = iview {
            views.push(vals[k].max(0.0) as u32);
        }
    }
    cloud.normals = has_n.then_some(normals);
    cloud.colors = has_c.then_some(colors);
    cloud.views = iview.map(|_| views);
    cloud.viewpoints = h.viewpoints.clone();
    Ok(cloud)
}

/// The face element's triangles (polygons fanned), every index checked
/// against the `nverts` vertices read before it.
fn read_faces<V: Values>(
    path: &Path,
    el: &Element,
    nverts: Option<usize>,
    v: &mut V,
    line_offset: usize,
) -> Result<Vec<[u32; 3]>> {
    let count = el.count as usize;
    let li = el.props.iter().position(
        |p| matches!(p, Prop::List(_, _, n) if n == "vertex_indices" || n == "vertex_index"),
    );
    let Some(li) = li else {
        return Err(Error::parse(
            path,
            Location::File,
            "face element has no vertex_indices list",
        ));
    };
    let Some(nv) = nverts else {
        return Err(Error::parse(
            path,
            Location::File,
            "face element comes before the vertex element",
        ));
    };
    let mut tris = Vec::with_capacity(count);
    let mut idx = Vec::new();
    for f in 0..count {
        v.begin_record(line_offset)?;
        let at = v.location();
        for (k, p) in el.props.iter().enumerate() {
            match p {
                Prop::Scalar(t, _) => {
                    v.scalar(*t)?;
                }
                Prop::List(c, t, _) if k == li => {
                    let n = v.scalar(*c)?;
                    if !(0.0..=1024.0).contains(&n) {
                        return Err(Error::parse(path, at, format!("face {f} has {n} vertices")));
                    }
                    idx.clear();
                    for _ in 0..n as usize {
                        let i = v.scalar(*t)?;
                        if !(i >= 0.0 && (i as usize) < nv) {
                            return Err(Error::parse(
                                path,
                                at,
                                format!("face {f} indexes vertex {i} but there are {nv} vertices"),
                            ));
                        }
                        idx.push(i as u32);
                    }
                    for j in 1..idx.len().saturating_sub(1) {
                        tris.push([idx[0], idx[j], idx[j + 1]]);
                    }
                }
                Prop::List(c, t, _) => skip_list(v, *c, *t)?,
            }
        }
        v.end_record()?;
    }
    Ok(tris)
}

/// Reads past an element deburr does not use.
fn skip_element<V: Values>(el: &Element, v: &mut V, line_offset: usize) -> Result<()> {
    let count = el.count as usize;
    for _ in 0..count {
        v.begin_record(line_offset)?;
        for p in &el.props {
            match p {
                Prop::Scalar(t, _) => {
                    v.scalar(*t)?;
                }
                Prop::List(c, t, _) => skip_list(v, *c, *t)?,
            }
        }
        v.end_record()?;
    }
    Ok(())
}

fn skip_list<V: Values>(v: &mut V, c: Ty, t: Ty) -> Result<()> {
    let n = v.scalar(c)?;
    if !(0.0..=1e7).contains(&n) {
        return Err(v.err(format!("list length {n} out of range")));
    }
    for _ in 0..n as usize {
        v.scalar(t)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same vertices and faces in ascii, little- and big-endian with
    /// mixed types (double/float coordinates, uchar/ushort/int lists).
    #[test]
    fn encodings_and_types_agree() {
        let verts = [
            [1.5f64, -2.25, 3.0],
            [4.0, 5.5, -6.75],
            [0.125, 8.0, 9.5],
            [10.0, 11.0, 12.0],
        ];
        let faces: [&[u32]; 2] = [&[0, 1, 2], &[0, 2, 3, 1]];
        let head = |fmt: &str, xt: &str, ct: &str, it: &str| {
            format!(
                "ply\nformat {fmt} 1.0\ncomment test\nelement vertex 4\nproperty {xt} x\nproperty {xt} y\nproperty {xt} z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 2\nproperty list {ct} {it} vertex_indices\nelement extra 1\nproperty list uchar float junk\nend_header\n"
            )
        };
        let mut ascii = head("ascii", "double", "uchar", "int");
        for v in &verts {
            ascii += &format!("{} {} {} 10 20 30\n", v[0], v[1], v[2]);
        }
        for f in faces {
            ascii += &format!(
                "{} {}\n",
                f.len(),
                f.iter()
                    .map(|i| i.to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
        ascii += "2 0.5 0.25\n";
        let bin = |be: bool| {
            let mut b = head(
                if be {
                    "binary_big_endian"
                } else {
                    "binary_little_endian"
                },
                "float",
                "ushort",
                "uint",
            )
            .into_bytes();
            for v in &verts {
                for c in v {
                    let x = *c as f32;
                    b.extend_from_slice(&if be { x.to_be_bytes() } else { x.to_le_bytes() });
                }
                b.extend_from_slice(&[10, 20, 30]);
            }
            for f in faces {
                let n = f.len() as u16;
                b.extend_from_slice(&if be { n.to_be_bytes() } else { n.to_le_bytes() });
                for &i in f {
                    b.extend_from_slice(&if be { i.to_be_bytes() } else { i.to_le_bytes() });
                }
            }
            b.push(2);
            for x in [0.5f32, 0.25] {
                b.extend_from_slice(&if be { x.to_be_bytes() } else { x.to_le_bytes() });
            }
            b
        };
        let p = Path::new("t.ply");
        let results = [
            read(p, ascii.as_bytes()).unwrap(),
            read(p, &bin(false)).unwrap(),
            read(p, &bin(true)).unwrap(),
        ];
        for r in &results {
            assert_eq!(r.cloud.len(), 4);
            for (a, v) in r.cloud.points.iter().zip(&verts) {
                assert_eq!([a.x, a.y, a.z], *v);
            }
            assert_eq!(r.cloud.colors.as_ref().unwrap()[2], [10, 20, 30]);
            assert_eq!(
                r.triangles.as_ref().unwrap(),
                &vec![[0, 1, 2], [0, 2, 3], [0, 3, 1]]
            );
            assert!(r.notes.iter().any(|n| n.contains("extra")));
        }
    }
}
