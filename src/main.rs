use clap::Parser;
use deburr::cli::{self, Cli, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Cli::parse();
    let res = match args.command {
        Some(Command::Info { files, units, json }) => cli::info(&files, units, json),
        Some(Command::Synth(a)) => cli::synth_cmd(&a).map(|_| true),
        Some(Command::Bench { what }) => cli::bench_cmd(&what).map(|_| true),
        Some(Command::Register {
            source,
            target,
            units,
            method,
            global,
            voxel_mm,
            init,
            seed,
            json,
        }) => cli::register_cmd(
            &source,
            &target,
            units,
            &method,
            global,
            voxel_mm,
            init.as_deref(),
            seed,
            json.as_deref(),
        )
        .map(|_| true),
        Some(Command::Variants { job, json }) => {
            cli::variants_cmd(&job.unwrap_or_else(cli::demo_job), json.as_deref())
        }
        Some(Command::Plan { job, out, force }) => {
            let job = job.unwrap_or_else(cli::demo_job);
            match cli::plan(&job, &out, force) {
                Ok(cli::PlanOutcome::Written) => Ok(true),
                Ok(cli::PlanOutcome::Failed) => {
                    eprintln!("planning incomplete: a stage failed (see above)");
                    Ok(false)
                }
                Ok(cli::PlanOutcome::Refused) => return ExitCode::from(3),
                Ok(cli::PlanOutcome::Forced) => return ExitCode::from(4),
                Err(e) => Err(e),
            }
        }
        Some(Command::Remedy {
            job,
            n,
            report,
            scan,
        }) => cli::remedy_cmd(&job, n, report.as_deref(), scan.as_deref()).map(|_| true),
        Some(Command::Eval {
            part,
            corpus,
            merged,
            seeds,
            first_seed,
            noise_mm,
            stitch_mm,
            no_stitch_refine,
            no_place_views,
            remedies,
            deform_pct,
            scan_spacing_mm,
            sweep_seeds,
            jobs,
            out,
        }) => {
            let cond = deburr::planner::eval::cases::Condition {
                noise_mm,
                stitch_mm,
                deform_pct,
                scan_spacing_mm,
                stitch_refine: !no_stitch_refine,
                place_views: !no_place_views,
                remedies,
                merged,
                ..Default::default()
            };
            let sweep_seeds = if corpus.is_some() { 0 } else { sweep_seeds };
            cli::eval_cmd(
                &part,
                corpus.as_deref(),
                seeds,
                first_seed,
                cond,
                sweep_seeds,
                jobs,
                &out,
            )
        }
        None => {
            let files: Vec<std::path::PathBuf> = args.cad.into_iter().chain(args.scan).collect();
            open_app(args.job.unwrap_or_else(cli::demo_job), files)
        }
    };
    exit_code(res)
}

/// The process's exit status: 0 done, 2 incomplete, 130 interrupted
/// (Ctrl-C or SIGTERM, as a shell reports it), 1 any other error.
fn exit_code(res: anyhow::Result<bool>) -> ExitCode {
    match res {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(2),
        Err(e) => {
            eprintln!("error: {e:#}");
            let cancelled = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<deburr::planner::core::error::Error>(),
                    Some(deburr::planner::core::error::Error::Cancelled)
                )
            });
            if cancelled {
                ExitCode::from(130)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

#[cfg(feature = "gui")]
fn open_app(job: std::path::PathBuf, files: Vec<std::path::PathBuf>) -> anyhow::Result<bool> {
    deburr::app::run(job, files).map(|_| true)
}

#[cfg(not(feature = "gui"))]
fn open_app(_job: std::path::PathBuf, _files: Vec<std::path::PathBuf>) -> anyhow::Result<bool> {
    anyhow::bail!(
        "this build has no GUI (built without the `gui` feature); use a subcommand, see --help"
    )
}
