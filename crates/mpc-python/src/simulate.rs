//! `simulate(...)`: one closed-loop run (`mpc_compile::simulation::simulate`, the function
//! behind `mpc-compile simulate`), or the table against a Python plant function; and the
//! partition polygons behind `plot_partition` (`mpc_compile::plot::scene`, as `mpc-compile
//! plot` draws them).

use mpc_compile::closed_loop::{closed_loop_cost, draw_sequence, ThetaDistribution};
use mpc_compile::plot::space::{in_z_space, zhat_map};
use mpc_compile::plot::{scene, Colouring, PlotOptions, Slice, Space};
use mpc_compile::simulation::{
    check_theta, project_onto_input_set, simulate as run, Disturbance, SimulationOptions, Step,
    StepStatus, ThetaSource, MAX_SIMULATION_STEPS,
};
use mpc_compile::table::read_back_scheduled;
use mpc_compile::tolerances::VERIFY_VIOLATION;
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use rand::SeedableRng;

use crate::arrays::{f64_array, np_flat, vector};
use crate::errors::{eval_error, value_error};
use crate::problem::Problem;
use crate::table::Table;

/// θ argument: one θ (constant), a sequence (steps × nθ), or the name of a distribution.
fn theta_source(py: Python<'_>, obj: &Bound<'_, PyAny>, nt: usize) -> PyResult<ThetaSource> {
    if let Ok(s) = obj.downcast::<PyString>() {
        let dist = match s.extract::<String>()?.as_str() {
            "simplex" => ThetaDistribution::Simplex,
            "vertices" => ThetaDistribution::Vertices,
            "pieces" => ThetaDistribution::Pieces,
            other => {
                return Err(value_error(format!(
                    "theta_sequence: {other:?} is not a distribution; give \"simplex\", \"vertices\", \"pieces\", one θ or an array (steps × {nt})"
                )))
            }
        };
        return Ok(ThetaSource::Random(dist));
    }
    let arr = f64_array(py, obj, "theta_sequence")?;
    let shape = arr.shape().to_vec();
    let data = arr.readonly().as_slice()?.to_vec();
    match shape.as_slice() {
        [k] if *k == nt => Ok(ThetaSource::Constant(data)),
        [_, k] if *k == nt => Ok(ThetaSource::Sequence(data.chunks(nt).map(<[f64]>::to_vec).collect())),
        _ => Err(value_error(format!(
            "theta_sequence: expected one θ of shape ({nt},) or a sequence of shape (steps, {nt}), found {shape:?}"
        ))),
    }
}

