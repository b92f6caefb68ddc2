//! `compile(problem, **options)`: `mpc_compile::dp::compile` with the GIL released, progress
//! forwarded to Python (a callback and the `lpvmpc` logger) and Ctrl-C polled while it runs;
//! then the table bytes `mpc-compile build` writes (`dp::encode_certified`: tree, tail
//! records, the certificate check).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use mpc_compile::dp::{
    self, BuildObserver, CheckpointMode, Checkpoints, CompileOptions, StageReport, UnitKey,
};
use mpc_compile::mplp::envelope::EnvelopeProgress;
use mpc_compile::table::{TreeOptions, WriteOptions};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::json_to_py;
use crate::errors::{value_error, CompileError};
use crate::problem::Problem;
use crate::table::Table;

/// The options of `mpc-compile build` as Python keywords, in one place: the only function
/// that maps them onto `CompileOptions` (a renamed field is fixed here).
#[allow(clippy::too_many_arguments)]
pub fn compile_options(
    row_screening: bool,
    max_stage_rows: usize,
    max_memory_gb: f64,
    max_work: f64,
    max_box_corners: u64,
    certify: bool,
    accept_bound: bool,
) -> PyResult<CompileOptions> {
    if !(max_memory_gb.is_finite() && max_memory_gb > 0.0) {
        return Err(value_error(format!(
            "max_memory: expected a positive number of GB, found {max_memory_gb}"
        )));
    }
    if !(max_work.is_finite() && max_work > 0.0) {
        return Err(value_error(format!(
            "max_work: expected a positive number, found {max_work}"
        )));
    }
    Ok(CompileOptions {
        row_screening,
        max_stage_rows,
        max_memory: (max_memory_gb * 1e9).round() as u64,
        max_work,
        max_box_corners,
        certify,
        accept_bound,
        ..CompileOptions::default()
    })
}

/// What the observer reports to the calling thread.
enum Event {
    StageStarted {
        stage: usize,
        horizon: usize,
    },
    Regions {
        regions: usize,
        pending: usize,
    },
    /// Past two states: a refinement round, or a merged first-stage region.
    Envelope {
        stage: usize,
        progress: EnvelopeProgress,
    },
    StageFinished(Box<StageReport>),
    Resumed {
        stage: usize,
        piece: usize,
        path: String,
    },
    Warning(String),
}

/// Unwinding payload of a build stopped from Python (Ctrl-C or an exception of the callback).
struct Cancelled;

/// Sends the build's events to the calling thread; stops the build (by unwinding out of
/// the observer call, without the panic hook) once `cancel` is set.
struct Forward {
    tx: mpsc::Sender<Event>,
    cancel: AtomicBool,
}

impl Forward {
    fn send(&self, e: Event) {
        if self.cancel.load(Ordering::Relaxed) {
            std::panic::resume_unwind(Box::new(Cancelled));
        }
        // The receiver lives until the build thread has been joined.
        let _ = self.tx.send(e);
    }
}

impl BuildObserver for Forward {
    fn stage_started(&self, stage: usize, horizon: usize) {
        self.send(Event::StageStarted { stage, horizon });
    }
    fn region_found(&self, regions: usize, pending: usize) {
        self.send(Event::Regions { regions, pending });
    }
    fn envelope_progress(&self, stage: usize, progress: &EnvelopeProgress) {
        self.send(Event::Envelope {
            stage,
            progress: *progress,
        });
    }
    fn stage_finished(&self, r: &StageReport) {
        self.send(Event::StageFinished(Box::new(r.clone())));
    }
    fn unit_resumed(&self, unit: UnitKey, path: &std::path::Path) {
        self.send(Event::Resumed {
            stage: unit.stage as usize,
            piece: unit.piece as usize,
            path: path.display().to_string(),
        });
    }
    fn warning(&self, message: &str) {
        self.send(Event::Warning(message.to_string()));
    }
}

