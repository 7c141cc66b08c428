//! Bounds-checked binary reading and the count and finiteness checks every
//! reader shares.

use crate::planner::core::error::{Error, Location, Result};
use std::path::Path;

/// Reader for binary data with bounds checks that report byte offsets.
pub(crate) struct Bin<'a> {
    pub path: &'a Path,
    pub buf: &'a [u8],
    pub pos: usize,
}

impl<'a> Bin<'a> {
    pub fn new(path: &'a Path, buf: &'a [u8], pos: usize) -> Self {
        Bin { path, buf, pos }
    }
    pub fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
    pub fn err(&self, msg: impl Into<String>) -> Error {
        Error::parse(self.path, Location::Byte(self.pos as u64), msg)
    }
    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        if self.remaining() < n {
            return Err(self.err(format!(
                "file ends early: {what} needs {n} bytes, {} left",
                self.remaining()
            )));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        let s = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
}

/// Refuses a count from a header that cannot fit in the bytes that follow,
/// so no reader allocates from an inflated count.
pub(crate) fn check_count(
    path: &Path,
    at: Location,
    what: &str,
    count: u64,
    min_bytes_each: u64,
    available: u64,
) -> Result<usize> {
    let need = count.saturating_mul(min_bytes_each.max(1));
    if need > available {
        return Err(Error::parse(
            path,
            at,
            format!(
                "header says {count} {what} (at least {need} bytes) but only {available} bytes follow: file is truncated or the count is wrong"
            ),
        ));
    }
    usize::try_from(count)
        .map_err(|_| Error::parse(path, at, format!("{what} count {count} too large")))
}

/// Rejects a non-finite coordinate of point `index`.
pub(crate) fn check_finite(path: &Path, at: Location, index: usize, v: [f64; 3]) -> Result<()> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(Error::parse(
            path,
            at,
            format!(
                "point {index} has a non-finite coordinate ({}, {}, {})",
                v[0], v[1], v[2]
            ),
        ))
    }
}