fn disturbance_of(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Disturbance> {
    let Some(obj) = obj else {
        return Ok(Disturbance::None);
    };
    if obj.is_none() {
        return Ok(Disturbance::None);
    }
    if let Ok(s) = obj.downcast::<PyString>() {
        return match s.extract::<String>()?.as_str() {
            "random" => Ok(Disturbance::Random),
            "worst" => Ok(Disturbance::WorstVertex),
            other => Err(value_error(format!(
                "disturbance: {other:?} is not one of None, \"random\", \"worst\" or a vector of nv numbers"
            ))),
        };
    }
    Ok(Disturbance::Constant(vector(py, obj, "disturbance", None)?))
}

/// Rows → (rows × n) array with NaN for a missing row value.
fn rows_or_nan(rows: impl Iterator<Item = Option<Vec<f64>>>, n: usize) -> (Vec<f64>, usize) {
    let mut data = Vec::new();
    let mut count = 0;
    for r in rows {
        match r {
            Some(v) if v.len() == n => data.extend(v),
            _ => data.extend(std::iter::repeat_n(f64::NAN, n)),
        }
        count += 1;
    }
    (data, count)
}

/// The dict of arrays of a run.
fn result_dict<'py>(
    py: Python<'py>,
    p: &mpc_compile::spec::Problem,
    steps: &[Step],
    total: f64,
    terminal: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = steps.len();
    let (z, _) = rows_or_nan(steps.iter().map(|s| Some(s.z.clone())), p.nz);
    let (u, _) = rows_or_nan(steps.iter().map(|s| s.u.clone()), p.nu);
    let (th, _) = rows_or_nan(steps.iter().map(|s| s.theta.clone()), p.ntheta);
    let (v, _) = rows_or_nan(steps.iter().map(|s| s.v.clone()), p.nv);
    d.set_item(
        "k",
        PyArray1::from_vec(py, steps.iter().map(|s| s.k as i64).collect()),
    )?;
    d.set_item("states", np_flat(py, z, n, p.nz)?)?;
    d.set_item("inputs", np_flat(py, u, n, p.nu)?)?;
    d.set_item("theta", np_flat(py, th, n, p.ntheta)?)?;
    d.set_item("disturbance", np_flat(py, v, n, p.nv)?)?;
    d.set_item(
        "stage_cost",
        PyArray1::from_vec(
            py,
            steps
                .iter()
                .map(|s| s.stage_cost.unwrap_or(f64::NAN))
                .collect(),
        ),
    )?;
    let np = py.import("numpy")?;
    let status: Vec<&str> = steps.iter().map(|s| s.status.as_str()).collect();
    d.set_item("status", np.call_method1("array", (status,))?)?;
    d.set_item(
        "fallback",
        np.call_method1(
            "array",
            (steps.iter().map(|s| s.fallback).collect::<Vec<_>>(),),
        )?,
    )?;
    d.set_item(
        "state_violation",
        PyArray1::from_vec(py, steps.iter().map(|s| s.state_violation).collect()),
    )?;
    d.set_item(
        "region_violation",
        PyArray1::from_vec(
            py,
            steps
                .iter()
                .map(|s| s.region_violation.unwrap_or(f64::NAN))
                .collect(),
        ),
    )?;
    d.set_item("total_cost", total)?;
    d.set_item("terminal_violation", terminal)?;
    let count = |st: StepStatus| steps.iter().filter(|s| s.status == st).count();
    d.set_item("inside", count(StepStatus::Inside))?;
    d.set_item("outside", count(StepStatus::Outside))?;
    d.set_item("infeasible", count(StepStatus::Infeasible))?;
    d.set_item("fallback_used", steps.iter().filter(|s| s.fallback).count())?;
    d.set_item(
        "clean",
        steps.iter().all(|s| {
            !s.fallback && s.status != StepStatus::Outside && s.status != StepStatus::Infeasible
        }),
    )?;
    Ok(d)
}

/// Run `table` in closed loop on the LPV model of `problem` (z+ = A(θ)z + B(θ)u + E(θ)v +
/// f(θ)), or on `plant(z, u, theta, k) -> z_next` when given, from `z0`.
///
/// `theta_sequence`: one θ (used at every step), an array (steps × nθ), or "simplex",
/// "vertices", "pieces" (drawn with `seed`). `disturbance` (model only): None, a vector of V,
/// "random" or "worst". `steps` defaults to the length of the sequence. With `fallback`, a
/// state outside the partition gets the least-violated region's law projected onto U.
/// Returns a dict of numpy arrays, one row per step k = 0..T (the last row is the final
/// state): "states", "inputs", "theta", "disturbance", "stage_cost" (NaN where nothing was
/// applied), "status" ("inside", "fallback", "outside", "infeasible", "end"), "fallback",
/// "state_violation", "region_violation", and "total_cost", counts and "clean".
#[pyfunction]
#[pyo3(signature = (table, problem, z0, theta_sequence, disturbance = None, steps = None, seed = 1, fallback = false, plant = None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    table: &Table,
    problem: &Problem,
    z0: &Bound<'py, PyAny>,
    theta_sequence: &Bound<'py, PyAny>,
    disturbance: Option<&Bound<'py, PyAny>>,
    steps: Option<usize>,
    seed: u64,
    fallback: bool,
    plant: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = &problem.inner;
    let t = table.view();
    if t.spec_hash() != p.canonical_hash() {
        return Err(value_error(format!(
            "the table was not built from this problem (table spec hash {}, problem {}): give the problem the table was compiled from",
            mpc_compile::spec::hex(&t.spec_hash()),
            mpc_compile::spec::hex(&p.canonical_hash())
        )));
    }
    let z0 = vector(py, z0, "z0", Some(p.nz))?;
    let theta = theta_source(py, theta_sequence, p.ntheta)?;
    let steps = match (&theta, steps) {
        (_, Some(s)) => s,
        (ThetaSource::Sequence(seq), None) => seq.len(),
        _ => {
            return Err(value_error(
                "steps: give steps= (the θ given is not a sequence)",
            ))
        }
    };
    if let ThetaSource::Sequence(seq) = &theta {
        if seq.len() < steps {
            return Err(value_error(format!(
                "theta_sequence: {} values for steps = {steps}: give at least {steps}",
                seq.len()
            )));
        }
    }
    let disturbance = disturbance_of(py, disturbance)?;
    let opts = SimulationOptions {
        z0,
        steps,
        theta,
        disturbance,
        seed,
        fallback,
    };
    match plant {
        None => {
            let r = py
                .allow_threads(|| run(p, t, &opts))
                .map_err(|e| value_error(format!("simulate: {e}")))?;
            result_dict(py, p, &r.steps, r.total_cost, r.terminal_violation)
        }
        Some(plant) => plant_run(py, t, p, &opts, plant),
    }
}

