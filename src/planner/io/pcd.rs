//! PCD reader (PCL's format), DATA ascii and binary. Fields x y z, optional
//! normal_x normal_y normal_z and rgb (packed float); others skipped. Points
//! whose x, y and z are all NaN are PCL's "no return" markers in organised
//! clouds: they are dropped and counted in the notes. Any other non-finite
//! coordinate is an error. A binary PCD too large to hold is streamed
//! through [`record_layout`] (`io/stream.rs`).

use super::{check_count, Bin, Raw};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Point3, Vec3};
use std::path::Path;

struct Field {
    name: String,
    size: usize,
    ty: u8,
    count: usize,
    offset: usize,
}

/// What a PCD header says: the fields, the point count, the sensor
/// position, binary or ascii data, and where the data starts (byte, and the
/// header's last line).
struct Header {
    fields: Vec<Field>,
    n: u64,
    viewpoint: Option<Point3>,
    binary: bool,
    pos: usize,
    line_no: usize,
}

pub(crate) fn read(path: &Path, bytes: &[u8]) -> Result<Raw> {
    let Header {
        fields,
        n,
        viewpoint,
        binary,
        pos,
        line_no,
    } = header(path, bytes)?;
    let herr = |msg: String| Error::parse(path, Location::Line(line_no), msg);
    let find = |n: &str| fields.iter().position(|f| f.name == n);
    let (Some(ix), Some(iy), Some(iz)) = (find("x"), find("y"), find("z")) else {
        return Err(herr("FIELDS lack x, y or z".into()));
    };
    let inrm = [find("normal_x"), find("normal_y"), find("normal_z")];
    let has_n = inrm.iter().all(Option::is_some);
    let irgb = find("rgb").or_else(|| find("rgba"));
    let record: usize = fields.iter().map(|f| f.size * f.count).sum();
    let available = (bytes.len() - pos) as u64;
    let count = check_count(
        path,
        Location::Byte(pos as u64),
        "points",
        n,
        if binary { record as u64 } else { 2 },
        available,
    )?;
    let mut c = Collector {
        path,
        xyz: [ix, iy, iz],
        normals_at: has_n.then_some(inrm),
        rgb_at: irgb,
        cloud: PointCloud::default(),
        normals: Vec::with_capacity(if has_n { count } else { 0 }),
        colors: Vec::with_capacity(if irgb.is_some() { count } else { 0 }),
        dropped: 0,
    };
    c.cloud.points.reserve(count);
    if binary {
        read_binary(&mut c, bytes, pos, &fields, record, count)?;
    } else {
        read_ascii(&mut c, bytes, pos, line_no, &fields, count)?;
    }
    let Collector {
        mut cloud,
        normals,
        colors,
        dropped,
        ..
    } = c;
    cloud.normals = has_n.then_some(normals);
    cloud.colors = irgb.map(|_| colors);
    cloud.viewpoints = viewpoint.map(|p| (0, p)).into_iter().collect();
    let mut notes = Vec::new();
    if dropped > 0 {
        notes.push(format!("dropped {dropped} invalid (NaN) points"));
    }
    Ok(Raw {
        cloud,
        triangles: None,
        notes,
    })
}

/// Where a binary PCD's values lie, for the streamed reader: the record
/// count and size, the body's offset, and each wanted field's offset,
/// TYPE and SIZE (the first element of a multi-count field).
pub(crate) struct RecordLayout {
    pub count: u64,
    pub body: u64,
    pub record: usize,
    xyz: [(usize, u8, usize); 3],
    normal: Option<[(usize, u8, usize); 3]>,
    pub viewpoint: Option<Point3>,
}

impl RecordLayout {
    pub fn has_normals(&self) -> bool {
        self.normal.is_some()
    }

    /// One record's point and normal (`None` where a normal is not
    /// finite, as the whole reader zeroes it).
    pub fn decode(&self, r: &[u8]) -> ([f64; 3], Option<[f64; 3]>) {
        let v = |(o, ty, size): (usize, u8, usize)| decode(ty, &r[o..o + size]);
        let n = self
            .normal
            .map(|n| n.map(v))
            .filter(|n| n.iter().all(|c| c.is_finite()));
        (self.xyz.map(v), n)
    }
}

