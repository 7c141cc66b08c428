//! libFuzzer target: the whole load of a file's bytes as a cloud and as a
//! mesh, as `plan` does it: byte-order mark, content sniffing, the reader
//! the content names, the unit guess, scaling to mm and the finiteness
//! check after it, the mesh's own checks.
#![no_main]

use deburr::planner::io::{cloud_from_bytes, mesh_from_bytes, Units};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // The first byte picks the unit and the name (the name decides only
    // where the content does not).
    let (units, name) = match data.first().copied().unwrap_or(0) % 4 {
        0 => (Units::Auto, "fuzz.xyz"),
        1 => (Units::M, "fuzz.stl"),
        2 => (Units::In, "fuzz.ply"),
        _ => (Units::Mm, "fuzz.pcd"),
    };
    let rest = data.get(1..).unwrap_or(&[]);
    let _ = cloud_from_bytes(Path::new(name), rest, units);
    let _ = mesh_from_bytes(Path::new(name), rest, units);
});
