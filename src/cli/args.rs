//! The command line: `deburr` and its subcommands (clap).

use crate::planner::io::Units;
use crate::planner::synth::PartKind;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "deburr",
    version,
    about = "Adaptive robotic deburring: CAD + scan -> validated ABB RAPID program.\nWith no subcommand, opens the app on the demo part (or, with --cad and --scan, a new job on your files)."
)]
pub struct Cli {
    /// Job file the app opens (default: the bundled demo part).
    #[arg(long, global = true)]
    pub job: Option<PathBuf>,
    /// Start a new job in the app on this CAD mesh (STL, PLY, OBJ): the New
    /// job window opens filled in (units, transform, tolerances to check).
    #[arg(long)]
    pub cad: Option<PathBuf>,
    /// The scan file(s) of the new job (with --cad).
    #[arg(long, num_args = 1..)]
    pub scan: Vec<PathBuf>,
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Format, counts, bounding box (mm) and units of mesh / point-cloud files.
    Info {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Units of the files: mm, m, in or auto (guess from the size).
        #[arg(long, default_value = "auto")]
        units: Units,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Generate a synthetic workpiece with ground truth and a ready job file:
    /// one of the two families, or any closed CAD mesh (--cad with its
    /// parting plane).
    Synth(SynthArgs),
    /// Benchmarks against the peers in ../shared/bench (run make_data.py first).
    Bench {
        #[command(subcommand)]
        what: BenchWhat,
    },
    /// Register one cloud onto another and print T_target_from_source.
    Register {
        #[arg(long)]
        source: PathBuf,
        #[arg(long)]
        target: PathBuf,
        /// Units of both files: mm, m, in or auto.
        #[arg(long, default_value = "auto")]
        units: Units,
        /// Local method: icp, plane or gicp.
        #[arg(long, default_value = "gicp")]
        method: String,
        /// Run FPFH + RANSAC global registration first.
        #[arg(long)]
        global: bool,
        /// Voxel for downsampling both clouds, mm (default: the source's
        /// median point spacing, at least 1 mm).
        #[arg(long)]
        voxel_mm: Option<f64>,
        /// Initial T_target_from_source: a file with a row-major 4x4 (16 numbers, units of the inputs).
        #[arg(long)]
        init: Option<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Write the result as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Rank the job's tolerance variants (Kuss 2016) against its scan: the
    /// pipeline up to segmentation, then each variant matched by GICP.
    Variants {
        job: Option<PathBuf>,
        /// Write the influence report and the ranking as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Run the planner on a job file (default: the demo part) and write its
    /// results. The program is written only when every plan check passes;
    /// otherwise report.json says why and the exit status is 3.
    Plan {
        /// The job file (TOML: CAD, scans, picks, tolerances, parameters).
        job: Option<PathBuf>,
        /// The output folder: the run's whole set (program.mod,
        /// trajectory.csv, report.json and each stage's files) replaces what
        /// an earlier run left there. A folder holding other files is refused.
        #[arg(long)]
        out: PathBuf,
        /// Write the program even when the gate refuses the plan, each
        /// failed check as a comment at its top (exit status 4).
        #[arg(long)]
        force: bool,
    },
    /// The ways forward from a refused plan: lists them (no N), or applies
    /// remedy N to the job file (the file as it was kept beside it as
    /// JOB.bak). Read from a run's report.json with --report, else the job
    /// is planned again in memory to list them.
    Remedy {
        /// The job file.
        job: PathBuf,
        /// The remedy to apply, as listed (1-based); none: list them.
        n: Option<usize>,
        /// A run's report.json to read the remedies from.
        #[arg(long)]
        report: Option<PathBuf>,
        /// The new scan a view or rescan remedy asks for (in the scanner
        /// frame): a view's is added to the job as one more view, a
        /// rescan's replaces the job's scans.
        #[arg(long)]
        scan: Option<PathBuf>,
    },
    /// Every method (rigid, nicp, tcnicp, variants, hybrid) through the
    /// whole pipeline on generated parts, against their ground truth.
    Eval {
        /// cover, flange or all.
        #[arg(long, default_value = "all")]
        part: String,
        /// Run the parts of this corpus file instead (`corpus/corpus.toml`:
        /// real CAD files with their parting planes); no sweeps.
        #[arg(long)]
        corpus: Option<PathBuf>,
        /// The scans as one file each, without view index or viewpoints.
        #[arg(long)]
        merged: bool,
        /// Seeds per part (1, 2, ...; see --first-seed).
        #[arg(long, default_value_t = 10)]
        seeds: u64,
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Scanner noise sigma, mm.
        #[arg(long, default_value_t = 0.05)]
        noise_mm: f64,
        /// Per-view stitching error, mm (rotation scaled along).
        #[arg(long, default_value_t = 0.1)]
        stitch_mm: f64,
        /// Turn the prep stage's stitching refinement off (the stitching
        /// error stays in the data).
        #[arg(long)]
        no_stitch_refine: bool,
        /// TC-NICP and the hybrid deform to the scan as stitched, without
        /// placing the views on the tolerance model first (ablation).
        #[arg(long)]
        no_place_views: bool,
        /// Also apply a refused TC-NICP plan's remedies as an operator
        /// would (the truth choosing between poses): the row tcnicp+1.
        #[arg(long)]
        remedies: bool,
        /// Largest dimensional error of the real parts, %.
        #[arg(long, default_value_t = 3.0)]
        deform_pct: f64,
        /// Scan point spacing, mm (coarser is faster).
        #[arg(long, default_value_t = 0.5)]
        scan_spacing_mm: f64,
        /// Also sweep noise, stitching, deformation and burr size on the
        /// cover, with this many seeds per value (0: no sweeps).
        #[arg(long, default_value_t = 1)]
        sweep_seeds: u64,
        /// Cases planned at once (default: one per core). Each case is
        /// independent, so the results are the same for any number; memory
        /// grows with it (a corpus case needs up to about 1.5 GB).
        #[arg(long)]
        jobs: Option<usize>,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
pub enum BenchWhat {
    /// Voxel, normals, FPFH, RANSAC, point-to-plane ICP and GICP on the peer data.
    Register {
        /// Folder of make_data.py's output (default: $BENCH_DATA, else deburr-bench in the temp folder).
        #[arg(long)]
        data: Option<PathBuf>,
        #[arg(long, default_value_t = 5)]
        reps: usize,
        #[arg(long, value_delimiter = ',', default_value = "scan_100k,scan_1M")]
        scans: Vec<String>,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Plain NICP and TC-NICP: on peers.py's template_5k case (when its data
    /// is there) and on a generated cover.
    Deform {
        /// Folder of make_data.py's output (default: $BENCH_DATA, else deburr-bench in the temp folder).
        #[arg(long)]
        data: Option<PathBuf>,
        #[arg(long, default_value_t = 5)]
        reps: usize,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The variant method's time against the number of variants (5 to 75)
    /// on a generated cover.
    Variants {
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The whole plan as `deburr plan JOB --out DIR --force` runs it, a
    /// process per run: the demo (or --on JOB) and the cover scanned with
    /// about 1M points, one warm-up then `reps` runs, with each stage's
    /// median and the peak memory.
    Plan {
        #[arg(long, default_value_t = 5)]
        reps: usize,
        /// Job file (default: the bundled demo part).
        #[arg(long = "on")]
        on: Option<PathBuf>,
        /// Time this deburr executable's `plan` instead of this one's (an
        /// older build, to compare on the same machine).
        #[arg(long)]
        exe: Option<PathBuf>,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The placement search (issue 39): the export stage on a job (default:
    /// the demo) with the arm's base in place and moved 400 mm behind the
    /// program, the search at 7x9 to 52x72 rings x bearings.
    Placement {
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Job file (default: the bundled demo part).
        #[arg(long = "on")]
        on: Option<PathBuf>,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The app's edit-to-result latency on a job (default: the demo): after
    /// a change of B_thr, w1, w2, the safety factor or the feed table, the
    /// time to recolour the burr mask (from the last features) and to
    /// re-run the pipeline's downstream stages from its cache.
    #[cfg(feature = "gui")]
    Workflow {
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Job file (default: the bundled demo part).
        #[arg(long = "on")]
        on: Option<PathBuf>,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Frame time of the 3D view (points splatted, headless wgpu; software
    /// adapters such as lavapipe work).
    #[cfg(feature = "gui")]
    Render {
        /// Point counts to draw.
        #[arg(long, value_delimiter = ',', default_value = "315000,1000000,5000000")]
        points: Vec<usize>,
        /// Frame size, px.
        #[arg(long, default_value_t = 1280)]
        width: u32,
        #[arg(long, default_value_t = 800)]
        height: u32,
        #[arg(long, default_value_t = 10)]
        frames: usize,
        /// Point budget of a moving camera's frame (the app's default).
        #[arg(long, default_value_t = crate::bench::LOD_POINTS)]
        lod_points: u32,
    },
}

/// `deburr synth`'s options.
#[derive(Args, Debug)]
pub struct SynthArgs {
    #[arg(long, value_enum, default_value = "cover")]
    pub part: PartKind,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long)]
    pub out: PathBuf,
    /// Job file name: OUT/NAME.deburr.toml (default: the part's or CAD file's name).
    #[arg(long)]
    pub name: Option<String>,
    /// Generate from this closed CAD mesh (STL, PLY, OBJ) instead of a family;
    /// needs --plane-point and --plane-normal.
    #[arg(long)]
    pub cad: Option<PathBuf>,
    /// Units of the CAD file: mm, m, in or auto (guess from the size).
    #[arg(long, default_value = "auto")]
    pub units: Units,
    /// A point on the parting plane, mm in the CAD's frame: X,Y,Z.
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub plane_point: Option<[f64; 3]>,
    /// The parting plane's normal (the mould's opening direction): X,Y,Z.
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub plane_normal: Option<[f64; 3]>,
    /// The drawing's tolerances (a tolerances TOML, as a job's [tolerances]);
    /// default ±3 % on the bounding box's dimensions, 0.5 mm profile.
    #[arg(long)]
    pub tolerances: Option<PathBuf>,
    /// Write the scan as one stitched file: no view index, no viewpoints.
    #[arg(long)]
    pub merged: bool,
    /// Scanner noise sigma, mm.
    #[arg(long, default_value_t = 0.05)]
    pub noise_mm: f64,
    /// Per-view stitching error, mm.
    #[arg(long, default_value_t = 0.1)]
    pub stitch_mm: f64,
    /// Per-view stitching error, degrees.
    #[arg(long, default_value_t = 0.05)]
    pub stitch_deg: f64,
    /// Largest dimensional error of the real part, %.
    #[arg(long, default_value_t = 3.0)]
    pub deform_pct: f64,
    /// Number of scanner viewpoints.
    #[arg(long, default_value_t = 5)]
    pub views: usize,
    /// Scan point spacing on the part, mm.
    #[arg(long, default_value_t = 0.5)]
    pub scan_spacing_mm: f64,
}

/// `X,Y,Z` as three finite numbers.
fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("expected X,Y,Z (three numbers): {e}"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => Err(format!("expected X,Y,Z (three finite numbers), got {s:?}")),
    }
}