/// The record layout of a binary PCD whose header lies in `head`; `None`
/// for ascii data (read whole).
pub(crate) fn record_layout(path: &Path, head: &[u8]) -> Result<Option<RecordLayout>> {
    let h = header(path, head)?;
    if !h.binary {
        return Ok(None);
    }
    let find = |n: &str| {
        h.fields
            .iter()
            .find(|f| f.name == n)
            .map(|f| (f.offset, f.ty, f.size))
    };
    let (Some(x), Some(y), Some(z)) = (find("x"), find("y"), find("z")) else {
        return Err(Error::parse(
            path,
            Location::Line(h.line_no),
            "FIELDS lack x, y or z",
        ));
    };
    let normal = match (find("normal_x"), find("normal_y"), find("normal_z")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    Ok(Some(RecordLayout {
        count: h.n,
        body: h.pos as u64,
        record: h.fields.iter().map(|f| f.size * f.count).sum(),
        xyz: [x, y, z],
        normal,
        viewpoint: h.viewpoint,
    }))
}

/// Reads and checks the header, up to and including its DATA line.
fn header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let HeaderKeys {
        names,
        sizes,
        types,
        mut counts,
        points,
        width,
        height,
        viewpoint,
        binary,
        pos,
        line_no,
    } = header_keys(path, bytes)?;
    let herr = |msg: String| Error::parse(path, Location::Line(line_no), msg);
    if counts.is_empty() {
        counts = vec![1; names.len()];
    }
    if names.is_empty()
        || sizes.len() != names.len()
        || types.len() != names.len()
        || counts.len() != names.len()
    {
        return Err(herr(format!(
            "FIELDS ({}), SIZE ({}), TYPE ({}) and COUNT ({}) do not match",
            names.len(),
            sizes.len(),
            types.len(),
            counts.len()
        )));
    }
    let n = match (points, width, height) {
        (Some(p), Some(w), Some(h)) if w.saturating_mul(h) != p => {
            return Err(herr(format!(
                "WIDTH x HEIGHT = {w} x {h} does not match POINTS {p}"
            )))
        }
        (Some(p), _, _) => p,
        (None, Some(w), Some(h)) => w.saturating_mul(h),
        _ => {
            return Err(herr(
                "header has neither POINTS nor WIDTH and HEIGHT".into(),
            ))
        }
    };
    let fields = layout(&names, &sizes, &types, &counts, &herr)?;
    Ok(Header {
        fields,
        n,
        viewpoint,
        binary,
        pos,
        line_no,
    })
}

/// The header's keyword lines as read, up to its DATA line (where the data
/// starts: byte `pos`, after line `line_no`).
struct HeaderKeys {
    names: Vec<String>,
    sizes: Vec<u64>,
    types: Vec<u8>,
    counts: Vec<u64>,
    points: Option<u64>,
    width: Option<u64>,
    height: Option<u64>,
    viewpoint: Option<Point3>,
    binary: bool,
    pos: usize,
    line_no: usize,
}

