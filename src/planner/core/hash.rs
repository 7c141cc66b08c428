//! A stable hash for cache keys.

use crate::planner::core::error::{Error, Result};
use serde::Serialize;

/// Stable 64-bit FNV-1a, for cache keys (std's hasher is not stable across runs).
#[derive(Clone, Copy)]
pub struct Fnv(u64);
impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}
impl Fnv {
    pub fn bytes(mut self, b: &[u8]) -> Self {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        self
    }
    pub fn u64(self, v: u64) -> Self {
        self.bytes(&v.to_le_bytes())
    }
    /// Hashes `v`'s JSON; an error where `v` does not serialise (two keys
    /// must never merge because both failed).
    pub fn json<T: Serialize>(self, v: &T) -> Result<Self> {
        let s = serde_json::to_string(v)
            .map_err(|e| Error::invalid(format!("cache key does not serialise: {e}")))?;
        Ok(self.bytes(s.as_bytes()))
    }
    pub fn finish(self) -> u64 {
        self.0
    }
}
