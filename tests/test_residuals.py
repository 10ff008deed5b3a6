"""The residual measurements see what is wrong with a trajectory (they can fail)."""

from __future__ import annotations

import copy

import pytest
from conftest import DATA, converged, write_variant

import hybridopt
from hybridopt.transcription.residuals import measure_hybrid

pytestmark = pytest.mark.solve


def _solved(tmp_path):
    problem = hybridopt.load(write_variant(DATA / "wall_bounce.yaml", tmp_path, "hermite-simpson"))
    tr = problem.transcribe()
    sol = converged(problem.solve(verify=False))
    trajs = tr.unpack(tr.pack([_as_traj(p, tr) for p in sol.phases]))
    return problem, trajs


def _as_traj(phase, tr):
    from hybridopt.transcription.phases import PhaseTrajectory

    return PhaseTrajectory(phase.index, phase.mode, phase.points_t, phase.points_X, phase.points_U,
                           phase.duration, tr.scheme.stride)


def _measure(problem, trajs):
    return measure_hybrid(problem.model, problem.scheme, trajs, problem.constraints,
                          problem.initial, problem.final, problem.periodic)


def test_a_solution_measures_clean(tmp_path):
    problem, trajs = _solved(tmp_path)
    r = _measure(problem, trajs)
    assert max(r.max_defect, r.max_jump_violation, r.max_guard_violation, r.max_boundary_violation) < 1e-8


def test_corruptions_are_seen(tmp_path):
    problem, trajs = _solved(tmp_path)
    bad = copy.deepcopy(trajs)
    bad[0].U[0, 5] += 1.0  # an input that the states do not follow
    assert _measure(problem, bad).max_defect > 1e-3
    bad = copy.deepcopy(trajs)
    bad[1].X[1, 0] += 0.1  # post-jump velocity off the jump map
    assert _measure(problem, bad).max_jump_violation > 0.09
    bad = copy.deepcopy(trajs)
    bad[0].X[0, -1] += 0.01  # misses the wall at the switch (guard 1 - x = 0)
    assert _measure(problem, bad).max_guard_violation > 0.009
    bad = copy.deepcopy(trajs)
    bad[-1].X[0, -1] += 0.2  # final x = 0 violated
    assert _measure(problem, bad).max_boundary_violation > 0.19


def test_periodic_offset(tmp_path):
    # a free-end block push made periodic in v with x advancing by 0.5: min ∫u² gives u = 0, v = 0.5
    problem = hybridopt.load(write_variant(DATA / "block_move.yaml", tmp_path, "hermite-simpson",
                                           final={}, initial={"x": 0}, periodic={"x": 0.5, "v": 0}))
    sol = converged(problem.solve(verify=False))
    assert abs(sol.summary["objective"]) < 1e-9
    assert abs(sol.phases[0].states["x"][-1] - 0.5) < 1e-9
    assert abs(sol.phases[0].states["v"][0] - 0.5) < 1e-9
