"""Failure reports: the largest violation by constraint group, named by phase, group and knot."""

from __future__ import annotations

import json

import pytest
import yaml
from conftest import DATA, write_variant

import hybridopt
from hybridopt.cli import main

pytestmark = pytest.mark.solve


def _unreachable(tmp_path):
    # the block cannot move 1 m in 1 s with |u| <= 1: the most it covers from rest to rest is
    # 1/4 m (bang-bang), so the final state is outside what the input bounds can reach
    return write_variant(DATA / "block_move.yaml", tmp_path, bounds={"inputs": {"u": [-1, 1]}},
                         solver={"print_level": 0, "max_iter": 200}, output={"plot": False})


def test_infeasible_report_names_phase_group_and_knot(tmp_path):
    sol = hybridopt.load(_unreachable(tmp_path)).solve()
    assert not sol.success and sol.summary["status"] == "Infeasible_Problem_Detected"
    diag = sol.summary["diagnosis"]
    worst = diag["largest_violations"][0]
    # the velocity cannot be brought back: the position defect (Simpson's row) stays open
    assert worst["group"].startswith("phase 0 (move) defects")
    assert worst["row"] in ("x", "v") and 0 <= worst["knot"] < 20
    assert worst["violation"] > 1e-2
    assert worst["text"] == (f"{worst['group']} {worst['row']}, interval {worst['knot']}: "
                             f"{worst['value']:+.3g}")
    # the input sits on both of its bounds
    sides = {b["side"] for b in diag["at_bounds"] if b["variable"] == "phase 0 (move) u"}
    assert sides == {"lower", "upper"}
    assert any(g["group"] == worst["group"] for g in diag["not_reduced_by_restoration"])


def test_guard_violation_is_named_with_its_phase_and_knot(tmp_path):
    # after the bounce the block must end behind the wall (x = 1.5), where the wall's guard
    # 1 - x >= 0, kept at every knot of phase 1 (its domain says so), cannot hold
    model = yaml.safe_load((DATA / "wall_bounce.yaml").read_text())["model"]
    model["modes"]["back"]["domain"] = ["wall"]
    path = write_variant(DATA / "wall_bounce.yaml", tmp_path, final={"x": 1.5, "v": 0}, model=model,
                         solver={"print_level": 0, "max_iter": 200})
    sol = hybridopt.load(path).solve(verify=False)
    assert not sol.success
    viol = sol.summary["diagnosis"]["largest_violations"]
    guard = [g for g in viol if g["group"] == "phase 1 (back) guard wall >= 0"]
    assert guard, [g["text"] for g in viol]
    g = guard[0]
    assert g["value"] < -1e-2 and 0 < g["knot"] <= 20
    assert g["text"].startswith(f"phase 1 (back) guard wall >= 0, knot {g['knot']}: -")


def test_a_converged_solve_reports_no_violation(tmp_path):
    sol = hybridopt.load(write_variant(DATA / "block_move.yaml", tmp_path)).solve(verify=False)
    assert sol.success
    assert all(g["violation"] < 1e-8 for g in sol.summary["diagnosis"]["largest_violations"])


def test_cli_prints_the_report(tmp_path, capsys):
    assert main(["solve", str(_unreachable(tmp_path)), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "largest constraint violations:" in out
    assert "phase 0 (move) defects" in out and "interval" in out
    assert "on its upper bound 1" in out
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["diagnosis"]["largest_violations"]


@pytest.mark.parametrize("key", ["knots"])
def test_constraint_index_covers_every_entry(tmp_path, key):
    problem = hybridopt.load(DATA.parent.parent / "configs" / "ball.yaml")
    tr = problem.transcribe()
    assert len(tr.constraint_index) == len(tr.constraint_groups)
    for (label, a, b), idx in zip(tr.constraint_groups, tr.constraint_index):
        assert len(getattr(idx, key)) == b - a, label
        if "guard ground >= 0" in label:
            assert list(idx.knots) == list(range(b - a))
