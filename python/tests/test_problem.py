import math

import numpy as np
import pytest

import lpvmpc
from conftest import SPECS, TABLES, double_integrator


def test_issue_example_constructs():
    p = double_integrator()
    assert (p.nz, p.nu, p.ntheta, p.nv, p.horizon) == (2, 1, 2, 0, 3)
    assert p.norm == "inf" and p.polya_degree == 1 and p.input_degree == 1
    assert p.name == "problem"
    np.testing.assert_array_equal(p.B[1], [[0.0], [0.5]])
    assert p.vertex_penalty == pytest.approx(1e-3)  # the spec's default


def test_default_cost_bound_is_the_rule_of_the_spec_docs():
    p = double_integrator()
    # N·(max_Z ‖Q z‖∞ + max_U ‖R u‖∞) + max_ZT ‖P z‖∞ = 3·(5 + 0.1) + 5 = 20.3 → 21.
    assert p.cost_bound == 21.0
    given = double_integrator(cost_bound=1e4)
    assert given.cost_bound == 1e4
    assert "cost_bound = 21.0" in p.to_toml()


def test_to_toml_round_trips(di_problem):
    back = lpvmpc.Problem.from_toml_str(di_problem.to_toml())
    assert back.spec_hash == di_problem.spec_hash
    assert back.to_toml() == di_problem.to_toml()


def test_from_toml_keeps_text_and_matches_stored_table(bess_problem, bess_table):
    assert bess_problem.to_toml() == (SPECS / "besselmann_lpv.toml").read_text()
    assert bess_problem.spec_hash == bess_table.spec_hash


def test_keywords_give_the_same_spec_as_toml(bess_problem):
    p = lpvmpc.Problem(
        name="besselmann_lpv",
        norm="inf",
        horizon=3,
        polya_degree=1,
        input_degree=1,
        vertex_penalty=0.001,
        cost_bound=1e4,
        A=[np.array([[0.85, 0.0], [0.25, 0.65]]), np.array([[0.85, 0.0], [-0.3, 0.65]])],
        B=[np.array([[1.0], [-1.0]]), np.array([[1.0], [1.0]])],
        state_lower=np.array([-10.0, -10.0]),
        state_upper=[8.0, 8.0],
        input_lower=[-0.5],
        input_upper=[1.0],
        Q=np.eye(2),
        R=[[0.01]],
        P=np.eye(2),
    )
    assert p.spec_hash == bess_problem.spec_hash


def test_polytope_sets_and_sections():
    p = double_integrator(
        state_lower=None,
        state_upper=None,
        state_A=np.vstack([np.eye(2), -np.eye(2)]),
        state_b=[5, 5, 5, 5],
        scheduling_pieces=[[0, 1]],
        scheduling_split=2,
        tolerance_rel=0.05,
    )
    box = double_integrator()
    a, b = p.state_set
    assert a.shape == (4, 2) and b.shape == (4,)
    assert len(p.pieces) == 2
    assert p.spec_hash != box.spec_hash


@pytest.mark.parametrize(
    "override, field, kind",
    [
        (dict(A=np.eye(2)), "A", "schema"),
        (dict(B=[np.zeros((3, 1)), np.zeros((2, 1))]), "B[0]", "dimension"),
        (dict(Q=np.array([[np.nan, 0], [0, 1]])), "Q", "value"),
        (dict(horizon=0), "horizon", "value"),
        (dict(horizon=None), "horizon", "schema"),
        (dict(norm=2), "norm", "schema"),
        (dict(state_lower=[6, 6]), "state", "value"),
        (dict(input_A=[[1.0]], input_b=[1.0]), "input_lower/input_upper/input_A/input_b", "schema"),
        (dict(horizon="three"), "horizon", "schema"),
    ],
)
def test_bad_keywords_name_the_keyword(override, field, kind):
    with pytest.raises(lpvmpc.SpecError) as e:
        double_integrator(**override)
    assert e.value.field.startswith(field), (e.value.field, str(e.value))
    assert e.value.kind == kind, str(e.value)
    assert str(e.value).startswith(e.value.field), str(e.value)


def test_unknown_keyword_and_unconvertible_value():
    with pytest.raises(TypeError, match="unexpected keyword 'horizn'"):
        double_integrator(horizn=3)
    with pytest.raises(TypeError, match="Q: expected numbers"):
        double_integrator(Q=object())


def test_from_toml_errors_name_file_line_field(tmp):
    bad = tmp / "bad.toml"
    bad.write_text((SPECS / "besselmann_lpv.toml").read_text().replace("horizon = 3", "horizon = 0"))
    with pytest.raises(lpvmpc.SpecError) as e:
        lpvmpc.Problem.from_toml(bad)
    assert e.value.toml_field == "problem.horizon" and e.value.line is not None
    assert str(e.value).startswith(f"{bad}:{e.value.line}:")
    with pytest.raises(lpvmpc.SpecError) as e:
        lpvmpc.Problem.from_toml(tmp / "missing.toml")
    assert e.value.kind == "io"
    with pytest.raises(lpvmpc.SpecError) as e:
        lpvmpc.Problem.from_toml_str("[problem\n", "x.toml")
    assert e.value.kind == "syntax"


def test_save_toml(tmp, di_problem):
    path = tmp / "p.toml"
    di_problem.save_toml(path)
    assert lpvmpc.Problem.from_toml(path).spec_hash == di_problem.spec_hash


def test_properties_are_numpy(bess_problem):
    assert isinstance(bess_problem.Q, np.ndarray) and bess_problem.Q.shape == (2, 2)
    assert bess_problem.A[1][1, 0] == -0.3
    assert len(bess_problem.pieces) == 1
    assert math.isclose(bess_problem.cost_bound, 1e4)
    assert "besselmann_lpv" in repr(bess_problem)
