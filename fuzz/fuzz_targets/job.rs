//! libFuzzer target: the job file parser and every check a job gets
//! before its inputs are read: the job's own (picks, frames, tolerances),
//! every parameter's range and the robot cell's (`check_params`), and the
//! memory budget on a fixed part's figures.
#![no_main]

use deburr::planner::model::budget::{check, Figures};
use deburr::planner::model::job::Job;
use deburr::planner::pipeline::check_params;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(job) = toml::from_str::<Job>(text) else {
        return;
    };
    let _ = job.validate();
    let _ = job.burr_plane();
    let _ = job.tolerances.validate(None);
    if check_params(&job).is_ok() {
        let f = Figures {
            cad_area_mm2: 44_663.0,
            cad_extent_mm: [160.0, 120.0, 40.0],
            cad_vertices: 20_000,
            scan_points: 300_000,
        };
        let _ = check(&job.params, &f, 8 << 30);
    }
});
