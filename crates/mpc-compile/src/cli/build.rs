//! `mpc-compile build`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::ArgAction;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use mpc_compile::dp::{
    self, BuildError, BuildObserver, BuiltTable, CheckpointMode, Checkpoints, CompileOptions,
    FirstStageKind, StageReport, UnitKey,
};
use mpc_compile::mplp::envelope::EnvelopeProgress;
use mpc_compile::mplp::MplpOptions;
use mpc_compile::table::{TreeOptions, WriteOptions};

use super::files::{create_output_dir, load_spec, write_output, Paths};

/// Progress bars on stderr (only drawn when stderr is a terminal).
pub(super) struct Bars {
    stages: ProgressBar,
    regions: ProgressBar,
    pieces: usize,
    /// Also print the stages and the envelope's progress as lines (`--verbose`, with or
    /// without a terminal).
    verbose: bool,
}

impl Bars {
    pub(super) fn new(horizon: usize, pieces: usize) -> Self {
        let target = if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let multi = MultiProgress::with_draw_target(target);
        let stages = multi.add(ProgressBar::new((horizon * pieces) as u64));
        stages.set_style(
            ProgressStyle::with_template("stages  {bar:30} {pos}/{len} {msg}")
                .expect("static template"),
        );
        let regions = multi.add(ProgressBar::new_spinner());
        regions.set_style(
            ProgressStyle::with_template("regions {spinner} {msg}").expect("static template"),
        );
        Self {
            stages,
            regions,
            pieces,
            verbose: false,
        }
    }

    /// With `verbose`, the envelope's rounds and merge are also printed as lines.
    pub(super) fn verbose(self, verbose: bool) -> Self {
        Self { verbose, ..self }
    }
}

impl BuildObserver for Bars {
    fn stage_started(&self, stage: usize, _horizon: usize) {
        self.stages.set_message(format!("stage {stage}"));
        self.regions.set_message("0 found");
    }
    fn region_found(&self, regions: usize, pending: usize) {
        self.regions
            .set_message(format!("{regions} found, {pending} pieces pending"));
        self.regions.tick();
    }
    fn envelope_progress(&self, stage: usize, event: &EnvelopeProgress) {
        let print = match *event {
            EnvelopeProgress::Round { .. } => true,
            // Regions come by the thousand: a line every hundred, and the last.
            EnvelopeProgress::Merged {
                placed,
                simplices,
                regions,
            } => regions % 100 == 0 || placed == simplices,
        };
        let line = format!("stage {stage}: {event}");
        if self.verbose && print {
            self.stages.suspend(|| eprintln!("{line}"));
        }
        self.regions.set_message(line);
        self.regions.tick();
    }
    fn stage_finished(&self, r: &StageReport) {
        self.stages.inc(1);
        let piece = if self.pieces > 1 {
            format!(" piece {}", r.piece)
        } else {
            String::new()
        };
        let line = format!(
            "stage {}{piece}: {} Pólya rows -> {} after reduction, {} regions, {} value pieces, {:.2} s",
            r.stage,
            r.polya.rows_before_reduction,
            r.polya.rows_after_reduction,
            r.regions,
            r.value_pieces,
            r.seconds
        );
        if self.verbose {
            // Also without a terminal (a log of a long build).
            self.stages.suspend(|| eprintln!("{line}"));
        } else {
            self.stages.println(line);
        }
    }
    fn unit_resumed(&self, unit: UnitKey, path: &Path) {
        // Always shown (also without a terminal): which work was not redone.
        self.stages.suspend(|| {
            eprintln!(
                "stage {} piece {}{}: from checkpoint {}",
                unit.stage,
                unit.piece,
                unit.part.map_or(String::new(), |c| format!(" cell {c}")),
                path.display()
            )
        });
    }
    fn warning(&self, message: &str) {
        self.stages
            .suspend(|| eprintln!("mpc-compile: warning: {message}"));
    }
}

impl Bars {
    /// Clear the bars once the work is done.
    pub(super) fn finish(&self) {
        self.stages.finish_and_clear();
        self.regions.finish_and_clear();
    }
}

