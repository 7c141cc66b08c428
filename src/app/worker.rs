//! The background job: one thread owns the [`Pipeline`] (its cache), takes
//! the newest job the app sends, runs it stage by stage and reports each
//! stage's status and, for every stage whose result changed, the layers and
//! summaries the app shows. A newer request cancels the running one (its
//! [`Progress`] flag); stages already cached are not recomputed, so an edit
//! of a late stage's parameter re-runs only that stage and the ones after.

use super::{plan_layers, scene};
use crate::planner::core::progress::{Progress, Stage, Task};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::pipeline::{Pipeline, Plan, StageStatus};
use crate::planner::stages::deform::{DeformInput, DeformOutput};
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::segment::SegmentOutput;
use crate::render::layers::Layer;
use eframe::egui;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

/// A job to run, tagged so the app can tell which edit a report answers.
pub struct Request {
    pub job: Job,
    pub progress: Progress,
    pub generation: u64,
    /// Which opened job it belongs to: reports of another job's run that
    /// arrive after a new job opened are dropped.
    pub job_epoch: u64,
    /// After the run, plan with every method for the comparison.
    pub compare: bool,
}

/// Where the worker's reports go, each tagged with its job's epoch.
pub type MsgSender = Sender<(u64, Msg)>;

/// One method's plan in the comparison table.
#[derive(Debug, Clone)]
pub struct MethodRow {
    pub method: Method,
    pub gate_passed: bool,
    pub pointcloud_rmse_mm: f64,
    pub length_mm: f64,
    pub cycle_time_s: f64,
    pub saving_pct: f64,
    /// Against ground truth, when the job has it: RMSE, max (mm), coverage.
    pub trajectory: Option<(f64, f64, f64)>,
    pub error: Option<String>,
}

/// What the background job reports.
pub enum Msg {
    /// What is running, fraction 0..1, message.
    Progress(Task, f64, String),
    /// A run started on this stage.
    Running(u64, Stage),
    /// Every stage's status after a run reached (or stopped at) a stage.
    Status(u64, Vec<(Stage, StageStatus)>),
    /// The run of this generation is over (whatever its outcome).
    Done(u64),
    Inputs(Arc<Inputs>),
    /// The same inputs (same content) with their files' pins as they are
    /// now: a file touched on disk but not changed.
    InputPins(Arc<Inputs>),
    /// The prepared scan's points and normals (robot frame), voxel size.
    Prep(Vec<Point3>, Vec<Vec3>, f64),
    Rigid {
        t_robot_from_part: Iso3,
        fitness: f64,
        rmse_mm: f64,
        deviation: Vec<f32>,
        /// Per iteration of the final local fit: (fitness, inlier RMSE mm).
        history: Vec<(f64, f64)>,
    },
    /// The segmentation, and per scan point B (NaN outside the band) and
    /// the label.
    Segment {
        seg: Arc<SegmentOutput>,
        b: Vec<f32>,
        label: Vec<u32>,
    },
    /// The deformed CADs' layers (NICP, TC-NICP) and a summary line each.
    Deform(Arc<DeformOutput>, Vec<Layer>, Vec<String>),
    /// The tolerance variants' ranking (variant and hybrid methods), or
    /// none (another method).
    Variants(Option<Arc<crate::planner::algorithms::variants::VariantOutput>>),
    /// The scan's distance to the variant of this rank (1-based), and
    /// whether to show it (the operator picked that variant).
    VariantDeviation(usize, Vec<f32>, bool),
    /// The plan: path, feed and burr-grid layers and its summary lines.
    Path(Box<Plan>, Vec<Layer>, Vec<String>),
    /// Every method's plan and its contact path layer.
    Compare(Vec<MethodRow>, Vec<Layer>),
}

/// Starts the worker thread; returns where to send requests.
pub fn spawn(tx: MsgSender, ctx: egui::Context) -> Sender<Request> {
    let (req_tx, req_rx) = channel::<Request>();
    std::thread::spawn(move || worker(req_rx, tx, ctx));
    req_tx
}

/// A progress sink that forwards to the app (and repaints it), with its
/// own cancel flag.
pub fn progress_for(tx: &MsgSender, epoch: u64, ctx: &egui::Context) -> Progress {
    let (tx, ctx) = (tx.clone(), ctx.clone());
    Progress::with_sink(move |stage, f, msg| {
        let _ = tx.send((epoch, Msg::Progress(stage, f, msg.to_string())));
        ctx.request_repaint();
    })
}

fn worker(rx: Receiver<Request>, tx: MsgSender, ctx: egui::Context) {
    let mut pipe = Pipeline::default();
    let mut sent: Sent = [None; 9];
    let mut epoch = None;
    while let Ok(mut req) = rx.recv() {
        // Only the newest request matters.
        while let Ok(r) = rx.try_recv() {
            req = r;
        }
        // A job opened (the same file again too): the app shows nothing of
        // the one before, so every stage's result goes to it anew.
        if epoch != Some(req.job_epoch) {
            sent = [None; 9];
            epoch = Some(req.job_epoch);
        }
        let send = |m: Msg| {
            let _ = tx.send((req.job_epoch, m));
            ctx.request_repaint();
        };
        let done = run(&mut pipe, &req, &mut sent, &send);
        if done && req.compare && !req.progress.is_cancelled() {
            compare(&pipe, &req, &send);
        }
        send(Msg::Done(req.generation));
    }
}

