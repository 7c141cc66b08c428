//! `deburr bench workflow`: the app's edit-to-result latency, measured on the
//! app's own worker.

#[cfg(feature = "gui")]
use crate::app::scene;
#[cfg(feature = "gui")]
use crate::app::worker::{self, Msg, Request};
use crate::planner::core::progress::Progress;
#[cfg(feature = "gui")]
use crate::planner::model::job::Job;
#[cfg(feature = "gui")]
use crate::planner::pipeline::{Pipeline, StageStatus};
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

/// An edit the app offers as a slider: its name, the change (between two
/// settings) and whether the app recolours at once.
#[cfg(feature = "gui")]
type Edit = (&'static str, fn(&mut Job, bool), bool);

#[cfg(feature = "gui")]
const EDITS: [Edit; 5] = [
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

/// The app's worker over a pipeline: what it runs for each edit.
#[cfg(feature = "gui")]
struct Worker {
    pipe: Pipeline,
    sent: worker::Sent,
}

#[cfg(feature = "gui")]
impl Worker {
    /// Every stage in turn, and the layers and summaries of each whose
    /// result changed; returns the stages that ran, or the first failure.
    fn run(&mut self, job: &Job) -> Result<Vec<String>> {
        let failed = std::cell::RefCell::new(None);
        let ran = std::cell::RefCell::new(Vec::new());
        let request = Request {
            job: job.clone(),
            progress: Progress::none(),
            generation: 0,
            job_epoch: 0,
            compare: false,
        };
        let ok = worker::run(&mut self.pipe, &request, &mut self.sent, &|m: Msg| {
            if let Msg::Status(_, st) = &m {
                for (s, status) in st {
                    match status {
                        StageStatus::Ran { .. } => ran.borrow_mut().push(s.name().to_string()),
                        StageStatus::Failed { message } | StageStatus::Waiting { message } => {
                            *failed.borrow_mut() = Some(format!("{} failed: {message}", s.name()))
                        }
                        _ => {}
                    }
                }
            }
            std::hint::black_box(&m);
        });
        if let Some(m) = failed.into_inner() {
            anyhow::bail!("{m}");
        }
        anyhow::ensure!(ok, "the run stopped early");
        let mut ran = ran.into_inner();
        ran.dedup();
        Ok(ran)
    }
}

/// A row from its times, printed.
#[cfg(feature = "gui")]
fn workflow_row(edit: &str, what: &str, stages_run: Vec<String>, times: &mut [f64]) -> WorkflowRow {
    times.sort_by(f64::total_cmp);
    let r = WorkflowRow {
        edit: edit.into(),
        what: what.into(),
        stages_run,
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
    r
}

/// `deburr bench workflow`: runs the job once, then for each edit the app
/// offers as a slider times the immediate recolour (where there is one)
/// and the background re-run, alternating the value between two settings
/// so every rep is a real change.
#[cfg(feature = "gui")]
pub fn workflow(job_path: &Path, reps: usize) -> Result<Vec<WorkflowRow>> {
    let job = Job::load(job_path)?;
    let mut w = Worker {
        pipe: Pipeline::new(),
        sent: [None; 9],
    };
    let t0 = Instant::now();
    w.run(&job)
        .with_context(|| format!("the first run on {}", job_path.display()))?;
    let inputs = w.pipe.inputs().cloned().context("no inputs")?;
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
    let mut rows = Vec::new();
    for (name, apply, recolour) in EDITS {
        let (mut t_rec, mut t_down) = (Vec::new(), Vec::new());
        let mut ran = Vec::new();
        for k in 0..reps.max(1) * 2 {
            let mut j = job.clone();
            apply(&mut j, k % 2 == 0);
            if recolour {
                let seg = w.pipe.segment().cloned().context("no segmentation")?;
                let p = &j.params.segment;
                let t = Instant::now();
                let (b, label, _) = scene::burr_preview(&seg, p.w1, p.w2, p.b_thr);
                scene::add_burr_modes(&mut scan, b, &label, p.b_thr, None);
                t_rec.push(t.elapsed().as_secs_f64());
            }
            let t = Instant::now();
            ran = w
                .run(&j)
                .with_context(|| format!("the run after '{name}'"))?;
            t_down.push(t.elapsed().as_secs_f64());
        }
        if recolour {
            rows.push(workflow_row(name, "recolour", vec![], &mut t_rec));
        }
        rows.push(workflow_row(name, "downstream", ran, &mut t_down));
    }
    Ok(rows)
}
