"""Every shipped problem file solves and reports success, with small measured residuals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import converged

import hybridopt

CONFIGS = sorted((Path(__file__).parent.parent / "configs").glob("*.yaml"))


@pytest.mark.solve
@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_shipped_config_solves(path, tmp_path):
    problem = hybridopt.load(path, out=str(tmp_path))
    solution = converged(problem.solve())
    s = solution.summary
    r = s["residuals"]
    assert r["max_defect"] < 1e-6
    assert r["max_guard_violation"] < 1e-6
    assert r["max_path_violation"] < 1e-6
    if s.get("method") == "contact-implicit":
        assert r["max_complementarity"] < 1e-6
    # a shipped file passes its own independent check (`hybridopt solve` would exit 3 otherwise)
    assert s["verification"]["ok"] is True, s["verification"].get("message")
    files = solution.write(tmp_path, animate=False)
    assert (tmp_path / "solution.csv") in files and (tmp_path / "summary.json") in files


RECORDED = json.loads((Path(__file__).parent / "data" / "recorded_optima.json").read_text())
ROOT = Path(__file__).parent.parent


@pytest.mark.solve
@pytest.mark.parametrize("name", sorted(RECORDED), ids=[Path(n).stem for n in sorted(RECORDED)])
def test_optimum_and_iterations_as_recorded(name, tmp_path):
    """The shipped configs and known-answer files give the objectives and Ipopt iteration counts
    recorded before the wave-2 restructuring (tests/data/recorded_optima.json)."""
    s = converged(hybridopt.load(ROOT / name, out=str(tmp_path)).solve(verify=False)).summary
    want = RECORDED[name]
    assert s["objective"] == pytest.approx(want["objective"], rel=1e-9, abs=1e-12)
    assert s["iterations"] == want["iterations"]


@pytest.mark.unit
def test_every_shipped_config_has_a_recorded_optimum():
    """A config shipped without a record would escape the objective/iteration check above."""
    missing = [str(p.relative_to(ROOT)) for p in CONFIGS if str(p.relative_to(ROOT)) not in RECORDED]
    assert not missing, f"add to tests/data/recorded_optima.json: {missing}"