/// Arguments of `build`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Problem specification (see docs/spec.md).
    spec: PathBuf,
    /// Output table (written atomically).
    #[arg(short, long)]
    output: PathBuf,
    /// Also write a JSON report (per-stage rows, regions, value pieces, seconds).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write every stage's mpLP as DIR/stage_<j>.json (solve-mplp input format).
    #[arg(long, value_name = "DIR")]
    export_mplp: Option<PathBuf>,
    /// Do not build the point-location tree (the runtime then searches sequentially).
    #[arg(long = "no-tree", action = ArgAction::SetFalse)]
    tree: bool,
    /// Read every Pólya row in every LP instead of screening row groups by their
    /// coefficients (same solution, slower; for cross-checks and benchmarks).
    #[arg(long = "no-row-screening", action = ArgAction::SetFalse)]
    row_screening: bool,
    /// Refuse a stage whose LP would have more Pólya rows than this (before
    /// reduction; about 1 GB of memory per million rows).
    #[arg(long, default_value_t = mpc_compile::dp::DEFAULT_MAX_STAGE_ROWS)]
    max_stage_rows: usize,
    /// Refuse a stage whose LP is estimated to take more than this many GB (its Pólya
    /// rows × their columns, twice; docs/spec.md "Work limits").
    #[arg(long, value_name = "GB", default_value_t = mpc_compile::dp::DEFAULT_MAX_MEMORY as f64 / 1e9,
          value_parser = super::parse_gigabytes)]
    max_memory: f64,
    /// Refuse a stage one of whose LPs is estimated to take more than this many
    /// operations (Pólya rows × columns²; docs/spec.md "Work limits").
    #[arg(long, default_value_t = mpc_compile::dp::DEFAULT_MAX_WORK, value_parser = super::parse_work)]
    max_work: f64,
    /// Refuse a problem whose mpLP parameter box has more corners than this (2^nz; the
    /// region geometry lists them all).
    #[arg(long, default_value_t = mpc_compile::dp::DEFAULT_MAX_BOX_CORNERS)]
    max_box_corners: u64,
    /// Certify every first-stage region (law feasible at the region's vertices,
    /// optimal by LP duality; in the report); a failing table is not written.
    #[arg(long)]
    certify: bool,
    /// With `[approximation]`: when `max_regions` is reached before the tolerance,
    /// write the table with the bound it certifies instead of failing.
    #[arg(long)]
    accept_bound: bool,
    /// Write a checkpoint of every finished stage (per scheduling piece) into DIR, so a
    /// killed build can be resumed (docs/cluster.md).
    #[arg(long, value_name = "DIR")]
    work_dir: Option<PathBuf>,
    /// With --work-dir: use the valid checkpoints there instead of computing their
    /// stages again (an invalid one is recomputed, with a warning).
    #[arg(long)]
    resume: bool,
    /// Print the mpLP solver's progress and a final consistency check of each exploration
    /// on stderr, and past two states each refinement round and the merge of the envelope
    /// (diagnostics; the table is the same).
    #[arg(long)]
    verbose: bool,
}

impl Args {
    /// The compile options these arguments give (without the work directory's checkpoints).
    fn compile_options(&self) -> CompileOptions {
        CompileOptions {
            mplp: MplpOptions {
                verbose: self.verbose,
                ..MplpOptions::default()
            },
            keep_stage_mplps: self.export_mplp.is_some(),
            row_screening: self.row_screening,
            max_stage_rows: self.max_stage_rows,
            max_memory: (self.max_memory * 1e9) as u64,
            max_work: self.max_work,
            max_box_corners: self.max_box_corners,
            certify: self.certify,
            accept_bound: self.accept_bound,
            ..CompileOptions::default()
        }
    }
}

/// The write options of `build` and `merge`: the tree unless `--no-tree`.
pub(super) fn write_options(tree: bool) -> WriteOptions {
    WriteOptions {
        tree: tree.then(TreeOptions::default),
    }
}

/// The work directory's checkpoints for `problem` under `options` in `mode`; the error
/// names the directory.
pub(super) fn open_work_dir(
    dir: &Path,
    mode: CheckpointMode,
    problem: &mpc_compile::spec::Problem,
    options: &CompileOptions,
) -> anyhow::Result<Checkpoints> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!(
            "--work-dir '{}': a file of that name exists; give a directory",
            dir.display()
        );
    }
    if mode == CheckpointMode::Require && !dir.is_dir() {
        anyhow::bail!(
            "--work-dir '{}' does not exist; run `mpc-compile run-part` for every part of \
             `mpc-compile plan` first",
            dir.display()
        );
    }
    Checkpoints::new(dir, mode, problem, options)
        .map_err(|e| anyhow::anyhow!("--work-dir '{}': cannot create: {e}", dir.display()))
}