/// Hands one event to the callback (a dict) and to the `lpvmpc` logger.
fn deliver(py: Python<'_>, progress: Option<&Bound<'_, PyAny>>, e: &Event) -> PyResult<()> {
    let logger = py
        .import("logging")?
        .call_method1("getLogger", ("lpvmpc",))?;
    let d = PyDict::new(py);
    let (level, message) = match e {
        Event::StageStarted { stage, horizon } => {
            d.set_item("event", "stage_started")?;
            d.set_item("stage", stage)?;
            d.set_item("horizon", horizon)?;
            (10, format!("stage {stage} started (horizon {horizon})"))
        }
        Event::Regions { regions, pending } => {
            d.set_item("event", "regions")?;
            d.set_item("regions", regions)?;
            d.set_item("pending", pending)?;
            (
                5,
                format!("{regions} regions found, {pending} pieces pending"),
            )
        }
        Event::Envelope { stage, progress } => {
            d.set_item("stage", stage)?;
            let level = match *progress {
                EnvelopeProgress::Round {
                    round,
                    simplices,
                    failing,
                    worst_excess,
                    samples,
                    seconds,
                } => {
                    d.set_item("event", "envelope_round")?;
                    d.set_item("round", round)?;
                    d.set_item("simplices", simplices)?;
                    d.set_item("failing", failing)?;
                    d.set_item("worst_excess", worst_excess)?;
                    d.set_item("samples", samples)?;
                    d.set_item("seconds", seconds)?;
                    10
                }
                EnvelopeProgress::Merged {
                    placed,
                    simplices,
                    regions,
                } => {
                    d.set_item("event", "envelope_merged")?;
                    d.set_item("placed", placed)?;
                    d.set_item("simplices", simplices)?;
                    d.set_item("regions", regions)?;
                    5
                }
            };
            (level, format!("stage {stage}: {progress}"))
        }
        Event::StageFinished(r) => {
            d.set_item("event", "stage_finished")?;
            d.set_item("stage", r.stage)?;
            d.set_item("piece", r.piece)?;
            d.set_item("regions", r.regions)?;
            d.set_item("seconds", r.seconds)?;
            let json = serde_json::to_value(r.as_ref()).map_err(|e| value_error(e.to_string()))?;
            d.set_item("report", json_to_py(py, &json)?)?;
            (
                20,
                format!(
                    "stage {} piece {}: {} Pólya rows -> {} after reduction, {} regions, {} value pieces, {:.2} s",
                    r.stage,
                    r.piece,
                    r.polya.rows_before_reduction,
                    r.polya.rows_after_reduction,
                    r.regions,
                    r.value_pieces,
                    r.seconds
                ),
            )
        }
        Event::Resumed { stage, piece, path } => {
            d.set_item("event", "resumed")?;
            d.set_item("stage", stage)?;
            d.set_item("piece", piece)?;
            d.set_item("path", path)?;
            (
                20,
                format!("stage {stage} piece {piece}: from checkpoint {path}"),
            )
        }
        Event::Warning(m) => {
            d.set_item("event", "warning")?;
            d.set_item("message", m)?;
            (30, m.clone())
        }
    };
    logger.call_method1("log", (level, message))?;
    if let Some(cb) = progress {
        cb.call1((d,))?;
    }
    Ok(())
}

