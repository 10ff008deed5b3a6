"""Mesh refinement on the local error estimate; non-uniform meshes in the transcription."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import DATA, write_variant

import hybridopt
from hybridopt.errors import FileError

pytestmark = pytest.mark.solve

#: the linear hyper-sensitive problem's optimum, from its closed form x = a e^{√2 t} + b e^{-√2 t}
J_HYPER = 1.673093978412193


def _hyper(tmp_path, knots: int = 20, **transcription):
    path = write_variant(DATA / "hypersensitive.yaml", tmp_path, knots=knots,
                         transcription={"scheme": "hermite-simpson", **transcription})
    sol = hybridopt.load(path).solve(verify=False)
    assert sol.success
    return sol


def test_refinement_beats_a_uniform_mesh_on_the_hypersensitive_problem(tmp_path):
    sol = _hyper(tmp_path, 20, refine={"tol": 3e-7, "max_rounds": 4})
    record = sol.summary["refinement"]
    assert record["converged"]
    rounds = record["rounds"]
    assert rounds[0]["knots"] == 20 and len(rounds) >= 2
    for r in rounds:
        assert {"knots", "estimate", "iterations", "objective"} <= set(r)
    assert [r["estimate"] for r in rounds] == sorted((r["estimate"] for r in rounds), reverse=True)
    refined = rounds[-1]["knots"]
    assert refined == sol.summary["phases"][0]["knots"]
    assert abs(sol.summary["objective"] - J_HYPER) < 1e-5
    # the knots crowd into the boundary layers at both ends
    t = sol.phases[0].t
    h = np.diff(t)
    middle = h[np.searchsorted(t, 5.0) - 1]
    assert h[0] < 0.5 * middle and h[-1] < 0.5 * middle
    # the uniform mesh of the same accuracy
    uniform = None
    for knots in range(20, 80, 2):
        if abs(_hyper(tmp_path, knots).summary["objective"] - J_HYPER) < 1e-5:
            uniform = knots
            break
    assert uniform is not None and refined < uniform, (refined, uniform)
    print(f"hyper-sensitive |J - J*| < 1e-5: refined {refined} knots, uniform {uniform} knots")


def test_refinement_that_is_not_needed_solves_once(tmp_path):
    sol = _hyper(tmp_path, 20, refine={"tol": 1e-2})
    rounds = sol.summary["refinement"]["rounds"]
    assert len(rounds) == 1 and rounds[0]["knots"] == 20


def test_a_non_uniform_mesh_keeps_the_known_optimum(tmp_path):
    # Hermite–Simpson is exact on the block move's cubic optimum: J = 12 on any mesh
    problem = hybridopt.load(write_variant(DATA / "block_move.yaml", tmp_path))
    ph = problem.phases[0]
    mesh = np.sort(np.r_[0.0, 1.0, np.random.default_rng(1).uniform(0.02, 0.98, ph.knots - 1)])
    problem = replace(problem, phases=[replace(ph, mesh=tuple(mesh))])
    sol = problem.solve()
    assert sol.success
    assert sol.summary["objective"] == pytest.approx(12.0, abs=1e-8)
    assert np.allclose(np.diff(sol.phases[0].t), np.diff(mesh))
    assert sol.summary["residuals"]["max_defect"] < 1e-9
    assert sol.summary["verification"]["ok"], sol.summary["verification"]["message"]


def test_refine_options_are_checked(tmp_path):
    path = write_variant(DATA / "hypersensitive.yaml", tmp_path,
                         transcription={"refine": {"tol": -1, "rounds": 2}})
    with pytest.raises(FileError) as exc:
        hybridopt.load(path)
    text = str(exc.value)
    assert "transcription.refine.tol" in text and "positive" in text
    assert "unknown key 'rounds'" in text
