"""The suite's own rules (tests/conftest.py), each run on a tiny test file in a pytest subprocess
with this project's conftest and pytest configuration: skips are listed and fail CI, a unit test
that runs Ipopt fails, every test has a tier, HYBRIDOPT_TEST_MAX_ITER breaks convergence. The
subprocesses take seconds each, so these are in the solve tier, outside the edit loop."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
ROOT = TESTS.parent
DATA = TESTS / "data"


@pytest.fixture
def suite(pytester, monkeypatch):
    """A pytester directory with this project's conftest.py and pyproject.toml (addopts, markers)."""
    for var in ("CI", "HYBRIDOPT_TEST_MAX_ITER", "PYTEST_ADDOPTS"):
        monkeypatch.delenv(var, raising=False)
    pytester.makeconftest((TESTS / "conftest.py").read_text())
    pytester.makepyprojecttoml((ROOT / "pyproject.toml").read_text())
    return pytester


SKIPPING = """
import pytest

pytestmark = pytest.mark.unit


def test_feature():
    pytest.skip("feature not there yet")


def test_fine():
    assert 1 + 1 == 2
"""


@pytest.mark.solve
def test_skips_are_listed_and_fail_the_run_when_ci_is_true(suite, monkeypatch):
    suite.makepyfile(test_skipping=SKIPPING)
    suite.makepyfile(test_missing_dep="import pytest\npytest.importorskip('no_such_module_anywhere')\n")
    local = suite.runpytest_subprocess()
    local.assert_outcomes(passed=1, skipped=2)
    assert local.ret == pytest.ExitCode.OK  # outside CI a skip is allowed, but always listed (-rs)
    local.stdout.fnmatch_lines(["SKIPPED [[]1[]] test_skipping.py:*: feature not there yet"])
    local.stdout.fnmatch_lines(["SKIPPED [[]1[]] test_missing_dep.py:*could not import 'no_such_module*"])
    monkeypatch.setenv("CI", "true")
    ci = suite.runpytest_subprocess()
    ci.assert_outcomes(passed=1, skipped=2)
    assert ci.ret == pytest.ExitCode.TESTS_FAILED
    ci.stdout.fnmatch_lines(["*CI=true: 2 skipped test(s) fail the run*test_skipping.py::test_feature*"])


TIERED = """
import casadi as ca
import pytest


def rosenbrock(max_iter=3000):
    x = ca.SX.sym("x", 2)
    solver = ca.nlpsol("rosen", "ipopt", {"x": x, "f": (1 - x[0])**2 + 100 * (x[1] - x[0]**2)**2},
                       {"ipopt": {"print_level": 0, "sb": "yes", "max_iter": max_iter}, "print_time": False})
    return solver, solver(x0=[-1.2, 1.0])


@pytest.fixture(scope="module")
def solved():
    return rosenbrock()


@pytest.mark.solve
def test_solve_tier_may_run_ipopt():
    solver, sol = rosenbrock()
    assert abs(float(sol["x"][0]) - 1) < 1e-6


@pytest.mark.unit
def test_unit_tier_runs_ipopt():
    rosenbrock()


@pytest.mark.unit
def test_unit_tier_runs_ipopt_and_swallows_the_failure():
    try:
        rosenbrock()
    except BaseException:
        pass


@pytest.mark.unit
def test_unit_tier_uses_a_solving_fixture(solved):
    assert solved


@pytest.mark.unit
def test_unit_tier_may_probe_options():
    # hybridopt's option check builds an Ipopt solver that runs no iteration (max_iter 0)
    solver, _ = rosenbrock(max_iter=0)
    assert solver.stats()["iter_count"] == 0
"""


@pytest.mark.solve
def test_a_unit_test_that_runs_ipopt_fails(suite):
    suite.makepyfile(test_tiers=TIERED)
    result = suite.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, failed=2, errors=1)
    for name in ("test_unit_tier_runs_ipopt", "test_unit_tier_runs_ipopt_and_swallows_the_failure",
                 "test_unit_tier_uses_a_solving_fixture"):
        result.stdout.fnmatch_lines([f"test_tiers.py::{name} is marked unit but runs Ipopt "
                                     "(casadi.nlpsol('rosen', 'ipopt')); mark it solve*"])
    result.stdout.fnmatch_lines(["*ERROR at setup of test_unit_tier_uses_a_solving_fixture*"])


@pytest.mark.solve
def test_every_test_needs_exactly_one_tier(suite):
    suite.makepyfile(test_untiered="""
import pytest


def test_no_tier():
    assert True


@pytest.mark.unit
@pytest.mark.solve
def test_two_tiers():
    assert True


@pytest.mark.unit
@pytest.mark.slow
def test_slow_unit():
    assert True


@pytest.mark.unit
def test_fine():
    assert True
""")
    result = suite.runpytest_subprocess()
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*every test needs exactly one of the markers unit*",
                                 "*test_untiered.py::test_no_tier: no tier marker",
                                 "*test_untiered.py::test_two_tiers: both unit and solve",
                                 "*test_untiered.py::test_slow_unit: marked unit and slow*"])
    assert "test_fine" not in result.stderr.str()


@pytest.mark.solve
def test_max_iter_cap_makes_a_solving_test_fail_with_the_status(suite, monkeypatch):
    suite.makepyfile(test_brachistochrone=f"""
import pytest
from conftest import converged

import hybridopt

pytestmark = pytest.mark.solve


def test_brachistochrone_converges():
    sol = converged(hybridopt.load({str(DATA / "brachistochrone.yaml")!r}).solve(verify=False))
    assert abs(sol.phases[0].duration - 1.8016) < 2e-4
""")
    assert suite.runpytest_subprocess().ret == pytest.ExitCode.OK
    monkeypatch.setenv("HYBRIDOPT_TEST_MAX_ITER", "3")
    broken = suite.runpytest_subprocess()
    broken.assert_outcomes(failed=1)
    broken.stdout.fnmatch_lines(["*the solve did not converge: status 'Maximum_Iterations_Exceeded' "
                                 "after 3 iterations*"])


def _asserts(node: ast.AST, helpers: dict[str, ast.FunctionDef], depth: int = 0) -> bool:
    """Whether ``node`` asserts: an assert, pytest.raises/fail, or a call of a helper that does."""
    for sub in ast.walk(node):
        if isinstance(sub, ast.Assert):
            return True
        if isinstance(sub, ast.Call):
            f = sub.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if name in ("raises", "fail", "converged", "fnmatch_lines", "assert_outcomes"):
                return True
            if name in helpers and depth < 2 and _asserts(helpers[name], helpers, depth + 1):
                return True
    return False


@pytest.mark.unit
def test_every_test_function_asserts_something():
    silent = []
    for path in sorted(TESTS.glob("test_*.py")):
        tree = ast.parse(path.read_text())
        funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
        silent += [f"{path.name}::{name}" for name, fn in funcs.items()
                   if name.startswith("test_") and not _asserts(fn, funcs)]
    assert not silent, f"tests that can only fail by raising: {silent}"
