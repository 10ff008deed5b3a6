"""Every shipped problem file solves and reports success, with small measured residuals."""

from __future__ import annotations

from pathlib import Path

import pytest

import hybridopt

CONFIGS = sorted((Path(__file__).parent.parent / "configs").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_shipped_config_solves(path, tmp_path):
    problem = hybridopt.load(path, out=str(tmp_path))
    solution = problem.solve()
    s = solution.summary
    assert solution.success, s["status"]
    r = s["residuals"]
    assert r["max_defect"] < 1e-6
    assert r["max_guard_violation"] < 1e-6
    assert r["max_path_violation"] < 1e-6
    if s.get("method") == "contact-implicit":
        assert r["max_complementarity"] < 1e-6
    files = solution.write(tmp_path, animate=False)
    assert (tmp_path / "solution.csv") in files and (tmp_path / "summary.json") in files
