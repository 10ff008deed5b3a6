"""Complementarity strategies: stage schedules, warm-started homotopy, loud failure."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, converged

import hybridopt
from hybridopt.cli import main
from hybridopt.solve.complementarity import STRATEGIES, Penalty, Relaxation, horizon_levels

SLIDE = ("model: brick\nmethod: contact-implicit\nhorizon: {knots: 50, duration: 1.0}\n"
         "initial: {x: 0, y: 0, vx: 2, vy: 0}\nbounds: {inputs: {fx: [0, 0]}}\n")
STOP = 0.02 * (20 * 2.0 - 0.02 * 0.5 * 9.81 * 20 * 21 / 2)  # backward-Euler stopping distance


def slide_file(tmp_path: Path, complementarity: str) -> Path:
    path = tmp_path / "slide.yaml"
    path.write_text(SLIDE + f"complementarity: {complementarity}\n")
    return path


@pytest.mark.unit
def test_default_schedules():
    assert STRATEGIES == {"penalty": Penalty, "relaxation": Relaxation}
    assert Penalty().schedule()[:3] == [100.0, 1000.0, 10000.0]
    sigmas = Relaxation().schedule()
    assert len(sigmas) == 8 and sigmas[0] == 0.1 and sigmas[-1] == pytest.approx(1e-8)
    assert Relaxation(start=1.0, end=1e-3, factor=0.5).schedule()[-1] == pytest.approx(1e-3)


@pytest.mark.unit
def test_an_option_of_another_strategy_is_refused(tmp_path, capsys):
    """max_stages belongs to the penalty; under relaxation it would not be what runs (exit 2)."""
    assert main(["check", str(slide_file(tmp_path, "{strategy: relaxation, max_stages: 2}"))]) == 2
    err = capsys.readouterr().err
    assert "complementarity.max_stages" in err
    assert "'max_stages' is an option of strategy 'penalty', not of 'relaxation'" in err


@pytest.mark.unit
def test_check_prints_the_schedule_that_runs(tmp_path, capsys):
    assert main(["check", str(slide_file(tmp_path, "{strategy: relaxation, start: 0.01, end: 1e-4}"))]) == 0
    out = capsys.readouterr().out
    assert "relaxation, sigma 0.01 -> 0.0001 by x0.1" in out
    assert Relaxation(start=0.01, end=1e-4).schedule() == pytest.approx([1e-2, 1e-3, 1e-4])


@pytest.mark.solve
def test_relaxation_homotopy_reaches_the_same_answer_warm_started(tmp_path):
    sol = hybridopt.load(slide_file(tmp_path, "{strategy: relaxation}")).solve()
    converged(sol)
    assert sol.phases[0].states["x"][-1] == pytest.approx(STOP, abs=1e-6)
    info = sol.summary["complementarity"]
    stages = info["stages"]
    assert info["strategy"] == "relaxation" and len(stages) >= 2
    assert all(a["value"] > b["value"] for a, b in zip(stages, stages[1:]))
    assert all(s["residual"] <= 1.01 * s["value"] for s in stages)  # s·λ ≤ σ holds at each stage
    assert all(s["iterations"] < stages[0]["iterations"] for s in stages[1:])  # warm starts
    assert info["residual"] <= 1e-7
    assert sol.summary["iterations"] == sum(s["iterations"] for s in stages)


@pytest.mark.solve
def test_penalty_weight_grows_until_it_stalls_and_failure_is_loud(tmp_path, capsys):
    path = slide_file(tmp_path, "{weight: 1, weight_factor: 10, max_stages: 3, tol: 1.0e-30, "
                                "fallback: false}")
    sol = hybridopt.load(path).solve(verify=False)
    values = [s["value"] for s in sol.summary["complementarity"]["stages"]]
    assert values in ([1.0, 10.0], [1.0, 10.0, 100.0])  # stops early once a larger ρ stops helping
    assert not sol.success and "above tol" in sol.summary["status"]
    assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "the solver did not converge: complementarity residual" in err and "above tol 1e-30" in err


@pytest.mark.solve
def test_stalled_penalty_falls_back_to_relaxation(tmp_path):
    # from the linear guess the penalty ends in a local minimum with a bounce it cannot remove
    path = tmp_path / "drop.yaml"
    path.write_text("model: brick\nmethod: contact-implicit\nhorizon: {knots: 40, duration: 1.0}\n"
                    "initial: {x: 0, y: 0.5, vx: 2, vy: 0}\nbounds: {inputs: {fx: [0, 0]}}\n")
    pure = hybridopt.load(path)
    pure.complementarity = Penalty(fallback=False)
    assert not pure.solve(verify=False).success
    sol = hybridopt.load(path).solve(verify=False)
    info = sol.summary["complementarity"]
    converged(sol)
    assert info["strategy"] == "penalty, then relaxation"
    assert {s["strategy"] for s in info["stages"]} == {"penalty", "relaxation"}
    assert info["residual"] <= 1e-7
    ph = sol.phases[0]
    assert ph.states["vx"][-1] == pytest.approx(0.0, abs=1e-9)
    assert ph.states["y"][-1] == pytest.approx(0.0, abs=1e-7)


@pytest.mark.solve
def test_relaxation_stopped_early_fails_loudly(tmp_path):
    sol = hybridopt.load(slide_file(tmp_path, "{strategy: relaxation, end: 1.0e-3, tol: 1.0e-9}")).solve()
    assert not sol.success
    assert sol.summary["complementarity"]["residual"] > 1e-9
    assert math.isclose(sol.summary["complementarity"]["stages"][-1]["value"], 1e-3)


@pytest.mark.unit
def test_horizon_levels():
    assert horizon_levels(400, 25) == [25, 50, 100, 200, 400]
    assert horizon_levels(50, 25) == [25, 50]
    assert horizon_levels(50, None) == [50]  # the continuation starts itself from 100 knots
    assert horizon_levels(150, None) == [37, 75, 150]
    assert horizon_levels(400, False) == [400]


HOPPER_CI = ROOT / "configs" / "hopper_contact_implicit.yaml"


def _hopper_ci(tmp_path: Path, knots: int, coarse) -> Path:
    data = yaml.safe_load(HOPPER_CI.read_text())
    data["horizon"] = {**data["horizon"], "knots": knots, "coarse": coarse}
    path = tmp_path / f"hopper_ci_{knots}_{coarse}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.solve
def test_coarse_to_fine_keeps_the_coarse_minimum_at_fewer_iterations(tmp_path):
    """The contact-implicit hopper at 100 knots: a cold penalty solve wanders to a worse local
    minimum (objective 2.646 after 416 iterations on this machine's Ipopt; 2.99 at 50 knots), while
    coarse to fine from 25 knots stays at the 25-knot minimum (2.700) and refines it (2.685)."""
    coarse = converged(hybridopt.load(_hopper_ci(tmp_path, 25, False)).solve(verify=False)).summary
    fine = converged(hybridopt.load(_hopper_ci(tmp_path, 100, 25)).solve(verify=False)).summary
    knots = [s["knots"] for s in fine["complementarity"]["stages"]]
    assert knots[0] == 25 and knots[-1] == 100 and 50 in knots
    assert fine["complementarity"]["strategy"].endswith("coarse to fine")
    assert fine["objective"] == pytest.approx(coarse["objective"], rel=0.02)
    assert fine["iterations"] < 4 * coarse["iterations"]
    assert fine["residuals"]["max_complementarity"] <= 1e-7