fn header_keys(path: &Path, bytes: &[u8]) -> Result<HeaderKeys> {
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let (mut names, mut sizes, mut types, mut counts) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut points: Option<u64> = None;
    let (mut width, mut height) = (None::<u64>, None::<u64>);
    let mut viewpoint = None;
    let binary;
    loop {
        let Some(nl) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(Error::parse(
                path,
                Location::Line(line_no + 1),
                "header has no DATA line",
            ));
        };
        line_no += 1;
        let line = std::str::from_utf8(&bytes[pos..pos + nl])
            .map_err(|_| Error::parse(path, Location::Line(line_no), "header line is not text"))?
            .trim();
        pos += nl + 1;
        let err = |msg: String| Error::parse(path, Location::Line(line_no), msg);
        let mut tok = line.split_whitespace();
        let key = tok.next().unwrap_or("");
        let rest: Vec<&str> = tok.collect();
        let nums = |v: &[&str]| -> Result<Vec<u64>> {
            v.iter()
                .map(|t| {
                    t.parse::<u64>()
                        .map_err(|_| err(format!("`{t}` is not a count")))
                })
                .collect()
        };
        match key {
            "" => {}
            k if k.starts_with('#') => {}
            "VERSION" => {}
            "VIEWPOINT" => {
                let v: Vec<f64> = rest.iter().filter_map(|t| t.parse().ok()).collect();
                if v.len() != 7 || !v.iter().all(|x| x.is_finite()) {
                    return Err(err("VIEWPOINT needs 7 numbers: tx ty tz qw qx qy qz".into()));
                }
                // PCL writes `0 0 0 1 0 0 0` when it knows nothing: only a
                // stated sensor position orients normals.
                if v[..3] != [0.0, 0.0, 0.0] {
                    viewpoint = Some(Point3::new(v[0], v[1], v[2]));
                }
            }
            "FIELDS" => names = rest.iter().map(|s| s.to_string()).collect(),
            "SIZE" => sizes = nums(&rest)?,
            "TYPE" => {
                types = rest
                    .iter()
                    .map(|s| s.bytes().next().unwrap_or(b'?'))
                    .collect()
            }
            "COUNT" => counts = nums(&rest)?,
            "WIDTH" => width = nums(&rest)?.first().copied(),
            "HEIGHT" => height = nums(&rest)?.first().copied(),
            "POINTS" => points = nums(&rest)?.first().copied(),
            "DATA" => {
                binary =
                    match rest.first().copied() {
                        Some("ascii") => false,
                        Some("binary") => true,
                        Some("binary_compressed") => return Err(err(
                            "DATA binary_compressed is not supported; re-save as binary or ascii"
                                .into(),
                        )),
                        other => return Err(err(format!("unknown DATA kind {other:?}"))),
                    };
                break;
            }
            other => return Err(err(format!("unknown header keyword `{other}`"))),
        }
    }
    Ok(HeaderKeys {
        names,
        sizes,
        types,
        counts,
        points,
        width,
        height,
        viewpoint,
        binary,
        pos,
        line_no,
    })
}

/// The fields, their types and sizes checked against the supported ones,
/// with each field's offset in a binary record.
fn layout(
    names: &[String],
    sizes: &[u64],
    types: &[u8],
    counts: &[u64],
    herr: &dyn Fn(String) -> Error,
) -> Result<Vec<Field>> {
    let mut fields = Vec::new();
    let mut offset = 0usize;
    for i in 0..names.len() {
        let (size, ty, count) = (sizes[i] as usize, types[i], counts[i] as usize);
        let ok = matches!(
            (ty, size),
            (b'F', 4) | (b'F', 8) | (b'I' | b'U', 1 | 2 | 4 | 8)
        );
        if !ok || count == 0 || count > 4096 {
            return Err(herr(format!(
                "field `{}` has unsupported TYPE {} SIZE {size} COUNT {count}",
                names[i], ty as char
            )));
        }
        // A packed colour is read by its 4 bytes (a SIZE 1 or 2 `rgb`
        // panicked the binary reader).
        if (names[i] == "rgb" || names[i] == "rgba") && size != 4 {
            return Err(herr(format!(
                "field `{}` has SIZE {size}: a packed colour is 4 bytes (TYPE F or U, SIZE 4)",
                names[i]
            )));
        }
        fields.push(Field {
            name: names[i].clone(),
            size,
            ty,
            count,
            offset,
        });
        offset += size * count;
    }
    Ok(fields)
}

/// The points as they are read: x, y, z (dropping PCL's all-NaN "no return"
/// points), normals and packed colours where the fields have them.
struct Collector<'a> {
    path: &'a Path,
    xyz: [usize; 3],
    normals_at: Option<[Option<usize>; 3]>,
    rgb_at: Option<usize>,
    cloud: PointCloud,
    normals: Vec<Vec3>,
    colors: Vec<[u8; 3]>,
    dropped: usize,
}

