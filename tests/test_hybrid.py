"""Known answers solved from YAML through the public path (load -> solve), both schemes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import converged

pytestmark = pytest.mark.solve

SCHEMES = ["trapezoidal", "hermite-simpson"]


@pytest.mark.parametrize("scheme,tol", [("trapezoidal", 0.2), ("hermite-simpson", 1e-8)])
def test_min_effort_block_move_costs_12(solve_variant, scheme, tol):
    # 20 intervals: trapezoidal's O(h²) error is 0.117; Hermite–Simpson is exact on cubics
    sol = solve_variant("block_move", scheme)
    converged(sol)
    assert abs(sol.summary["objective"] - 12.0) < tol
    u = sol.phases[0].inputs["u"]
    t = sol.phases[0].t
    assert np.max(np.abs(u - (6 - 12 * t))) < (0.5 if scheme == "trapezoidal" else 1e-6)


@pytest.mark.parametrize("scheme,tol", [("trapezoidal", 2e-3), ("hermite-simpson", 2e-4)])
def test_brachistochrone_time_matches_dymos(solve_variant, scheme, tol):
    # dymos' documented optimum for (0,10) -> (10,5), g = 9.80665: T = 1.8016
    sol = solve_variant("brachistochrone", scheme)
    converged(sol)
    assert abs(sol.phases[0].duration - 1.8016) < tol
    assert abs(sol.summary["objective"] - sol.phases[0].duration) < 1e-9


@pytest.mark.parametrize("scheme,tol", [("trapezoidal", 0.03), ("hermite-simpson", 1e-3)])
def test_bryson_denham_costs_4(solve_variant, scheme, tol):
    sol = solve_variant("bryson_denham", scheme)
    converged(sol)
    assert abs(sol.summary["objective"] - 4.0) < tol
    x = sol.phases[0].states["x"]
    assert x.max() <= 1 / 9 + 1e-7
    # the state constraint is active on the middle third [3l, 1 - 3l]
    t = sol.phases[0].t
    mid = (t > 0.36) & (t < 0.64)
    assert np.all(np.abs(x[mid] - 1 / 9) < 1e-3)


@pytest.mark.parametrize("scheme,tol", [("trapezoidal", 0.06), ("hermite-simpson", 1e-7)])
def test_two_phase_wall_bounce_closed_form(solve_variant, scheme, tol):
    e = 0.5
    w_star = 1.5 * (1 + e) / (1 + e * e)
    j_star = 24 - 9 * (1 + e) ** 2 / (1 + e * e)
    sol = solve_variant("wall_bounce", scheme)
    converged(sol)
    assert abs(sol.summary["objective"] - j_star) < tol
    first, second = sol.phases
    assert abs(first.states["x"][-1] - 1.0) < 1e-8  # guard 1 - x = 0 at the switch
    assert abs(first.states["v"][-1] - w_star) < (0.05 if scheme == "trapezoidal" else 1e-6)
    assert abs(second.states["v"][0] + e * first.states["v"][-1]) < 1e-9  # jump map
    assert first.t[-1] == second.t[0]


@pytest.mark.parametrize("scheme", SCHEMES + ["radau"])
def test_free_durations_find_closed_form_event_times(solve_variant, scheme):
    g, e, h = 9.81, 0.8, 1.0
    sol = solve_variant("drop_bounce", scheme)
    converged(sol)
    t1 = math.sqrt(2 * h / g)
    assert abs(sol.phases[0].duration - t1) < 1e-8
    assert abs(sol.phases[1].duration - e * t1) < 1e-8
    assert abs(sol.phases[1].states["z"][-1] - e * e * h) < 1e-8


def test_radau_solves_block_move_exactly(solve_variant):
    sol = solve_variant("block_move", "radau")
    assert abs(converged(sol).summary["objective"] - 12.0) < 1e-8


def test_residuals_are_measured_on_the_solution(solve_variant):
    sol = converged(solve_variant("wall_bounce", "hermite-simpson"))
    r = sol.summary["residuals"]
    assert r["max_defect"] < 1e-8 and r["max_jump_violation"] < 1e-8
    assert r["max_guard_violation"] < 1e-8 and r["max_boundary_violation"] < 1e-8


def test_radau_first_input_is_tied_not_free(solve_variant):
    # with Radau nothing but the tie sees u at the phase's first knot; it must equal u(τ_1)
    sol = converged(solve_variant("block_move", "radau"))
    ph = sol.phases[0]
    assert abs(ph.points_U[0, 0] - ph.points_U[0, 1]) < 1e-9
    assert abs(ph.inputs["u"][0] - 6.0) < 0.5  # u = 6 - 12 t near t = 0
