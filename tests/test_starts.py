"""Multi-start guesses: perturbed, yet at the boundary values, in the bounds, reproducible."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DATA, ROOT

from hybridopt.output.files import read_csv
from hybridopt.study.overrides import load_with_overrides, parse_set
from hybridopt.study.starts import perturbed_guess, start_rng
from hybridopt.study.worker import PointTask, solve_point

pytestmark = pytest.mark.solve

BRACH = DATA / "brachistochrone.yaml"


def test_a_hybrid_guess_keeps_boundary_values_and_bounds(tmp_path):
    problem = load_with_overrides(BRACH)
    a = read_csv(perturbed_guess(problem, start_rng(0, 0, 1), tmp_path / "a.csv")).columns
    b = read_csv(perturbed_guess(problem, start_rng(0, 0, 1), tmp_path / "b.csv")).columns
    c = read_csv(perturbed_guess(problem, start_rng(0, 0, 2), tmp_path / "c.csv")).columns
    assert np.array_equal(a["x"], b["x"]) and not np.allclose(a["x"], c["x"])  # seeded, and random
    assert (a["x"][0], a["y"][0], a["v"][0]) == pytest.approx((0, 10, 0), abs=1e-12)
    assert (a["x"][-1], a["y"][-1]) == pytest.approx((10, 5), abs=1e-12)
    linear = np.linspace(0, 10, len(a["x"]))
    assert np.max(np.abs(a["x"] - linear)) > 0.1  # a real perturbation of the straight line
    assert 0.5 <= a["t"][-1] <= 10 and np.all((a["theta"] >= 0.01) & (a["theta"] <= 3.13))


def test_a_contact_guess_draws_the_free_horizon_from_its_bounds(tmp_path):
    problem = load_with_overrides(ROOT / "configs" / "brick_push.yaml",
                                  [parse_set("horizon.duration=[0.1, 2.0]")])
    g = read_csv(perturbed_guess(problem, start_rng(0, 0, 1), tmp_path / "g.csv")).columns
    assert 0.1 <= g["t"][-1] <= 2.0 and g["t"][-1] != pytest.approx(1.05)
    assert (g["x"][0], g["x"][-1]) == pytest.approx((0, 1), abs=1e-12)
    assert np.all(np.abs(g["fx"]) <= 20) and np.ptp(g["fx"]) > 0


def test_every_start_of_the_brachistochrone_finds_its_minimum_time(tmp_path):
    """The dymos brachistochrone: T* = 1.8016 s, from the linear guess and 3 perturbed ones."""
    task = PointTask(file=str(BRACH), index=0, label={}, overrides=[parse_set("output.plot=false")],
                     out=str(tmp_path / "p"), key="k", run="r", multistart=4, seed=3)
    summary = solve_point(task)
    ms = summary["multistart"]
    assert summary["success"] and ms["converged"] == 4 and ms["starts"] == 4
    assert ms["objective_min"] == pytest.approx(1.8016, abs=1e-4)
    assert ms["objective_spread"] < 1e-6
    assert len(set(ms["objectives"])) > 1  # four different solves, not one repeated
    assert (tmp_path / "p" / "summary.json").is_file() and summary["verification"]["ok"]