impl Collector<'_> {
    /// One point from one value per field (the first element of
    /// multi-count fields).
    fn push(&mut self, vals: &[f64], at: Location, i: usize) -> Result<()> {
        let [ix, iy, iz] = self.xyz;
        let p = [vals[ix], vals[iy], vals[iz]];
        if p.iter().all(|v| v.is_nan()) {
            self.dropped += 1;
            return Ok(());
        }
        super::check_finite(self.path, at, i, p)?;
        self.cloud.points.push(Point3::new(p[0], p[1], p[2]));
        if let Some(inrm) = self.normals_at {
            let g = |k: Option<usize>| vals[k.unwrap_or(0)];
            let nv = Vec3::new(g(inrm[0]), g(inrm[1]), g(inrm[2]));
            self.normals.push(if nv.iter().all(|c| c.is_finite()) {
                nv.try_normalize(0.0).unwrap_or_else(Vec3::zeros)
            } else {
                Vec3::zeros()
            });
        }
        if let Some(k) = self.rgb_at {
            let bits = (vals[k] as f32).to_bits();
            self.colors
                .push([(bits >> 16) as u8, (bits >> 8) as u8, bits as u8]);
        }
        Ok(())
    }
}

/// DATA binary: `count` records of `record` bytes from `pos`.
fn read_binary(
    c: &mut Collector,
    bytes: &[u8],
    pos: usize,
    fields: &[Field],
    record: usize,
    count: usize,
) -> Result<()> {
    let path = c.path;
    let mut vals = vec![0.0f64; fields.len()];
    let mut b = Bin::new(path, bytes, pos);
    for i in 0..count {
        let at = Location::Byte(b.pos as u64);
        let rec = b.take(record, "point record")?;
        for (k, f) in fields.iter().enumerate() {
            let s = &rec[f.offset..f.offset + f.size];
            vals[k] = if f.name == "rgb" || f.name == "rgba" {
                // Packed colour: keep the bits, as f32.
                let mut a = [0u8; 4];
                a.copy_from_slice(&s[..4.min(s.len())]);
                f32::from_bits(u32::from_le_bytes(a)) as f64
            } else {
                decode(f.ty, s)
            };
        }
        c.push(&vals, at, i)?;
    }
    Ok(())
}

/// DATA ascii: `count` non-empty lines from `pos` (the header ended on line
/// `line_no`).
fn read_ascii(
    c: &mut Collector,
    bytes: &[u8],
    pos: usize,
    line_no: usize,
    fields: &[Field],
    count: usize,
) -> Result<()> {
    let path = c.path;
    let mut vals = vec![0.0f64; fields.len()];
    let text = std::str::from_utf8(&bytes[pos..]).map_err(|e| {
        Error::parse(
            path,
            Location::Byte((pos + e.valid_up_to()) as u64),
            "ascii PCD data is not text",
        )
    })?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    for i in 0..count {
        let Some((li, l)) = lines.next() else {
            return Err(Error::parse(
                path,
                Location::Line(line_no + text.lines().count() + 1),
                format!("header says {count} points but the data ends after {i}"),
            ));
        };
        let at = Location::Line(line_no + li + 1);
        let mut tok = l.split_whitespace();
        for (k, f) in fields.iter().enumerate() {
            for e in 0..f.count {
                let t = tok.next().ok_or_else(|| {
                    Error::parse(path, at, "line has fewer values than FIELDS/COUNT")
                })?;
                let v: f64 = match t.to_ascii_lowercase().as_str() {
                    "nan" => f64::NAN,
                    _ => t
                        .parse()
                        .map_err(|_| Error::parse(path, at, format!("`{t}` is not a number")))?,
                };
                if e == 0 {
                    vals[k] = v;
                }
            }
        }
        c.push(&vals, at, i)?;
    }
    Ok(())
}

fn decode(ty: u8, s: &[u8]) -> f64 {
    let mut a8 = [0u8; 8];
    a8[..s.len()].copy_from_slice(s);
    match (ty, s.len()) {
        (b'F', 4) => f32::from_le_bytes([s[0], s[1], s[2], s[3]]) as f64,
        (b'F', _) => f64::from_le_bytes(a8),
        (b'I', 1) => s[0] as i8 as f64,
        (b'I', 2) => i16::from_le_bytes([s[0], s[1]]) as f64,
        (b'I', 4) => i32::from_le_bytes([s[0], s[1], s[2], s[3]]) as f64,
        (b'I', _) => i64::from_le_bytes(a8) as f64,
        (_, _) => u64::from_le_bytes(a8) as f64,
    }
}
