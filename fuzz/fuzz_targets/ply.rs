//! libFuzzer target: the PLY reader on arbitrary bytes. It must answer
//! with points or a named error; a panic is a crash.
#![no_main]

use deburr::planner::io::{parse_raw, Format};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let _ = parse_raw(Path::new("fuzz.ply"), data, Format::Ply);
});
