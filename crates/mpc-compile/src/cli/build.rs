//! `mpc-compile build`.

use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use mpc_compile::dp::{
    self, BuildObserver, CheckpointMode, Checkpoints, CompileOptions, Compiled, StageReport,
    UnitKey,
};
use mpc_compile::table::{write_scheduled_table_tail, TreeOptions, WriteOptions};
use mpc_compile::tolerances::CERTIFY_ACCEPT;

use super::files::{create_output_dir, load_spec, write_output, Paths};

/// Progress bars on stderr (only drawn when stderr is a terminal).
pub(super) struct Bars {
    stages: ProgressBar,
    regions: ProgressBar,
    pieces: usize,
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
        }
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
    fn stage_finished(&self, r: &StageReport) {
        self.stages.inc(1);
        let piece = if self.pieces > 1 {
            format!(" piece {}", r.piece)
        } else {
            String::new()
        };
        self.stages.println(format!(
            "stage {}{piece}: {} Pólya rows -> {} after reduction, {} regions, {} value pieces, {:.2} s",
            r.stage,
            r.polya.rows_before_reduction,
            r.polya.rows_after_reduction,
            r.regions,
            r.value_pieces,
            r.seconds
        ));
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

/// Switches of `build` beyond its paths.
pub struct BuildFlags {
    /// Build the point-location tree.
    pub with_tree: bool,
    /// Screen Pólya row groups by their coefficients.
    pub row_screening: bool,
    /// Largest stage LP accepted (Pólya rows before reduction).
    pub max_stage_rows: usize,
    /// Largest estimated memory of a stage LP (bytes).
    pub max_memory: u64,
    /// Largest work of one stage LP (rows × columns²).
    pub max_work: f64,
    /// Largest number of corners of the mpLP parameter box.
    pub max_box_corners: u64,
    /// Certify every first-stage region; refuse to write a table that fails.
    pub certify: bool,
    /// Write an approximate table that reached its region budget, with its bound.
    pub accept_bound: bool,
    /// Work directory of checkpoints.
    pub work_dir: Option<std::path::PathBuf>,
    /// Use the valid checkpoints of `work_dir` instead of computing their units.
    pub resume: bool,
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

pub fn run(
    spec: &Path,
    output: &Path,
    report: Option<&Path>,
    export_mplp: Option<&Path>,
    flags: BuildFlags,
) -> anyhow::Result<ExitCode> {
    let problem = load_spec(spec)?;
    paths(
        spec,
        &problem,
        output,
        report,
        export_mplp,
        flags.work_dir.as_deref(),
    )
    .check()?;
    if let Some(t) = &problem.terminal_ingredients {
        eprintln!("{}", t.summary());
    }
    let BuildFlags {
        with_tree,
        row_screening,
        max_stage_rows,
        max_memory,
        max_work,
        max_box_corners,
        certify,
        accept_bound,
        work_dir,
        resume,
    } = flags;
    if resume && work_dir.is_none() {
        anyhow::bail!("--resume needs --work-dir DIR (the directory of the build to resume)");
    }
    if work_dir.is_some() && export_mplp.is_some() {
        // A unit read from its checkpoint has no mpLP to export.
        anyhow::bail!("--export-mplp cannot be combined with --work-dir; give one of them");
    }
    let mut options = CompileOptions {
        keep_stage_mplps: export_mplp.is_some(),
        no_row_screening: !row_screening,
        max_stage_rows,
        max_memory,
        max_work,
        max_box_corners,
        certify,
        accept_bound,
        ..CompileOptions::default()
    };
    if let Some(dir) = &work_dir {
        let mode = if resume {
            CheckpointMode::Resume
        } else {
            CheckpointMode::Write
        };
        options.checkpoints = Some(open_work_dir(dir, mode, &problem, &options)?);
    }
    let bars = Bars::new(problem.horizon, problem.scheduling.pieces.len());
    let compiled =
        dp::compile(&problem, &options, &bars).with_context(|| format!("{}", spec.display()))?;
    bars.finish();
    write_compiled(spec, &compiled, output, report, export_mplp, with_tree)
}

/// Write the table of `compiled` (last, so a failure never leaves a new table), its
/// report and exported mpLPs when asked; refuse a table whose certificate fails.
pub(super) fn write_compiled(
    spec: &Path,
    compiled: &Compiled,
    output: &Path,
    report: Option<&Path>,
    export_mplp: Option<&Path>,
    with_tree: bool,
) -> anyhow::Result<ExitCode> {
    let write_options = WriteOptions {
        tree: with_tree.then(TreeOptions::default),
    };
    let tail = compiled.tail();
    let bytes = write_scheduled_table_tail(&compiled.controller, &write_options, &tail)?;
    // The table is written last: a failed build (exit != 0) never leaves a new table.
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
        if !c.passed(CERTIFY_ACCEPT) {
            let gap = c
                .coverage
                .as_ref()
                .filter(|cov| !cov.passed())
                .and_then(|cov| cov.gap_point.as_ref())
                .map_or(String::new(), |x| format!(", uncovered ẑ {x:?}"));
            eprintln!(
                "error: {}: the first-stage regions fail their certificate (tolerance \
                 {CERTIFY_ACCEPT:e}; worst region {:?}, regions without multipliers \
                 {:?}{gap}); the table is not written",
                spec.display(),
                c.worst_primal_region,
                c.dual_failures
            );
            return Ok(ExitCode::from(1));
        }
    }
    write_output(&bytes, output)?;
    for (p, a) in compiled.report.approximation.iter().enumerate() {
        eprintln!(
            "approximate first stage{}: {} regions ({} triangles of {} samples merged; {} rounds, {} LPs, {:.2} s of which merging {:.2} s); \
             certified: cost <= optimum + max({:.3e}, {:.3e} × optimum){}",
            if compiled.report.approximation.len() > 1 {
                format!(" piece {p}")
            } else {
                String::new()
            },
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
