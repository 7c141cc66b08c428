//! Writers: PLY binary (cloud and mesh), STL binary, CSV, E57. Every writer
//! goes through [`write_atomic`], so a failure never leaves a half-written
//! file behind.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::mesh::TriMesh;
use std::io::Write;
use std::path::Path;

/// The temporary file a write goes through: hidden, beside `path`.
fn temp_path(path: &Path) -> std::path::PathBuf {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.tmp{}", std::process::id()))
}

/// Writes through a temporary file in the same folder, renamed into place only
/// when `f` succeeded.
pub fn write_atomic(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temp_path(path);
    let res = (|| -> std::io::Result<()> {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        f(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// Binary little-endian PLY: float x,y,z, then nx,ny,nz, red,green,blue and
/// an int `view` when the cloud has them.
pub fn write_cloud_ply(path: &Path, c: &PointCloud) -> Result<()> {
    write_cloud_ply_noted(path, c, "")
}

/// [`write_cloud_ply`] with one more header comment line (e.g. a run id;
/// empty: none).
pub fn write_cloud_ply_noted(path: &Path, c: &PointCloud, note: &str) -> Result<()> {
    c.validate()?;
    let note: String = note
        .chars()
        .filter(|ch| *ch != '\n' && *ch != '\r')
        .collect();
    write_atomic(path, |w| {
        let extra = if note.is_empty() {
            String::new()
        } else {
            format!("comment {note}\n")
        };
        let mut h = format!(
            "ply\nformat binary_little_endian 1.0\ncomment deburr point cloud, mm\n{extra}element vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
            c.len()
        );
        if c.normals.is_some() {
            h += "property float nx\nproperty float ny\nproperty float nz\n";
        }
        if c.colors.is_some() {
            h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
        }
        if c.views.is_some() {
            h += "property int view\n";
        }
        // Sensor positions, read back by our PLY reader (other readers
        // skip comments).
        let mut vps = String::new();
        for (v, p) in &c.viewpoints {
            vps += &format!("comment viewpoint {v} {} {} {}\n", p.x, p.y, p.z);
        }
        h = h.replacen("element vertex", &format!("{vps}element vertex"), 1);
        h += "end_header\n";
        w.write_all(h.as_bytes())?;
        for i in 0..c.len() {
            let p = c.points[i];
            for v in [p.x, p.y, p.z] {
                w.write_all(&(v as f32).to_le_bytes())?;
            }
            if let Some(n) = &c.normals {
                for v in [n[i].x, n[i].y, n[i].z] {
                    w.write_all(&(v as f32).to_le_bytes())?;
                }
            }
            if let Some(col) = &c.colors {
                w.write_all(&col[i])?;
            }
            if let Some(v) = &c.views {
                w.write_all(&(v[i] as i32).to_le_bytes())?;
            }
        }
        Ok(())
    })
}

/// Binary little-endian PLY mesh with double vertices (no precision lost).
pub fn write_mesh_ply(path: &Path, m: &TriMesh) -> Result<()> {
    m.validate()?;
    write_atomic(path, |w| {
        let h = format!(
            "ply\nformat binary_little_endian 1.0\ncomment deburr mesh, mm\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
            m.vertices.len(),
            m.triangles.len()
        );
        w.write_all(h.as_bytes())?;
        for p in &m.vertices {
            for v in [p.x, p.y, p.z] {
                w.write_all(&v.to_le_bytes())?;
            }
        }
        for t in &m.triangles {
            w.write_all(&[3u8])?;
            for i in t {
                w.write_all(&i.to_le_bytes())?;
            }
        }
        Ok(())
    })
}

/// Binary STL (float32, as the format has it).
pub fn write_mesh_stl(path: &Path, m: &TriMesh) -> Result<()> {
    m.validate()?;
    let normals = m.face_normals();
    write_atomic(path, |w| {
        let mut header = [0u8; 80];
        let text = b"deburr binary STL, mm";
        header[..text.len()].copy_from_slice(text);
        w.write_all(&header)?;
        w.write_all(&(m.triangles.len() as u32).to_le_bytes())?;
        for (t, n) in m.triangles.iter().zip(&normals) {
            for v in [n.x, n.y, n.z] {
                w.write_all(&(v as f32).to_le_bytes())?;
            }
            for &i in t {
                let p = m.vertices[i as usize];
                for v in [p.x, p.y, p.z] {
                    w.write_all(&(v as f32).to_le_bytes())?;
                }
            }
            w.write_all(&[0u8, 0u8])?;
        }
        Ok(())
    })
}

/// CSV with a header: `x,y,z[,nx,ny,nz]`, mm.
pub fn write_cloud_csv(path: &Path, c: &PointCloud) -> Result<()> {
    c.validate()?;
    write_atomic(path, |w| {
        match &c.normals {
            Some(_) => writeln!(w, "x,y,z,nx,ny,nz")?,
            None => writeln!(w, "x,y,z")?,
        }
        for (i, p) in c.points.iter().enumerate() {
            match &c.normals {
                Some(n) => writeln!(
                    w,
                    "{},{},{},{},{},{}",
                    p.x, p.y, p.z, n[i].x, n[i].y, n[i].z
                )?,
                None => writeln!(w, "{},{},{}", p.x, p.y, p.z)?,
            }
        }
        Ok(())
    })
}

/// E57 with one point cloud of double cartesian coordinates (mm).
pub fn write_cloud_e57(path: &Path, c: &PointCloud) -> Result<()> {
    c.validate()?;
    let tmp = temp_path(path);
    let res = (|| -> std::result::Result<(), e57::Error> {
        use e57::{Record, RecordDataType, RecordName, RecordValue};
        let mut w = e57::E57Writer::from_file(&tmp, "deburr-e57")?;
        let proto = vec![
            Record {
                name: RecordName::CartesianX,
                data_type: RecordDataType::F64,
            },
            Record {
                name: RecordName::CartesianY,
                data_type: RecordDataType::F64,
            },
            Record {
                name: RecordName::CartesianZ,
                data_type: RecordDataType::F64,
            },
        ];
        let mut pw = w.add_pointcloud("deburr-cloud-0", proto)?;
        for p in &c.points {
            pw.add_point(vec![
                RecordValue::Double(p.x),
                RecordValue::Double(p.y),
                RecordValue::Double(p.z),
            ])?;
        }
        pw.finalize()?;
        w.finalize()
    })();
    match res
        .map_err(|e| e.to_string())
        .and_then(|_| std::fs::rename(&tmp, path).map_err(|e| e.to_string()))
    {
        Ok(()) => Ok(()),
        Err(msg) => {
            let _ = std::fs::remove_file(&tmp);
            Err(Error::io(path, std::io::Error::other(msg)))
        }
    }
}