/// The file `--export-mplp` writes for stage `stage` of piece `piece`: one per stage, with
/// scheduling pieces one per stage and piece.
fn export_name(stage: usize, piece: usize, pieced: bool) -> String {
    if pieced {
        format!("stage_{stage}_piece_{piece}.json")
    } else {
        format!("stage_{stage}.json")
    }
}

/// The inputs and outputs of `build` and `merge` (spec, work directory, table, report,
/// exported mpLPs), for the one output check.
pub(super) fn paths(
    spec: &Path,
    problem: &mpc_compile::spec::Problem,
    output: &Path,
    report: Option<&Path>,
    export_mplp: Option<&Path>,
    work_dir: Option<&Path>,
) -> Paths {
    let mut paths = Paths::new()
        .input("SPEC", spec)
        .work_dir(work_dir)
        .output("-o", output)
        .output_opt("--report", report);
    if let Some(dir) = export_mplp {
        let pieces = problem.scheduling.pieces.len().max(1);
        for stage in 0..problem.horizon {
            for piece in 0..pieces {
                let file = dir.join(export_name(stage, piece, pieces > 1));
                paths = paths.output("--export-mplp", &file);
            }
        }
    }
    paths
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let spec = args.spec.as_path();
    let problem = load_spec(spec)?;
    let export_mplp = args.export_mplp.as_deref();
    paths(
        spec,
        &problem,
        &args.output,
        args.report.as_deref(),
        export_mplp,
        args.work_dir.as_deref(),
    )
    .check()?;
    if let Some(t) = &problem.terminal_ingredients {
        eprintln!("{}", t.summary());
    }
    if args.resume && args.work_dir.is_none() {
        anyhow::bail!("--resume needs --work-dir DIR (the directory of the build to resume)");
    }
    if args.work_dir.is_some() && export_mplp.is_some() {
        // A unit read from its checkpoint has no mpLP to export.
        anyhow::bail!("--export-mplp cannot be combined with --work-dir; give one of them");
    }
    let mut options = args.compile_options();
    if let Some(dir) = &args.work_dir {
        let mode = if args.resume {
            CheckpointMode::Resume
        } else {
            CheckpointMode::Write
        };
        options.checkpoints = Some(open_work_dir(dir, mode, &problem, &options)?);
    }
    let bars = Bars::new(problem.horizon, problem.scheduling.pieces.len()).verbose(args.verbose);
    let built = dp::build_table(&problem, &options, &write_options(args.tree), &bars);
    bars.finish();
    write_built(
        spec,
        built,
        &args.output,
        args.report.as_deref(),
        export_mplp,
    )
}

