//! The PLY header: its elements, their properties and types, the encoding,
//! and the vertex record's layout a streamed reader needs; and the decoding
//! of one binary value.

use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::math::Point3;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    pub(crate) fn parse(s: &str) -> Option<Ty> {
        Some(match s {
            "char" | "int8" => Ty::I8,
            "uchar" | "uint8" => Ty::U8,
            "short" | "int16" => Ty::I16,
            "ushort" | "uint16" => Ty::U16,
            "int" | "int32" => Ty::I32,
            "uint" | "uint32" => Ty::U32,
            "float" | "float32" => Ty::F32,
            "double" | "float64" => Ty::F64,
            _ => return None,
        })
    }
    pub(crate) fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }
    pub(crate) fn is_int(self) -> bool {
        !matches!(self, Ty::F32 | Ty::F64)
    }
}

#[derive(Debug, Clone)]
pub(crate) enum Prop {
    Scalar(Ty, String),
    List(Ty, Ty, String),
}

#[derive(Debug, Clone)]
pub(crate) struct Element {
    pub(crate) name: String,
    pub(crate) count: u64,
    pub(crate) props: Vec<Prop>,
}

impl Element {
    pub(crate) fn min_record_bytes(&self) -> u64 {
        self.props
            .iter()
            .map(|p| match p {
                Prop::Scalar(t, _) => t.size() as u64,
                Prop::List(c, _, _) => c.size() as u64,
            })
            .sum::<u64>()
            .max(1)
    }
    pub(crate) fn index_of(&self, names: &[&str]) -> Option<usize> {
        self.props.iter().position(|p| match p {
            Prop::Scalar(_, n) => names.contains(&n.as_str()),
            Prop::List(..) => false,
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Enc {
    Ascii,
    Le,
    Be,
}

pub(crate) struct Header {
    pub(crate) enc: Enc,
    pub(crate) elements: Vec<Element>,
    pub(crate) body: usize,
    /// `comment viewpoint <view> <x> <y> <z>` lines (deburr's own).
    pub(crate) viewpoints: Vec<(u32, Point3)>,
}

pub(crate) fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let perr = |line: usize, msg: String| Error::parse(path, Location::Line(line), msg);
    if !bytes.starts_with(b"ply") {
        return Err(perr(1, "not a PLY file (no `ply` magic)".into()));
    }
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut enc = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut viewpoints = Vec::new();
    loop {
        let Some(nl) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(perr(line_no + 1, "header has no `end_header` line".into()));
        };
        line_no += 1;
        let raw = &bytes[pos..pos + nl];
        pos += nl + 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| perr(line_no, "header line is not text".into()))?
            .trim_end_matches('\r');
        let tok: Vec<&str> = line.split_whitespace().collect();
        match tok.first().copied() {
            Some("comment") if tok.get(1) == Some(&"viewpoint") => {
                let nums: Vec<f64> = tok[2..].iter().filter_map(|t| t.parse().ok()).collect();
                if tok.len() != 6
                    || nums.len() != 4
                    || !nums.iter().all(|v| v.is_finite())
                    || nums[0] < 0.0
                    || nums[0].fract() != 0.0
                {
                    return Err(perr(line_no, format!("`{line}`: a viewpoint comment is `comment viewpoint <view> <x> <y> <z>`")));
                }
                viewpoints.push((nums[0] as u32, Point3::new(nums[1], nums[2], nums[3])));
            }
            None | Some("ply") | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                enc = Some(match tok.get(1).copied() {
                    Some("ascii") => Enc::Ascii,
                    Some("binary_little_endian") => Enc::Le,
                    Some("binary_big_endian") => Enc::Be,
                    other => return Err(perr(line_no, format!("unknown PLY format {other:?}"))),
                })
            }
            Some("element") => {
                let (Some(name), Some(count)) = (tok.get(1), tok.get(2)) else {
                    return Err(perr(
                        line_no,
                        "element line needs a name and a count".into(),
                    ));
                };
                let count: u64 = count.parse().map_err(|_| {
                    perr(line_no, format!("element count `{count}` is not a number"))
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(perr(line_no, "property before any element".into()));
                };
                let ty = |s: Option<&&str>| {
                    s.and_then(|s| Ty::parse(s))
                        .ok_or_else(|| perr(line_no, format!("unknown property type in `{line}`")))
                };
                if tok.get(1) == Some(&"list") {
                    let (c, i) = (ty(tok.get(2))?, ty(tok.get(3))?);
                    if !c.is_int() {
                        return Err(perr(line_no, "list count type must be an integer".into()));
                    }
                    let name = tok
                        .get(4)
                        .ok_or_else(|| perr(line_no, "list property has no name".into()))?;
                    el.props.push(Prop::List(c, i, name.to_string()));
                } else {
                    let t = ty(tok.get(1))?;
                    let name = tok
                        .get(2)
                        .ok_or_else(|| perr(line_no, "property has no name".into()))?;
                    el.props.push(Prop::Scalar(t, name.to_string()));
                }
            }
            Some("end_header") => break,
            Some(other) => return Err(perr(line_no, format!("unknown header keyword `{other}`"))),
        }
    }
    let enc = enc.ok_or_else(|| perr(line_no, "header has no `format` line".into()))?;
    Ok(Header {
        enc,
        elements,
        body: pos,
        viewpoints,
    })
}

/// One scalar value of type `t` at the start of `b` (`b` long enough).
pub(crate) fn value(t: Ty, b: &[u8], be: bool) -> f64 {
    macro_rules! rd {
        ($ty:ty, $n:expr) => {{
            let mut a = [0u8; $n];
            a.copy_from_slice(&b[..$n]);
            (if be {
                <$ty>::from_be_bytes(a)
            } else {
                <$ty>::from_le_bytes(a)
            }) as f64
        }};
    }
    match t {
        Ty::I8 => b[0] as i8 as f64,
        Ty::U8 => b[0] as f64,
        Ty::I16 => rd!(i16, 2),
        Ty::U16 => rd!(u16, 2),
        Ty::I32 => rd!(i32, 4),
        Ty::U32 => rd!(u32, 4),
        Ty::F32 => rd!(f32, 4),
        Ty::F64 => rd!(f64, 8),
    }
}

/// A binary PLY whose first element is its vertices, of fixed-size
/// records (scalar properties only): what a chunked reader needs. Other
/// elements may follow (they are not read).
#[derive(Debug, Clone)]
pub(crate) struct VertexLayout {
    pub count: u64,
    /// Byte offset of the first record, and each record's size.
    pub body: u64,
    pub record: usize,
    be: bool,
    xyz: [(usize, Ty); 3],
    normal: Option<[(usize, Ty); 3]>,
    view: Option<(usize, Ty)>,
    pub viewpoints: Vec<(u32, Point3)>,
}

impl VertexLayout {
    pub fn has_normals(&self) -> bool {
        self.normal.is_some()
    }
    /// A record's point, normal and view.
    pub fn decode(&self, r: &[u8]) -> ([f64; 3], Option<[f64; 3]>, Option<u32>) {
        let v = |(o, t): (usize, Ty)| value(t, &r[o..], self.be);
        let p = self.xyz.map(v);
        let n = self.normal.map(|n| n.map(v));
        let view = self.view.map(|x| v(x).max(0.0) as u32);
        (p, n, view)
    }
}

/// The vertex layout of a binary PLY from its first bytes (which must hold
/// the header); `None` for ascii, or vertices with list properties or not
/// first.
pub(crate) fn vertex_layout(path: &Path, head: &[u8]) -> Result<Option<VertexLayout>> {
    let h = parse_header(path, head)?;
    if h.enc == Enc::Ascii {
        return Ok(None);
    }
    let Some(el) = h.elements.first().filter(|e| e.name == "vertex") else {
        return Ok(None);
    };
    let mut offs = Vec::with_capacity(el.props.len());
    let mut o = 0usize;
    for p in &el.props {
        match p {
            Prop::Scalar(t, _) => {
                offs.push((o, *t));
                o += t.size();
            }
            Prop::List(..) => return Ok(None),
        }
    }
    let at = |names: &[&str]| el.index_of(names).map(|i| offs[i]);
    let (Some(x), Some(y), Some(z)) = (at(&["x"]), at(&["y"]), at(&["z"])) else {
        return Err(Error::parse(
            path,
            Location::File,
            "vertex element lacks x, y or z",
        ));
    };
    let normal = match (
        at(&["nx", "normal_x"]),
        at(&["ny", "normal_y"]),
        at(&["nz", "normal_z"]),
    ) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    Ok(Some(VertexLayout {
        count: el.count,
        body: h.body as u64,
        record: o,
        be: h.enc == Enc::Be,
        xyz: [x, y, z],
        normal,
        view: at(&["view"]),
        viewpoints: h.viewpoints,
    }))
}
