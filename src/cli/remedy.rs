//! `deburr remedy JOB N`: applies remedy N of a refused plan to its job
//! file, the file as it was kept beside it (`JOB.bak`, or the next free
//! `JOB.bak.K`). The remedies are read from a run's report.json
//! (`--report`), else the job is planned again in memory (no files) to list
//! them: a plan is reproducible from its job, so remedy N is the same.

use crate::planner::core::progress::{Progress, Stage};
use crate::planner::model::job::Job;
use crate::planner::model::remedy::Remedy;
use crate::planner::pipeline::Pipeline;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The remedies of the job's plan, in order: from `report` (a run's
/// report.json) or by planning it again.
fn remedies(job_path: &Path, job: &Job, report: Option<&Path>) -> Result<Vec<Remedy>> {
    if let Some(r) = report {
        let text = std::fs::read(r).with_context(|| format!("{}: cannot read", r.display()))?;
        let v: serde_json::Value = serde_json::from_slice(&text)
            .with_context(|| format!("{}: not a run's report.json", r.display()))?;
        let list = v
            .get("remedies")
            .cloned()
            .with_context(|| format!("{}: no remedies in it", r.display()))?;
        return serde_json::from_value(list)
            .with_context(|| format!("{}: its remedies do not read", r.display()));
    }
    let mut pipeline = Pipeline::new();
    let progress = Progress::default();
    eprintln!("planning {} again to list its remedies", job_path.display());
    pipeline.run(job, Stage::Export, &progress);
    let plan = pipeline
        .plan()
        .with_context(|| format!("{}: the plan did not get to its checks", job_path.display()))?;
    Ok(plan.export.gate.remedies().into_iter().cloned().collect())
}

/// The first free backup name beside `job`.
fn backup_path(job: &Path) -> PathBuf {
    let name = job
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let first = job.with_file_name(format!("{name}.bak"));
    if !first.exists() {
        return first;
    }
    (2..)
        .map(|k| job.with_file_name(format!("{name}.bak.{k}")))
        .find(|p| !p.exists())
        .unwrap_or(first)
}

/// Lists the remedies (`n` None) or applies remedy `n` (1-based); a view
/// remedy adds `scan`, the file scanned from its view; a rescan replaces
/// the job's scans with it.
pub fn remedy_cmd(
    job_path: &Path,
    n: Option<usize>,
    report: Option<&Path>,
    scan: Option<&Path>,
) -> Result<()> {
    let mut job = Job::load(job_path)?;
    let list = remedies(job_path, &job, report)?;
    if list.is_empty() {
        println!(
            "{}: its plan has no remedies (nothing refused)",
            job_path.display()
        );
        return Ok(());
    }
    let Some(n) = n else {
        for (k, r) in list.iter().enumerate() {
            let how = if r.changes_job() {
                "applies to the job"
            } else if matches!(
                r.action,
                crate::planner::model::remedy::Action::Rescan { .. }
            ) {
                "scan the part again, then --scan FILE replaces the job's scans"
            } else if r.needs_scan() {
                "scan from there, then --scan FILE adds it"
            } else {
                "for the operator"
            };
            println!("{}. [{}] ({how}) {}", k + 1, r.check, r.words);
        }
        return Ok(());
    };
    let Some(r) = n.checked_sub(1).and_then(|k| list.get(k)) else {
        bail!(
            "{}: there is no remedy {n}: its plan has {} (1 to {})",
            job_path.display(),
            list.len(),
            list.len()
        );
    };
    match scan {
        Some(s) if r.needs_scan() => {
            anyhow::ensure!(s.is_file(), "{}: no such scan file", s.display());
            let s = std::path::absolute(s).with_context(|| s.display().to_string())?;
            r.add_scan(&mut job, &s)
        }
        Some(s) => Err(crate::planner::core::error::Error::invalid(format!(
            "remedy {n} asks for no scan ({}): leave out --scan {}",
            r.words,
            s.display()
        ))),
        None => r.apply(&mut job),
    }
    .with_context(|| format!("{}: remedy {n}", job_path.display()))?;
    let backup = backup_path(job_path);
    std::fs::copy(job_path, &backup).with_context(|| {
        format!(
            "{}: cannot keep a backup at {}",
            job_path.display(),
            backup.display()
        )
    })?;
    job.save_as(job_path)?;
    println!(
        "applied remedy {n} [{}] to {}: {} (the file as it was: {})",
        r.check,
        job_path.display(),
        r.words,
        backup.display()
    );
    Ok(())
}
