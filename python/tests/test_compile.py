import logging
import os
import signal
import threading
import time

import numpy as np
import pytest

import lpvmpc
from conftest import SPECS, TABLES, double_integrator


@pytest.mark.parametrize(
    "options, flags",
    [({}, []), (dict(tree=False), ["--no-tree"]), (dict(certify=True), ["--certify"]),
     (dict(row_screening=False), ["--no-row-screening"])],
)
def test_same_bytes_as_the_cli(tmp, cli, di_problem, options, flags):
    spec = tmp / "di.toml"
    di_problem.save_toml(spec)
    out = tmp / "di.bin"
    cli("build", spec, "-o", out, *flags)
    table = lpvmpc.compile(di_problem, **options)
    assert table.to_bytes() == out.read_bytes()


def test_stored_table_rebuilt_from_python():
    # `make tables` builds tables/*.bin with --certify.
    p = lpvmpc.Problem.from_toml(SPECS / "besselmann_lpv.toml")
    table = lpvmpc.compile(p, certify=True)
    assert table.to_bytes() == (TABLES / "besselmann_lpv.bin").read_bytes()
    assert table.report["table_regions"] == table.region_count
    assert table.report["first_stage_certificate"] is not None


def test_progress_callback_and_logging(di_problem, caplog):
    events = []
    with caplog.at_level(logging.INFO, logger="lpvmpc"):
        table = lpvmpc.compile(di_problem, progress=events.append)
    kinds = [e["event"] for e in events]
    assert kinds.count("stage_started") == 3 and kinds.count("stage_finished") == 3
    assert [e["stage"] for e in events if e["event"] == "stage_finished"] == [2, 1, 0]
    last = [e for e in events if e["event"] == "stage_finished"][-1]
    assert last["regions"] == table.region_count
    assert sum("regions" in r.getMessage() and "stage 0" in r.getMessage() for r in caplog.records) == 1


def three_states():
    """Three states, two vertex systems, N = 1: the approximate DP past two states."""
    return lpvmpc.Problem(
        A=[np.array([[0.9, 0.0, 0.0], [0.1, 0.85, 0.05], [0.0, 0.1, 0.8]]),
           np.array([[0.79, -0.14, 0.0], [0.24, 0.85, 0.05], [0.0, 0.15, 0.8]])],
        B=[np.array([[0.1], [1.0], [0.3]]), np.array([[0.2], [0.75], [0.5]])],
        state_lower=[-5] * 3, state_upper=[5] * 3, input_lower=[-1], input_upper=[1],
        Q=np.eye(3), R=[[0.1]], norm="inf", horizon=1, polya_degree=0, input_degree=1,
        vertex_penalty=0.001, cost_bound=1e4, tolerance_abs=0.01, tolerance_rel=0.01,
    )


def test_envelope_rounds_are_reported_past_two_states():
    events = []
    table = lpvmpc.compile(three_states(), progress=events.append)
    rounds = [e for e in events if e["event"] == "envelope_round"]
    assert [e["round"] for e in rounds] == list(range(1, len(rounds) + 1))
    assert all(e["stage"] == 0 for e in rounds)
    # The last round leaves no simplex above the tolerance; the samples only grow.
    assert rounds[-1]["failing"] == 0 and rounds[-1]["worst_excess"] == 0.0
    assert all(a["samples"] <= b["samples"] for a, b in zip(rounds, rounds[1:]))
    merged = [e for e in events if e["event"] == "envelope_merged"]
    assert merged, "the merge reports (at least its last region)"
    assert merged[-1]["placed"] == merged[-1]["simplices"]
    (piece,) = table.report["approximation"]
    assert merged[-1]["regions"] == piece["approximate_regions"]


def test_callback_exception_stops_the_compile(di_problem):
    class Stop(Exception):
        pass

    def cb(e):
        raise Stop(e["event"])

    with pytest.raises(Stop, match="stage_started"):
        lpvmpc.compile(di_problem, progress=cb)

    def at_the_end(e):
        if e["event"] == "stage_finished" and e["stage"] == 0:
            raise Stop("last")

    # Raised even though the build has finished by then.
    with pytest.raises(Stop, match="last"):
        lpvmpc.compile(di_problem, progress=at_the_end)


def test_ctrl_c_interrupts_cleanly():
    # A compile of about 35 s, interrupted by a real SIGINT after 0.5 s.
    p = lpvmpc.Problem.from_toml(SPECS.parents[1] / "crates/mpc-compile/benches/specs/ur5_fast_case2_edges.toml")
    threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        lpvmpc.compile(p)
    assert time.monotonic() - t0 < 5.0
    # The interpreter and the module still work.
    assert lpvmpc.compile(double_integrator()).region_count > 0


def test_work_limits_and_bad_options(di_problem):
    with pytest.raises(lpvmpc.CompileError, match="rows"):
        lpvmpc.compile(di_problem, max_stage_rows=10)
    with pytest.raises(ValueError, match="max_memory"):
        lpvmpc.compile(di_problem, max_memory=-1.0)
    with pytest.raises(ValueError, match="resume"):
        lpvmpc.compile(di_problem, resume=True)
    with pytest.raises(TypeError):
        lpvmpc.compile(di_problem, no_such_option=True)


def test_checkpoints_resume_gives_the_same_bytes(tmp, di_problem):
    first = lpvmpc.compile(di_problem, work_dir=tmp / "w")
    events = []
    again = lpvmpc.compile(di_problem, work_dir=tmp / "w", resume=True, progress=events.append)
    assert again.to_bytes() == first.to_bytes()
    assert any(e["event"] == "resumed" for e in events)


def test_approximate_table_reports_its_bound(tmp, cli):
    p = double_integrator(tolerance_rel=0.05, tolerance_abs=0.05)
    table = lpvmpc.compile(p)
    (a,) = table.approximation
    assert a is not None and a["tolerance_rel"] == 0.05
    assert a["bound_rel"] <= 0.05 + 1e-12 or a["bound_abs"] <= 0.05 + 1e-12
    assert table.region_count < lpvmpc.compile(double_integrator()).region_count
    spec = tmp / "a.toml"
    p.save_toml(spec)
    cli("build", spec, "-o", tmp / "a.bin")
    assert table.to_bytes() == (tmp / "a.bin").read_bytes()