/// The cache key of each stage's result the app last received.
pub type Sent = [Option<u64>; 9];

/// Runs `req` stage by stage, reporting as it goes (for each stage whose
/// result is not the one last sent, its layers and summaries); true when
/// every stage is up to date. The worker thread's loop, and what
/// `deburr bench workflow` times.
pub fn run(pipe: &mut Pipeline, req: &Request, sent: &mut Sent, send: &dyn Fn(Msg)) -> bool {
    let (job, progress, g) = (&req.job, &req.progress, req.generation);
    for (k, &stage) in Stage::ALL.iter().enumerate() {
        if progress.is_cancelled() {
            return false;
        }
        send(Msg::Running(g, stage));
        let st = pipe.run(job, stage, progress);
        let ok = st.last().is_some_and(|(s, r)| {
            *s == stage && matches!(r, StageStatus::Ran { .. } | StageStatus::Cached)
        });
        send(Msg::Status(g, st));
        if !ok {
            return false;
        }
        let key = pipe.key(stage);
        if key == sent[k] {
            if stage == Stage::Inputs {
                if let Some(i) = pipe.inputs() {
                    send(Msg::InputPins(i.clone()));
                }
            }
            continue;
        }
        sent[k] = key;
        // Later stages' results are new too once this one changed.
        sent.iter_mut().skip(k + 1).for_each(|s| *s = None);
        report(pipe, job, stage, send);
    }
    true
}

/// Colours of the methods' paths in the comparison.
pub const METHOD_COLOURS: [(Method, [u8; 3]); 5] = [
    (Method::Rigid, [230, 80, 80]),
    (Method::Nicp, [240, 170, 50]),
    (Method::Tcnicp, [80, 200, 120]),
    (Method::Variants, [90, 150, 240]),
    (Method::Hybrid, [200, 110, 230]),
];

/// Plans with every method from one deform run (as `hybrid`, which makes
/// all five) on the cached segmentation, without touching the pipeline's
/// cache of the job's own method.
fn compare(pipe: &Pipeline, req: &Request, send: &dyn Fn(Msg)) {
    let (job, progress) = (&req.job, &req.progress);
    let (Some(inputs), Some(rigid), Some(seg)) = (pipe.inputs(), pipe.rigid(), pipe.segment())
    else {
        return;
    };
    let p = &job.params;
    progress.report(Task::Compare, 0.0, "deforming with every method");
    let d = match pipe.deform() {
        Some(d) if job.method == Method::Hybrid => d.clone(),
        _ => match crate::planner::stages::deform::run(
            &DeformInput {
                inputs,
                segment: seg,
                rigid: Some(rigid.as_ref()),
                scatter_mm: pipe
                    .prep()
                    .and_then(|p| p.sampling)
                    .map_or(0.0, |s| s.noise_mm),
            },
            &p.deform,
            &p.variants,
            Method::Hybrid,
            job.seed,
            progress,
        ) {
            Ok(d) => Arc::new(d),
            Err(e) => {
                send(Msg::Compare(
                    vec![MethodRow {
                        method: Method::Hybrid,
                        gate_passed: false,
                        pointcloud_rmse_mm: f64::NAN,
                        length_mm: 0.0,
                        cycle_time_s: 0.0,
                        saving_pct: 0.0,
                        trajectory: None,
                        error: Some(e.to_string()),
                    }],
                    Vec::new(),
                ));
                return;
            }
        },
    };
    let truth = load_truth(&job.cad.path);
    let mut rows = Vec::new();
    let mut layers = Vec::new();
    for (k, (m, rgb)) in METHOD_COLOURS.iter().enumerate() {
        if progress.is_cancelled() {
            return;
        }
        progress.report(
            Task::Compare,
            0.2 + 0.8 * k as f64 / 5.0,
            &format!("planning {m:?}"),
        );
        let Some(mr) = d.get(*m) else { continue };
        match crate::planner::pipeline::plan_method(inputs, rigid, seg, &d, *m, job, progress) {
            Ok(plan) => {
                let path = &plan.path;
                let (cycle_time_s, saving_pct) = plan.cycle_time();
                rows.push(MethodRow {
                    method: *m,
                    gate_passed: plan.export.gate.passed,
                    pointcloud_rmse_mm: mr.fit.pointcloud_rmse_mm,
                    length_mm: path.length_mm,
                    cycle_time_s,
                    saving_pct,
                    trajectory: truth.as_ref().map(|t| {
                        let te = crate::planner::eval::metrics::trajectory_error(path, t);
                        (te.rmse_mm, te.max_mm, te.coverage)
                    }),
                    error: None,
                });
                let pts: Vec<Point3> = (0..path.contact.len())
                    .map(|i| path.contact_robot(i))
                    .collect();
                layers.push(plan_layers::compare_layer(*m, &pts, path.closed, *rgb));
            }
            Err(e) => rows.push(MethodRow {
                method: *m,
                gate_passed: false,
                pointcloud_rmse_mm: mr.fit.pointcloud_rmse_mm,
                length_mm: 0.0,
                cycle_time_s: 0.0,
                saving_pct: 0.0,
                trajectory: None,
                error: Some(e.to_string()),
            }),
        }
    }
    progress.report(Task::Compare, 1.0, "done");
    send(Msg::Compare(rows, layers));
}