/// The table against a Python plant: per step the runtime's answer at (z_k, θ_k), as in
/// `simulation::simulate`, and z_{k+1} = plant(z_k, u_k, θ_k, k).
fn plant_run<'py>(
    py: Python<'py>,
    t: &mpc_runtime::Table<'_>,
    p: &mpc_compile::spec::Problem,
    opts: &SimulationOptions,
    plant: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    if opts.disturbance != Disturbance::None {
        return Err(value_error(
            "disturbance: not applied with plant= (the plant function makes its own)",
        ));
    }
    if opts.steps == 0 || opts.steps > MAX_SIMULATION_STEPS {
        return Err(value_error(format!(
            "steps must be in 1..={MAX_SIMULATION_STEPS}, found {}",
            opts.steps
        )));
    }
    let thetas: Vec<Vec<f64>> = match &opts.theta {
        ThetaSource::Constant(th) => vec![th.clone(); opts.steps],
        ThetaSource::Sequence(seq) => seq[..opts.steps].to_vec(),
        ThetaSource::Random(dist) => {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
            draw_sequence(p.ntheta, &p.scheduling.pieces, opts.steps, *dist, &mut rng)
        }
    };
    for (k, th) in thetas.iter().enumerate() {
        check_theta(t, th).map_err(|m| value_error(format!("θ at step {k}: {m}")))?;
    }
    let viol = |z: &[f64]| p.state_set.max_violation(z).max(0.0);
    let mut z = opts.z0.clone();
    let mut rows = Vec::new();
    let mut total = 0.0;
    let mut ended = false;
    for (k, th) in thetas.iter().enumerate() {
        let state_violation = viol(&z);
        let mut u = vec![0.0; p.nu];
        let r = if opts.fallback {
            t.evaluate_with_fallback(&z, th, &mut u)
        } else {
            t.evaluate(&z, th, &mut u)
        };
        let e = match r {
            Ok(e) => e,
            Err(mpc_runtime::EvalError::Outside { max_violation }) => {
                rows.push(Step {
                    k,
                    z: z.clone(),
                    u: None,
                    theta: Some(th.clone()),
                    v: None,
                    stage_cost: None,
                    status: StepStatus::Outside,
                    fallback: false,
                    state_violation,
                    region_violation: Some(max_violation),
                });
                ended = true;
                break;
            }
            Err(e) => return Err(eval_error(py, e)),
        };
        if e.fallback {
            u = project_onto_input_set(p, &u).map_err(|m| value_error(format!("step {k}: {m}")))?;
        }
        let cost = closed_loop_cost(p, std::slice::from_ref(&z), std::slice::from_ref(&u));
        total += cost;
        let status = if state_violation > VERIFY_VIOLATION {
            StepStatus::Infeasible
        } else if e.fallback {
            StepStatus::Fallback
        } else {
            StepStatus::Inside
        };
        let next = plant.call1((
            PyArray1::from_slice(py, &z),
            PyArray1::from_slice(py, &u),
            PyArray1::from_slice(py, th),
            k,
        ))?;
        let next = vector(py, &next, &format!("plant(...) at step {k}"), Some(p.nz))?;
        rows.push(Step {
            k,
            z: std::mem::replace(&mut z, next),
            u: Some(u),
            theta: Some(th.clone()),
            v: Some(Vec::new()),
            stage_cost: Some(cost),
            status,
            fallback: e.fallback,
            state_violation,
            region_violation: Some(e.violation),
        });
    }
    if !ended {
        let state_violation = viol(&z);
        let status = if state_violation > VERIFY_VIOLATION {
            StepStatus::Infeasible
        } else {
            StepStatus::End
        };
        rows.push(Step {
            k: thetas.len(),
            z: z.clone(),
            u: None,
            theta: None,
            v: None,
            stage_cost: None,
            status,
            fallback: false,
            state_violation,
            region_violation: None,
        });
    }
    let last = &rows.last().map(|s| s.z.clone()).unwrap_or_default();
    let terminal = p.terminal_set.max_violation(last).max(0.0);
    result_dict(py, p, &rows, total, terminal)
}