/// Write the outcome of [`dp::build_table`]: the exported mpLPs and the report when asked
/// (also for a table refused by its certificate, whose report holds the certificate), then
/// the table (last, so a failure never leaves a new table). A refused table is exit 1.
pub(super) fn write_built(
    spec: &Path,
    built: Result<BuiltTable, BuildError>,
    output: &Path,
    report: Option<&Path>,
    export_mplp: Option<&Path>,
) -> anyhow::Result<ExitCode> {
    let (compiled, table) = match built {
        Ok(BuiltTable { compiled, bytes }) => (compiled, Ok(bytes)),
        Err(BuildError::Certificate { failure, compiled }) => (*compiled, Err(failure)),
        Err(BuildError::Compile(e)) => {
            return Err(anyhow::Error::new(e).context(format!("{}", spec.display())))
        }
        Err(BuildError::Write(e)) => return Err(e.into()),
    };
    let compiled = &compiled;
    if let Some(dir) = export_mplp {
        create_output_dir(dir, "--export-mplp")?;
        let pieced = compiled.controller.pieces.len() > 1;
        for s in &compiled.stage_mplps {
            let name = export_name(s.stage, s.piece, pieced);
            write_output(&serde_json::to_vec(&s.mplp)?, &dir.join(name))?;
        }
    }
    if let Some(path) = report {
        write_output(&serde_json::to_vec_pretty(&compiled.report)?, path)?;
    }
    if let Some(c) = &compiled.report.first_stage_certificate {
        eprintln!("{}", c.summary());
    }
    let bytes = match table {
        Ok(bytes) => bytes,
        Err(failure) => {
            eprintln!("error: {}: {failure}", spec.display());
            return Ok(ExitCode::from(1));
        }
    };
    write_output(&bytes, output)?;
    for (p, piece) in compiled.report.approximation.iter().enumerate() {
        let which = if compiled.report.approximation.len() > 1 {
            format!(" piece {p}")
        } else {
            String::new()
        };
        let (choice, a) = (&piece.choice, &piece.report);
        if choice.first_stage == FirstStageKind::Exact {
            eprintln!(
                "first stage{which}: exact kept, {} regions, no more than the approximation's {} \
                 ({:.2} s); cost = optimum (bound 0)",
                a.regions, choice.approximate_regions, choice.exact_seconds
            );
            continue;
        }
        eprintln!(
            "approximate first stage{}: {} regions ({} triangles of {} samples merged; {} rounds, {} LPs, {:.2} s of which merging {:.2} s); \
             certified: cost <= optimum + max({:.3e}, {:.3e} × optimum){}",
            which,
            a.regions,
            a.triangles,
            a.samples,
            a.rounds,
            a.lps,
            a.seconds,
            a.merge_seconds,
            a.bound_abs,
            a.bound_rel,
            if a.within_tolerance {
                ""
            } else {
                " (budget reached before the tolerance; accepted with --accept-bound)"
            }
        );
    }
    if let Some(b) = &compiled.stage_bounds {
        let stages = compiled.report.stages.iter().filter(|s| s.stage >= 1);
        let certified: Vec<f64> = stages
            .filter_map(|s| s.approximation.as_ref()?.certificate.as_ref())
            .map(|c| c.certified_bound)
            .collect();
        eprintln!(
            "approximate stages: bounds e_j {:?} per piece (stage 1 first), total Σ_j max_P e_j \
             {:.3e} stored in the table{}",
            b.bounds,
            b.total(),
            if certified.is_empty() {
                String::new()
            } else {
                format!(
                    "; certified excess at most {:.3e} per stage",
                    certified.iter().fold(0.0f64, |a, &b| a.max(b))
                )
            }
        );
    }
    let r = &compiled.report;
    if let Some(note) = r.polya_degree_note() {
        eprintln!("mpc-compile: note: {note}");
    }
    eprintln!(
        "{}: {} regions, {} distinct laws, {} bytes, {:.2} s -> {}",
        r.name,
        r.table_regions,
        r.table_laws,
        bytes.len(),
        r.total_seconds,
        output.display()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::super::{Cli, Command};
    use super::Args;

    fn parse(extra: &[&str]) -> Args {
        let mut argv = vec!["mpc-compile", "build", "p.toml", "-o", "t.bin"];
        argv.extend_from_slice(extra);
        match Cli::try_parse_from(argv).unwrap().command {
            Command::Build(args) => args,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn flags_go_straight_to_the_compile_options() {
        let defaults = mpc_compile::dp::CompileOptions::default();
        let args = parse(&[]);
        assert!(args.tree);
        let o = args.compile_options();
        assert!(o.row_screening && !o.certify && !o.accept_bound && !o.keep_stage_mplps);
        assert!(!o.mplp.verbose);
        assert_eq!(o.max_stage_rows, defaults.max_stage_rows);
        assert_eq!(o.max_memory, defaults.max_memory);
        assert_eq!(o.max_work, defaults.max_work);
        assert_eq!(o.max_box_corners, defaults.max_box_corners);
        o.validate().unwrap();

        let args = parse(&[
            "--no-tree",
            "--no-row-screening",
            "--certify",
            "--accept-bound",
            "--verbose",
            "--max-stage-rows",
            "12",
            "--max-memory",
            "0.5",
            "--max-work",
            "3e9",
            "--max-box-corners",
            "64",
            "--export-mplp",
            "dir",
        ]);
        assert!(!args.tree);
        assert_eq!(super::write_options(args.tree).tree, None);
        let o = args.compile_options();
        assert!(!o.row_screening && o.certify && o.accept_bound && o.keep_stage_mplps);
        assert!(o.mplp.verbose);
        assert_eq!(o.max_stage_rows, 12);
        assert_eq!(o.max_memory, 500_000_000);
        assert_eq!(o.max_work, 3e9);
        assert_eq!(o.max_box_corners, 64);
        assert!(o.checkpoints.is_none());
    }
}
