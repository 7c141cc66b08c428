//! File formats, told by extension and magic bytes.

use crate::planner::core::error::{Error, Location, Result};
use std::path::Path;

/// File formats deburr reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Ply,
    Stl,
    Obj,
    Pcd,
    /// Text: XYZ, CSV, ASC, TXT (x y z [nx ny nz]).
    Xyz,
    E57,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Ply => "PLY",
            Format::Stl => "STL",
            Format::Obj => "OBJ",
            Format::Pcd => "PCD",
            Format::Xyz => "XYZ/CSV text",
            Format::E57 => "E57",
        }
    }
    /// Whether the format carries triangles.
    pub fn is_mesh_format(self) -> bool {
        matches!(self, Format::Ply | Format::Stl | Format::Obj)
    }
}

/// The format the first bytes say unambiguously, whatever the file's
/// name: a PLY, PCD or E57 header (not `solid`: binary STL headers often
/// start with it too).
pub fn sniff(head: &[u8]) -> Option<Format> {
    if head.starts_with(b"ply\n") || head.starts_with(b"ply\r\n") {
        Some(Format::Ply)
    } else if head.starts_with(b"ASTM-E57") {
        Some(Format::E57)
    } else if head.starts_with(b"# .PCD") || head.starts_with(b"VERSION 0.") {
        Some(Format::Pcd)
    } else {
        None
    }
}

/// The format of a file: what its first bytes say where they are
/// unambiguous ([`sniff`]), else its extension, else any other magic; and
/// a note when the content and the name disagree.
pub fn detect_format_noted(path: &Path, head: &[u8]) -> Result<(Format, Option<String>)> {
    if let Some(order) = utf16(head) {
        return Err(Error::parse(
            path,
            Location::File,
            format!("the file is UTF-16 text ({order}); text files are read as UTF-8 or ASCII: save it as UTF-8"),
        ));
    }
    let named = detect_format(path, b"");
    match (sniff(head), named) {
        (Some(f), Ok(n)) if f != n => Ok((
            f,
            Some(format!(
                "the content is {} although the file is named as {}: read as {}",
                f.name(),
                n.name(),
                f.name()
            )),
        )),
        (Some(f), _) => Ok((f, None)),
        (None, Ok(n)) => Ok((n, None)),
        (None, Err(_)) => detect_format(path, head).map(|f| (f, None)),
    }
}

/// Whether a file's first bytes are UTF-16 text (a byte-order mark, or
/// ASCII characters each with a zero byte beside it), and which order.
fn utf16(head: &[u8]) -> Option<&'static str> {
    if head.starts_with(b"\xFF\xFE") {
        return Some("little-endian, with a byte-order mark");
    }
    if head.starts_with(b"\xFE\xFF") {
        return Some("big-endian, with a byte-order mark");
    }
    let pairs: Vec<&[u8]> = head.chunks_exact(2).take(16).collect();
    if pairs.len() < 4 {
        return None;
    }
    let text = |b: u8| b.is_ascii_graphic() || b == b' ' || b == b'\n' || b == b'\r' || b == b'\t';
    if pairs.iter().all(|p| text(p[0]) && p[1] == 0) {
        return Some("little-endian");
    }
    if pairs.iter().all(|p| p[0] == 0 && text(p[1])) {
        return Some("big-endian");
    }
    None
}

/// Picks the format from the extension, else from the first bytes.
pub fn detect_format(path: &Path, head: &[u8]) -> Result<Format> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let by_ext = match ext.as_str() {
        "ply" => Some(Format::Ply),
        "stl" => Some(Format::Stl),
        "obj" => Some(Format::Obj),
        "pcd" => Some(Format::Pcd),
        "xyz" | "csv" | "asc" | "txt" | "pts" => Some(Format::Xyz),
        "e57" => Some(Format::E57),
        _ => None,
    };
    if let Some(f) = by_ext {
        return Ok(f);
    }
    if head.starts_with(b"ply") {
        Ok(Format::Ply)
    } else if head.starts_with(b"ASTM-E57") {
        Ok(Format::E57)
    } else if head.starts_with(b"# .PCD") || head.starts_with(b"VERSION") {
        Ok(Format::Pcd)
    } else if head.starts_with(b"solid") {
        Ok(Format::Stl)
    } else {
        Err(Error::UnknownFormat {
            path: path.to_path_buf(),
            msg: format!(
                "extension `{ext}` is not one of ply, stl, obj, pcd, xyz, csv, asc, txt, e57"
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_by_extension_and_magic() {
        assert_eq!(detect_format(Path::new("a.STL"), b"").unwrap(), Format::Stl);
        assert_eq!(
            detect_format(Path::new("a.bin"), b"ply\n").unwrap(),
            Format::Ply
        );
        let e = detect_format(Path::new("a.docx"), b"PK")
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.docx") && e.contains("unknown"), "{e}");
    }
}