/// See `Table.partition_polygons`.
pub fn polygons<'py>(
    py: Python<'py>,
    table: &Table,
    piece: usize,
    space: &str,
    theta: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = read_back_scheduled(table.bytes())
        .map_err(|e| crate::errors::TableError::new_err(format!("decoding the table: {e}")))?;
    let pieces = s.pieces.len();
    let slice = Slice::default_for(s.nz).map_err(|e| value_error(e.to_string()))?;
    let (controller, space, piece) = match space {
        "zhat" => {
            if theta.as_ref().is_some_and(|t| !t.is_none()) {
                return Err(value_error(
                    "theta: only with space=\"z\" (ẑ-space regions do not depend on θ)",
                ));
            }
            if piece >= pieces {
                return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                    "piece {piece}: the table has {pieces} scheduling piece(s)"
                )));
            }
            (s.pieces[piece].controller.clone(), Space::Zhat, piece)
        }
        "z" => {
            let Some(theta) = theta.filter(|t| !t.is_none()) else {
                return Err(value_error(format!(
                    "space=\"z\" needs theta= (nθ = {} numbers on the simplex)",
                    s.ntheta
                )));
            };
            let theta = vector(py, &theta, "theta", Some(s.ntheta))?;
            let t = table.view();
            let th = t
                .normalise_theta(&theta)
                .map_err(|e| value_error(format!("theta: {e}")))?[..s.ntheta]
                .to_vec();
            let loc = t
                .locate_piece(&theta)
                .map_err(|e| value_error(format!("theta: {e}")))?;
            let (a, f) = zhat_map(&s.a_vertices, &s.f_vertices, &th);
            (
                in_z_space(&s.pieces[loc.piece].controller, &a, &f),
                Space::Z { theta: th },
                loc.piece,
            )
        }
        other => {
            return Err(value_error(format!(
                "space: {other:?}; give \"z\" or \"zhat\""
            )))
        }
    };
    let opts = PlotOptions {
        name: "table".into(),
        slice,
        colouring: Colouring::Law,
        grid: 1,
        trajectory: None,
        piece: (pieces > 1).then_some((piece, pieces)),
        space,
    };
    let sc = scene(&controller, &opts).map_err(|e| value_error(e.to_string()))?;
    let d = PyDict::new(py);
    let polys = pyo3::types::PyList::empty(py);
    for poly in &sc.polygons {
        let flat: Vec<f64> = poly.vertices.iter().flat_map(|v| [v[0], v[1]]).collect();
        polys.append((
            poly.region,
            poly.law,
            np_flat(py, flat, poly.vertices.len(), 2)?,
        ))?;
    }
    d.set_item("polygons", polys)?;
    d.set_item("view", (sc.view.x0, sc.view.x1, sc.view.y0, sc.view.y1))?;
    d.set_item("title", sc.title)?;
    d.set_item("x_label", sc.x_label)?;
    d.set_item("y_label", sc.y_label)?;
    d.set_item("piece", piece)?;
    Ok(d)
}