/// Compile `problem` into a table, as `mpc-compile build` does (same options, same bytes).
///
/// Options (those of `build`): `tree` (point-location tree; `--no-tree` is `tree=False`),
/// `row_screening`, `max_stage_rows`, `max_memory` (GB), `max_work`, `max_box_corners`,
/// `certify`, `accept_bound`, `work_dir` and `resume` (checkpoints). `progress` is called with
/// one dict per event (`event` = "stage_started", "regions", "envelope_round",
/// "envelope_merged", "stage_finished", "resumed", "warning"); the events also go to `logging.getLogger("lpvmpc")`. The GIL is released while
/// compiling; Ctrl-C (or an exception raised by `progress`) stops the build at its next
/// event and is raised here. The build report is `table.report` (a dict).
#[pyfunction]
#[pyo3(signature = (problem, *, tree = true, row_screening = true,
    max_stage_rows = dp::DEFAULT_MAX_STAGE_ROWS,
    max_memory = dp::DEFAULT_MAX_MEMORY as f64 / 1e9,
    max_work = dp::DEFAULT_MAX_WORK,
    max_box_corners = dp::DEFAULT_MAX_BOX_CORNERS,
    certify = false, accept_bound = false, work_dir = None, resume = false, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn compile(
    py: Python<'_>,
    problem: &Problem,
    tree: bool,
    row_screening: bool,
    max_stage_rows: usize,
    max_memory: f64,
    max_work: f64,
    max_box_corners: u64,
    certify: bool,
    accept_bound: bool,
    work_dir: Option<PathBuf>,
    resume: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Table> {
    let mut options = compile_options(
        row_screening,
        max_stage_rows,
        max_memory,
        max_work,
        max_box_corners,
        certify,
        accept_bound,
    )?;
    let p = &problem.inner;
    if resume && work_dir.is_none() {
        return Err(value_error(
            "resume=True needs work_dir= (the directory of the build to resume)",
        ));
    }
    if let Some(dir) = &work_dir {
        if dir.exists() && !dir.is_dir() {
            return Err(value_error(format!(
                "work_dir '{}': a file of that name exists; give a directory",
                dir.display()
            )));
        }
        let mode = if resume {
            CheckpointMode::Resume
        } else {
            CheckpointMode::Write
        };
        options.checkpoints = Some(Checkpoints::new(dir, mode, p, &options).map_err(|e| {
            value_error(format!("work_dir '{}': cannot create: {e}", dir.display()))
        })?);
    }
    let (tx, rx) = mpsc::channel();
    let forward = Forward {
        tx,
        cancel: AtomicBool::new(false),
    };
    let options = &options;
    let (outcome, stop) = py.allow_threads(move || {
        let mut stop: Option<PyErr> = None;
        let forward = &forward;
        let outcome = std::thread::scope(|s| {
            let worker = s.spawn(|| dp::compile(p, options, forward));
            // The latest region count and the latest merge count, not yet delivered.
            let mut held_regions: Option<Event> = None;
            let mut held_merge: Option<Event> = None;
            let mut last_regions = Instant::now();
            loop {
                let finished = worker.is_finished();
                // Wait for an event (or 50 ms), then deliver everything queued in one GIL
                // hold; region and merge counts at most every 200 ms (the latest ones).
                let first = rx.recv_timeout(Duration::from_millis(50)).ok();
                let mut events: Vec<Event> = Vec::new();
                for e in first.into_iter().chain(rx.try_iter()) {
                    match e {
                        Event::Regions { .. } => held_regions = Some(e),
                        Event::Envelope {
                            progress: EnvelopeProgress::Merged { .. },
                            ..
                        } => held_merge = Some(e),
                        Event::StageFinished(_) => {
                            // A stale region count is dropped; the merge's last count is
                            // delivered (it says how many regions the merge made).
                            held_regions = None;
                            events.extend(held_merge.take());
                            events.push(e);
                        }
                        other => events.push(other),
                    }
                }
                if (held_regions.is_some() || held_merge.is_some())
                    && (last_regions.elapsed() >= Duration::from_millis(200) || finished)
                {
                    events.extend(held_merge.take());
                    events.extend(held_regions.take());
                    last_regions = Instant::now();
                }
                if stop.is_none() {
                    let r = Python::with_gil(|py| -> PyResult<()> {
                        for e in &events {
                            deliver(py, progress.as_ref().map(|b| b.bind(py)), e)?;
                        }
                        py.check_signals()
                    });
                    if let Err(e) = r {
                        stop = Some(e);
                        forward.cancel.store(true, Ordering::Relaxed);
                    }
                }
                if finished {
                    break;
                }
            }
            worker.join()
        });
        (outcome, stop)
    });
    // Ctrl-C or an exception of the callback wins, even over a build that finished meanwhile.
    if let Some(e) = stop {
        return Err(e);
    }
    let compiled = match outcome {
        Ok(Ok(c)) => c,
        Ok(Err(e)) => {
            return Err(CompileError::new_err(format!("{}: {e}", problem.source)));
        }
        Err(payload) => {
            if payload.is::<Cancelled>() {
                return Err(
                    stop.unwrap_or_else(|| PyKeyboardInterrupt::new_err("compile interrupted"))
                );
            }
            let what = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            return Err(PyRuntimeError::new_err(format!(
                "the compiler panicked (a bug): {what}"
            )));
        }
    };
    // As `mpc-compile build` writes it: the library's one encoding, which refuses a table
    // whose first-stage certificate fails.
    let write_options = WriteOptions {
        tree: tree.then(TreeOptions::default),
    };
    let built = dp::encode_certified(compiled, &write_options)
        .map_err(|e| CompileError::new_err(format!("{}: {e}", problem.source)))?;
    let (compiled, bytes) = (built.compiled, built.bytes);
    let report = serde_json::to_value(&compiled.report).map_err(|e| value_error(e.to_string()))?;
    let report = json_to_py(py, &report)?.unbind();
    Table::new(bytes, "compile()".into(), Some(report))
}
