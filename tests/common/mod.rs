//! Helpers shared by the integration tests.
#![allow(dead_code)]
use std::path::PathBuf;

/// `../shared/data` beside the checkout (read-only; tests never write there).
pub fn shared_data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data")
}

pub fn data(rel: &str) -> PathBuf {
    let p = shared_data().join(rel);
    assert!(p.exists(), "missing shared test file {}", p.display());
    p
}
