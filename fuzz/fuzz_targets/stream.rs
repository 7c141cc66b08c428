//! libFuzzer target: the streamed binary PLY reader (large scans read in
//! chunks into the voxel grid), made to stream every input.
#![no_main]

use deburr::planner::core::progress::Progress;
use deburr::planner::io::{stream_cloud_from, Units};
use libfuzzer_sys::fuzz_target;
use std::io::Cursor;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let units = if data.len() % 2 == 0 {
        Units::Auto
    } else {
        Units::Mm
    };
    let _ = stream_cloud_from(
        Path::new("fuzz.ply"),
        Cursor::new(data),
        data.len() as u64,
        units,
        0,
        &Progress::none(),
    );
});
