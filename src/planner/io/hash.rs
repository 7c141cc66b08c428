//! SHA-256 of a file, read in blocks (never whole): what binds an output
//! file to the run that wrote it, in the run's manifest.

use crate::planner::core::error::{Error, Result};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::Path;

/// The size and the SHA-256 (lower-case hex) of the file at `path`.
pub fn sha256_file(path: &Path) -> Result<(u64, String)> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut len = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
        len += n as u64;
    }
    Ok((len, hex(&h.finalize())))
}

/// An input file as it was when the run read it: its size, SHA-256 and
/// modification time (UTC). Recorded in the run's files, and compared
/// with the file after the plan (a file changed meanwhile refuses it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilePin {
    pub bytes: u64,
    pub sha256: String,
    pub modified_utc: Option<String>,
}

/// The modification time of `meta`, UTC to the second.
pub fn modified_utc(meta: &std::fs::Metadata) -> Option<String> {
    let d = meta
        .modified()
        .ok()?
        .duration_since(std::time::UNIX_EPOCH)
        .ok()?;
    let (day, time) = crate::planner::core::time::utc(d.as_secs());
    Some(format!("{day}T{time}Z"))
}

impl FilePin {
    /// Whether the file at `path` still looks as pinned: its size and
    /// modification time, read without reading the file (what the app
    /// checks every few seconds; the plan compares the SHA-256).
    pub fn looks_unchanged(&self, path: &Path) -> bool {
        std::fs::metadata(path)
            .is_ok_and(|m| m.len() == self.bytes && modified_utc(&m) == self.modified_utc)
    }
}

/// The file at `path` pinned now.
pub fn pin(path: &Path) -> Result<FilePin> {
    let modified_utc = std::fs::metadata(path).ok().and_then(|m| modified_utc(&m));
    let (bytes, sha256) = sha256_file(path)?;
    Ok(FilePin {
        bytes,
        sha256,
        modified_utc,
    })
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_of_known_texts() {
        // FIPS 180-2 appendix B.1 ("abc") and the empty message.
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("abc");
        std::fs::write(&p, b"abc").unwrap();
        assert_eq!(
            sha256_file(&p).unwrap(),
            (
                3,
                "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad".into()
            )
        );
        std::fs::write(&p, b"").unwrap();
        assert_eq!(
            sha256_file(&p).unwrap().1,
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }
}
