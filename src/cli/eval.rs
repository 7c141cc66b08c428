//! `deburr eval`: every method on generated parts against ground truth.

use crate::planner::core::progress::Progress;
use crate::planner::eval::cases::{self, CaseResult, CaseSource, Condition};
use crate::planner::eval::corpus as corpus_file;
use crate::planner::io;
use crate::planner::synth::PartKind;
use anyhow::{Context, Result};
use std::path::Path;

/// `deburr eval`: the table on stdout, `eval.json` and `report.html` in `out`.
#[allow(clippy::too_many_arguments)]
pub fn eval_cmd(
    part: &str,
    corpus: Option<&Path>,
    seeds: u64,
    first_seed: u64,
    cond: Condition,
    sweep_seeds: u64,
    jobs: Option<usize>,
    out: &Path,
) -> Result<bool> {
    let parts = case_sources(part, corpus)?;
    if seeds == 0 {
        anyhow::bail!("--seeds must be at least 1");
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let t0 = std::time::Instant::now();
    let progress = Progress::none();
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let (cases, failures) = run_cases(&parts, first_seed, seeds, &cond, jobs, &progress)?;
    let sweeps = if sweep_seeds > 0 {
        let seeds: Vec<u64> = (first_seed..first_seed + sweep_seeds).collect();
        cases::sweeps(PartKind::Cover, &seeds, &cond, &progress, &|m| {
            eprintln!("{m}")
        })?
    } else {
        Vec::new()
    };
    let table = cases::table(&cases);
    let per_part: Vec<(&str, Vec<CaseResult>)> = parts
        .iter()
        .map(|(p, _)| {
            let cs = cases.iter().filter(|c| c.part == p.name).cloned().collect();
            (p.name.as_str(), cs)
        })
        .collect();
    let corpus_table = corpus.map(|_| corpus_file::table(&parts, &cases, &failures));
    let mut by_part = serde_json::Map::new();
    for (name, cs) in &per_part {
        by_part.insert((*name).into(), cases::summary(cs));
    }
    let json = serde_json::json!({
        "condition": cond,
        "seeds": (first_seed..first_seed + seeds).collect::<Vec<_>>(),
        "summary": cases::summary(&cases),
        "by_part": by_part,
        "cases": cases,
        "sweeps": sweeps,
        "failures": failures,
        "corpus": corpus.map(|_| parts.iter().map(|(p, why)| serde_json::json!({
            "name": p.name,
            "cad": p.cad.as_ref().map(|c| c.path.display().to_string()),
            "why": why,
        })).collect::<Vec<_>>()),
        "corpus_table": corpus_table,
        "outcomes": outcomes(&cases),
        "seconds": t0.elapsed().as_secs_f64(),
    });
    let text = serde_json::to_string_pretty(&json)?;
    io::write_atomic(&out.join("eval.json"), |w| w.write_all(text.as_bytes()))?;
    let title = title(part, seeds, &cond);
    let html = crate::planner::eval::report::html(&title, &table, &cases, &sweeps);
    io::write_atomic(&out.join("report.html"), |w| w.write_all(html.as_bytes()))?;
    println!("{title}: {} cases", cases.len());
    if parts.len() > 1 {
        for (name, cs) in &per_part {
            println!("\n{name} ({} seeds):", cs.len());
            print!("{}", cases::table(cs));
        }
        println!("\nall parts:");
    }
    print!("{table}");
    if let Some(t) = &corpus_table {
        println!("\ncorpus, one row per part:");
        print!("{t}");
    }
    println!("\neach plan against the truth (wrong: RMSE > 0.5 mm, tool > 0.5 mm into the real part, or < 90 % of the reachable contour covered):");
    for l in crate::planner::eval::verdict::count_lines(&cases) {
        println!("  {l}");
    }
    for f in &failures {
        println!("failed: {f}");
    }
    println!(
        "wrote {} and {} ({:.0} s)",
        out.join("eval.json").display(),
        out.join("report.html").display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(failures.is_empty() && !cases.is_empty())
}

/// Every case's plan per method against the truth and the gate, with why
/// it is wrong where it is.
fn outcomes(cases: &[CaseResult]) -> serde_json::Value {
    use crate::planner::eval::verdict;
    cases
        .iter()
        .map(|c| {
            let m: serde_json::Map<String, serde_json::Value> = c
                .methods
                .iter()
                .map(|m| {
                    (
                        m.method.clone(),
                        serde_json::json!({
                            "outcome": verdict::outcome(c, m),
                            "wrong_because": verdict::wrong_because(c, m),
                            "reachable_coverage": verdict::reachable_coverage(c, m),
                        }),
                    )
                })
                .collect();
            serde_json::json!({ "part": c.part, "seed": c.seed, "methods": m })
        })
        .collect()
}

/// The parts a run evaluates: the corpus file's, or the generated families
/// `--part` names; each with why it is in the corpus.
fn case_sources(part: &str, corpus: Option<&Path>) -> Result<Vec<(CaseSource, String)>> {
    Ok(match (corpus, part) {
        (Some(f), _) => corpus_file::load(f)?,
        (None, "cover") => vec![(CaseSource::family(PartKind::Cover), String::new())],
        (None, "flange") => vec![(CaseSource::family(PartKind::Flange), String::new())],
        (None, "all") => vec![
            (CaseSource::family(PartKind::Cover), String::new()),
            (CaseSource::family(PartKind::Flange), String::new()),
        ],
        (None, other) => anyhow::bail!("--part must be cover, flange or all, not `{other}`"),
    })
}

/// Every part at every seed, `jobs` cases at once, with progress on
/// stderr: the cases that ran and what failed, in the parts' and seeds'
/// order whatever the number of jobs.
fn run_cases(
    parts: &[(CaseSource, String)],
    first_seed: u64,
    seeds: u64,
    cond: &Condition,
    jobs: usize,
    progress: &Progress,
) -> Result<(Vec<CaseResult>, Vec<String>)> {
    let total = parts.len() as u64 * seeds;
    let todo: Vec<(u64, &CaseSource, u64)> = parts
        .iter()
        .enumerate()
        .flat_map(|(k, (p, _))| {
            (0..seeds).map(move |s| (k as u64 * seeds + s + 1, p, first_seed + s))
        })
        .collect();
    let one = |&(n, p, seed): &(u64, &CaseSource, u64)| {
        eprintln!("[{n}/{total}] {} seed {seed}", p.name);
        let r = cases::run_case(p, seed, cond, progress);
        match &r {
            Ok(c) => {
                let tc = c.get("tcnicp").map_or(f64::NAN, |m| m.trajectory_rmse_mm);
                let rg = c.get("rigid").map_or(f64::NAN, |m| m.trajectory_rmse_mm);
                eprintln!(
                    "[{n}/{total}] {} seed {seed}: trajectory RMSE: TC-NICP {tc:.3} mm, rigid {rg:.3} mm",
                    p.name
                );
            }
            Err(e) => eprintln!("[{n}/{total}] {} seed {seed}: FAILED: {e}", p.name),
        }
        r.map_err(|e| format!("{} seed {seed}: {e}", p.name))
    };
    // `jobs` workers take the cases in order, each the next one left (a
    // long case does not hold the others back); the cases' own parallel
    // work shares the one thread pool.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<_>>> =
        todo.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..jobs.min(todo.len()) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(job) = todo.get(k) else { break };
                let r = one(job);
                if let Ok(mut slot) = slots[k].lock() {
                    *slot = Some(r);
                }
            });
        }
    });
    let results: Vec<_> = slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .ok()
                .flatten()
                .ok_or("a case's worker stopped".to_string())
        })
        .collect::<std::result::Result<_, _>>()
        .map_err(|e: String| anyhow::anyhow!(e))?;
    let (mut cases, mut failures) = (Vec::new(), Vec::new());
    for r in results {
        match r {
            Ok(c) => cases.push(c),
            Err(f) => failures.push(f),
        }
    }
    Ok((cases, failures))
}

/// The report's title: the parts, seeds and condition.
fn title(part: &str, seeds: u64, cond: &Condition) -> String {
    format!(
        "deburr evaluation: {} x {seeds} seeds, noise {} mm, stitching {} mm{}, deformation {} %",
        part,
        cond.noise_mm,
        cond.stitch_mm,
        if cond.stitch_refine {
            ""
        } else {
            " (not refined)"
        },
        cond.deform_pct
    ) + if cond.place_views {
        ""
    } else {
        ", views not placed"
    }
}
