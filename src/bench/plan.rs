//! `deburr bench plan`: the whole plan as the operator runs it (`deburr plan
//! JOB --out DIR --force`, a process of its own: reading the files, every
//! stage, the checks, the arm and the program, the run folder written) on
//! the demo and on the cover scanned with about 1M points, `reps` times after
//! one warm-up, with the stages' own times and the process's peak memory.

use crate::planner::core::progress::Progress;
use crate::planner::synth::{self, PartKind, SynthParams};
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// The cover's scan spacing that gives about 1M points in one merged file
/// (`deburr synth --part cover --seed 1 --scan-spacing-mm 0.28 --merged`).
pub const COVER_1M_SPACING_MM: f64 = 0.28;

#[derive(Debug, Clone, Serialize)]
pub struct PlanRow {
    pub case: String,
    pub scan_points: usize,
    /// The whole process, wall clock, s.
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub reps: usize,
    /// The largest resident set of the timed runs, MB.
    pub peak_mb: f64,
    /// Each stage's median, s, in the pipeline's order.
    pub stages_s: Vec<(String, f64)>,
    /// How the plan ended (the CLI's exit status: 0 passed, 3 refused).
    pub exit_code: i32,
}

/// One run of the CLI: wall seconds, peak RSS (MB), exit code, its stdout.
fn run_once(exe: &Path, job: &Path, out: &Path) -> Result<(f64, f64, i32, String)> {
    let log = out.with_extension("log");
    let file =
        std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
    let t0 = Instant::now();
    let child = Command::new(exe)
        .arg("plan")
        .arg(job)
        .arg("--out")
        .arg(out)
        .arg("--force")
        .stdout(Stdio::from(
            file.try_clone()
                .with_context(|| format!("opening {}", log.display()))?,
        ))
        .stderr(Stdio::from(file))
        .spawn()
        .with_context(|| format!("starting {}", exe.display()))?;
    let (code, peak_kb) = wait_with_rusage(child)?;
    let secs = t0.elapsed().as_secs_f64();
    let text =
        std::fs::read_to_string(&log).with_context(|| format!("reading {}", log.display()))?;
    Ok((secs, peak_kb / 1024.0, code, text))
}

/// Waits for `child` and reads its own peak resident set (KB) from the
/// kernel's accounting of that one process.
fn wait_with_rusage(child: std::process::Child) -> Result<(i32, f64)> {
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: rusage is plain data the kernel fills; pid is our own child,
    // not yet waited for (std's Child is dropped unwaited, which is fine).
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    if r != pid {
        bail!(
            "waiting for the plan process: {}",
            std::io::Error::last_os_error()
        );
    }
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    Ok((code, ru.ru_maxrss as f64))
}

/// The stage lines the CLI prints: `   rigid  done (1.17 s)`.
pub fn stage_seconds(text: &str) -> Vec<(String, f64)> {
    text.lines()
        .filter_map(|l| {
            let (name, rest) = l.trim().split_once("  done (")?;
            let s = rest.strip_suffix(" s)")?.parse::<f64>().ok()?;
            Some((name.trim().to_string(), s))
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `reps` plans of `job` after one warm-up.
fn time_case(case: &str, exe: &Path, job: &Path, reps: usize, tmp: &Path) -> Result<PlanRow> {
    let out = tmp.join(format!("{case}-out"));
    let mut walls = Vec::new();
    let mut peak: f64 = 0.0;
    let mut stages: BTreeMap<usize, (String, Vec<f64>)> = BTreeMap::new();
    let mut code = 0;
    for k in 0..=reps.max(1) {
        let (s, mb, c, text) = run_once(exe, job, &out)?;
        if c != 0 && c != 3 {
            bail!(
                "deburr plan {} ended with status {c}:\n{text}",
                job.display()
            );
        }
        if k == 0 {
            continue; // warm-up: the files into the page cache
        }
        code = c;
        walls.push(s);
        peak = peak.max(mb);
        for (i, (name, secs)) in stage_seconds(&text).into_iter().enumerate() {
            stages
                .entry(i)
                .or_insert_with(|| (name, Vec::new()))
                .1
                .push(secs);
        }
    }
    let points = scan_points(&out)?;
    let stages_s = stages
        .into_values()
        .map(|(n, mut v)| (n, median(&mut v)))
        .collect();
    let (min_s, max_s) = (
        walls.iter().copied().fold(f64::INFINITY, f64::min),
        walls.iter().copied().fold(0.0, f64::max),
    );
    Ok(PlanRow {
        case: case.into(),
        scan_points: points,
        median_s: median(&mut walls),
        min_s,
        max_s,
        reps: walls.len(),
        peak_mb: peak,
        stages_s,
        exit_code: code,
    })
}

fn print_row(r: &PlanRow) {
    let stages: Vec<String> = r
        .stages_s
        .iter()
        .map(|(n, s)| format!("{n} {s:.2}"))
        .collect();
    println!(
        "{:<10} {:>9} {:>8.2} {:>8.2} {:>8.2} {:>8.0}  {}",
        r.case,
        r.scan_points,
        r.median_s,
        r.min_s,
        r.max_s,
        r.peak_mb,
        stages.join(", ")
    );
}

/// The cover's case scanned at [`COVER_1M_SPACING_MM`], written into `dir`:
/// its job file.
pub fn cover_1m(dir: &Path) -> Result<PathBuf> {
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 1,
        scan_spacing_mm: COVER_1M_SPACING_MM,
        merged: true,
        ..Default::default()
    };
    let case = synth::generate(&p, &Progress::none())?;
    synth::write_case(&case, dir, "cover")?;
    Ok(dir.join("cover.deburr.toml"))
}

/// The scan's point count the run read (its `inputs.json`).
fn scan_points(out: &Path) -> Result<usize> {
    let f = out.join("inputs.json");
    let text = std::fs::read_to_string(&f).with_context(|| format!("reading {}", f.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("reading {}", f.display()))?;
    v["scan_points"]
        .as_u64()
        .map(|n| n as usize)
        .with_context(|| format!("{}: no scan_points", f.display()))
}

/// `deburr bench plan`: the demo and the 1M-point cover, each planned
/// `reps` times by `exe` (default: this executable).
pub fn plan(demo: &Path, exe: Option<&Path>, reps: usize) -> Result<Vec<PlanRow>> {
    let exe = match exe {
        Some(e) => e.to_path_buf(),
        None => std::env::current_exe().context("finding the deburr executable")?,
    };
    println!("# {}", exe.display());
    let tmp = tempfile_dir()?;
    let cover = cover_1m(&tmp)?;
    println!("# deburr plan JOB --out DIR --force: one warm-up, then {reps} runs; wall s, peak MB, each stage's median s");
    println!(
        "{:<10} {:>9} {:>8} {:>8} {:>8} {:>8}  stages",
        "case", "points", "median", "min", "max", "peak MB"
    );
    let mut rows = Vec::new();
    for (case, job) in [("demo", demo), ("cover 1M", cover.as_path())] {
        let r = time_case(&case.replace(' ', "_"), &exe, job, reps, &tmp)?;
        let r = PlanRow {
            case: case.into(),
            ..r
        };
        print_row(&r);
        rows.push(r);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(rows)
}

fn tempfile_dir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("deburr-bench-plan-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cli_stage_lines_are_read() {
        let t = "  inputs  done (0.10 s)\n    prep  done (0.44 s)\n  export  cached\nwrote x\n";
        assert_eq!(
            stage_seconds(t),
            vec![("inputs".to_string(), 0.10), ("prep".to_string(), 0.44)]
        );
    }
}
