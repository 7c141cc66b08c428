//! `deburr bench workflow`: the app's edit-to-result latency, measured on the
//! app's own worker.

use crate::planner::core::progress::Progress;
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Instant;

/// One edit's latency in the app (`deburr bench workflow`).
#[cfg(feature = "gui")]
#[derive(Debug, Clone, serde::Serialize)]
pub struct WorkflowRow {
    pub edit: String,
    /// What was timed: "recolour" (the burr mask from the last features,
    /// as the app shows at once) or "downstream" (the pipeline re-run from
    /// the edited stage through export, cached stages reused, plus
    /// building the path layers and summary the app shows).
    pub what: String,
    pub stages_run: Vec<String>,
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub reps: usize,
}

/// `deburr bench workflow`: runs the job once, then for each edit the app
/// offers as a slider times the immediate recolour (where there is one)
/// and the background re-run, alternating the value between two settings
/// so every rep is a real change.
#[cfg(feature = "gui")]
pub fn workflow(job_path: &Path, reps: usize) -> Result<Vec<WorkflowRow>> {
    use crate::app::scene;
    use crate::app::worker::{self, Msg, Request};
    use crate::planner::model::job::Job;
    use crate::planner::pipeline::{Pipeline, StageStatus};
    let job = Job::load(job_path)?;
    let mut pipe = Pipeline::new();
    let mut sent: worker::Sent = [None; 9];
    // What the app's worker does for an edit: every stage in turn, and the
    // layers and summaries of each whose result changed.
    let failed = std::cell::RefCell::new(None);
    let sink = |m: Msg| {
        if let Msg::Status(_, st) = &m {
            if let Some((s, StageStatus::Failed { message })) = st
                .iter()
                .find(|s| matches!(s.1, StageStatus::Failed { .. }))
            {
                *failed.borrow_mut() = Some(format!("{} failed: {message}", s.name()));
            }
        }
        std::hint::black_box(&m);
    };
    let request = |j: &Job| Request {
        job: j.clone(),
        progress: Progress::none(),
        generation: 0,
        compare: false,
    };
    let t0 = Instant::now();
    let ok = worker::run(&mut pipe, &request(&job), &mut sent, &sink);
    if let Some(m) = failed.borrow_mut().take() {
        anyhow::bail!("{m} on {}", job_path.display());
    }
    anyhow::ensure!(ok, "the run on {} stopped early", job_path.display());
    let inputs = pipe.inputs().cloned().context("no inputs")?;
    println!(
        "# {}: {} scan points; first full run {:.2} s",
        job_path.display(),
        inputs.scan.len(),
        t0.elapsed().as_secs_f64()
    );
    println!(
        "{:<28} {:<11} {:>9} {:>9} {:>9}  stages re-run",
        "edit", "what", "median_s", "min_s", "max_s"
    );
    let mut scan = scene::scan_layer(&inputs);
    type Edit = (&'static str, fn(&mut Job, bool), bool);
    let edits: [Edit; 5] = [
        (
            "B_thr 0.8 <-> 0.9",
            |j, f| j.params.segment.b_thr = if f { 0.9 } else { 0.8 },
            true,
        ),
        (
            "w1 1.0 <-> 1.2",
            |j, f| j.params.segment.w1 = if f { 1.2 } else { 1.0 },
            true,
        ),
        (
            "w2 2.0 <-> 2.4",
            |j, f| j.params.segment.w2 = if f { 2.4 } else { 2.0 },
            true,
        ),
        (
            "safety factor 0.8 <-> 0.7",
            |j, f| j.params.feed.safety_factor = if f { 0.7 } else { 0.8 },
            false,
        ),
        (
            "feed table row 1 19.5 <-> 18",
            |j, f| j.params.feed.table_mm_mm_s[0][1] = if f { 18.0 } else { 19.5 },
            false,
        ),
    ];
    let mut rows = Vec::new();
    for (name, apply, recolour) in edits {
        let mut add = |what: &str, stages: Vec<String>, times: &mut Vec<f64>| {
            times.sort_by(f64::total_cmp);
            let r = WorkflowRow {
                edit: name.into(),
                what: what.into(),
                stages_run: stages,
                median_s: times[times.len() / 2],
                min_s: times[0],
                max_s: times[times.len() - 1],
                reps: times.len(),
            };
            println!(
                "{:<28} {:<11} {:>9.4} {:>9.4} {:>9.4}  {}",
                r.edit,
                r.what,
                r.median_s,
                r.min_s,
                r.max_s,
                r.stages_run.join(" ")
            );
            rows.push(r);
        };
        let (mut t_rec, mut t_down) = (Vec::new(), Vec::new());
        let mut ran = Vec::new();
        for k in 0..reps.max(1) * 2 {
            let mut j = job.clone();
            apply(&mut j, k % 2 == 0);
            if recolour {
                let seg = pipe.segment().cloned().context("no segmentation")?;
                let p = &j.params.segment;
                let t = Instant::now();
                let (b, label, _) = scene::burr_preview(&seg, p.w1, p.w2, p.b_thr);
                scene::add_burr_modes(&mut scan, b, &label, p.b_thr);
                t_rec.push(t.elapsed().as_secs_f64());
            }
            let statuses = std::cell::RefCell::new(Vec::new());
            let t = Instant::now();
            let ok = worker::run(&mut pipe, &request(&j), &mut sent, &|m: Msg| {
                if let Msg::Status(_, st) = &m {
                    statuses.borrow_mut().extend(
                        st.iter()
                            .filter(|s| matches!(s.1, StageStatus::Ran { .. }))
                            .map(|s| s.0.name().to_string()),
                    );
                }
                std::hint::black_box(&m);
            });
            t_down.push(t.elapsed().as_secs_f64());
            anyhow::ensure!(ok, "the run after '{name}' stopped early");
            let mut st = statuses.into_inner();
            st.dedup();
            ran = st;
        }
        if recolour {
            add("recolour", vec![], &mut t_rec);
        }
        add("downstream", ran, &mut t_down);
    }
    Ok(rows)
}