/// Sends what the app shows of one stage's (new) result.
fn report(pipe: &Pipeline, job: &Job, stage: Stage, send: &dyn Fn(Msg)) {
    let Some(inputs) = pipe.inputs().cloned() else {
        return;
    };
    match stage {
        Stage::Inputs => send(Msg::Inputs(inputs)),
        Stage::Prep => {
            if let Some(prep) = pipe.prep() {
                send(Msg::Prep(
                    prep.scan.cloud.points.clone(),
                    prep.scan.frames.normals.clone(),
                    prep.voxel_mm,
                ));
            }
        }
        Stage::Rigid => {
            if let Some(rigid) = pipe.rigid() {
                send(Msg::Progress(Task::View, 1.0, "deviation map".into()));
                let dev = scene::deviation_to_cad(&inputs, &rigid.t_robot_from_part, 10.0);
                let r = rigid.result();
                let (fitness, rmse_mm) = r.map_or((0.0, 0.0), |r| (r.fitness, r.inlier_rmse_mm));
                let history = r.map_or_else(Vec::new, |r| {
                    r.history
                        .iter()
                        .map(|h| (h.fitness, h.inlier_rmse_mm))
                        .collect()
                });
                send(Msg::Rigid {
                    t_robot_from_part: rigid.t_robot_from_part,
                    fitness,
                    rmse_mm,
                    deviation: dev,
                    history,
                });
            }
        }
        Stage::Segment => {
            if let Some(seg) = pipe.segment() {
                let (b, label) = scene::burr_values(seg);
                send(Msg::Segment {
                    seg: seg.clone(),
                    b,
                    label,
                });
            }
        }
        Stage::Deform => {
            if let (Some(seg), Some(d)) = (pipe.segment(), pipe.deform()) {
                let (layers, lines) = deform_layers(seg, d, &inputs, job);
                send(Msg::Deform(d.clone(), layers, lines));
                send(Msg::Variants(
                    d.variants.as_ref().map(|v| Arc::new(v.clone())),
                ));
            }
        }
        Stage::Path | Stage::Heights | Stage::Feed => {}
        Stage::Export => {
            if let Some(plan) = pipe.plan() {
                let layers = plan_layers::path_layers(&plan);
                let lines = plan.summary_lines();
                send(Msg::Path(Box::new(plan), layers, lines));
            }
        }
    }
}

/// The NICP and TC-NICP layers and a summary line each.
fn deform_layers(
    seg: &SegmentOutput,
    d: &DeformOutput,
    inputs: &Inputs,
    job: &Job,
) -> (Vec<Layer>, Vec<String>) {
    let ps = &seg.part;
    let t = ps.t_part_from_robot.inverse();
    let mut layers = Vec::new();
    let mut lines = Vec::new();
    for (m, key, label) in [
        (Method::Nicp, "deform.nicp", "NICP"),
        (Method::Tcnicp, "deform.tcnicp", "TC-NICP"),
    ] {
        if let Some(r) = d.get(m) {
            let mut ls = scene::deformed_layers(
                key,
                label,
                r,
                &inputs.cad,
                &ps.template.nodes,
                job.params.deform.template_spacing_mm,
                &t,
            );
            if m == Method::Nicp {
                ls.iter_mut().for_each(|l| l.visible = false);
            }
            layers.extend(ls);
            let rep = &r.deformation.report;
            lines.push(format!(
                "{label}: point-cloud RMSE {:.3} mm, |v| max {:.2} mm, {} of {} nodes at their bound",
                r.fit.pointcloud_rmse_mm, rep.max_displacement_mm, rep.projected_nodes, rep.nodes
            ));
            if let Some(vp) = &rep.view_placement {
                lines.push(format!("{label}: {}", vp.summary()));
            }
        }
    }
    lines.extend(d.warnings.iter().cloned());
    (layers, lines)
}

/// `ground_truth.json` beside a generated job (or its CAD), if there is one.
pub(crate) fn load_truth(
    file_beside: &std::path::Path,
) -> Option<crate::planner::synth::GroundTruth> {
    let p = file_beside.parent()?.join("ground_truth.json");
    serde_json::from_slice(&std::fs::read(p).ok()?).ok()
}
