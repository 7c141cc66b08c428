//! `deburr bench`: the benchmarks.

use super::args::*;
use crate::planner::io;
use anyhow::Result;
use std::path::PathBuf;

pub fn bench_cmd(what: &BenchWhat) -> Result<()> {
    match what {
        BenchWhat::Register {
            data,
            reps,
            scans,
            json,
        } => {
            let dir = data
                .clone()
                .or_else(|| std::env::var_os("BENCH_DATA").map(PathBuf::from))
                .unwrap_or_else(|| std::env::temp_dir().join("deburr-bench"));
            let rows = crate::bench::register(&dir, *reps, scans)?;
            write_rows(json.as_deref(), &rows)
        }
        BenchWhat::Deform { data, reps, json } => {
            let dir = data
                .clone()
                .or_else(|| std::env::var_os("BENCH_DATA").map(PathBuf::from))
                .unwrap_or_else(|| std::env::temp_dir().join("deburr-bench"));
            let have = dir.join("template_5k.ply").is_file();
            if !have {
                println!(
                    "# {} has no template_5k.ply (run ../shared/bench/make_data.py): generated cover only",
                    dir.display()
                );
            }
            let rows = crate::bench::deform(have.then_some(dir.as_path()), *reps)?;
            write_rows(json.as_deref(), &rows)
        }
        BenchWhat::Variants { reps, json } => {
            let rows = crate::bench::variants(*reps)?;
            write_rows(json.as_deref(), &rows)
        }
        BenchWhat::Plan {
            reps,
            on,
            exe,
            json,
        } => {
            let job = on.clone().unwrap_or_else(super::common::demo_job);
            let rows = crate::bench::plan(&job, exe.as_deref(), *reps)?;
            write_rows(json.as_deref(), &rows)
        }
        BenchWhat::Placement { reps, on, json } => {
            let job = on.clone().unwrap_or_else(super::common::demo_job);
            let rows = crate::bench::placement(&job, *reps)?;
            write_rows(json.as_deref(), &rows)
        }
        #[cfg(feature = "gui")]
        BenchWhat::Workflow { reps, on, json } => {
            let job = on.clone().unwrap_or_else(super::common::demo_job);
            let rows = crate::bench::workflow(&job, *reps)?;
            write_rows(json.as_deref(), &rows)
        }
        #[cfg(feature = "gui")]
        BenchWhat::Render {
            points,
            width,
            height,
            frames,
            lod_points,
        } => crate::bench::render(points, [*width, *height], *frames, *lod_points),
    }
}

/// The benchmark's rows as JSON at `json`, where asked for.
fn write_rows(json: Option<&std::path::Path>, rows: &impl serde::Serialize) -> Result<()> {
    if let Some(j) = json {
        let text = serde_json::to_string_pretty(rows)?;
        io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
    }
    Ok(())
}
