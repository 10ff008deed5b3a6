"""The coarse-grid start of a hybrid NLP: the rule, the interpolation, and the same optimum."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

import hybridopt
from hybridopt.solve import coarse_start, forked
from hybridopt.solve.coarse_start import CoarseStart, coarse_knots
from hybridopt.solve.strategies import Direct, Outcome
from hybridopt.spec.diagnostics import ConfigError

DATA = Path(__file__).parent / "data"


def _bryson(tmp_path: Path, knots: int, **transcription) -> Path:
    """Bryson–Denham (optimum 4, the state constraint x ≤ 1/9 active on the middle third)."""
    data = yaml.safe_load((DATA / "bryson_denham.yaml").read_text())
    data["sequence"][0]["knots"] = knots
    data["transcription"] = {**data.get("transcription", {}), **transcription}
    path = tmp_path / f"bryson_{knots}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.unit
def test_the_rule_scales_every_phase_to_the_coarse_finest_one():
    assert coarse_knots([160] * 7, None) == [20] * 7
    assert coarse_knots([100, 50, 1], None) == [20, 10, 1]  # at least one knot a phase
    assert coarse_knots([99, 99], None) is None  # below 100 knots: off unless asked
    assert coarse_knots([30, 60], 10) == [5, 10]
    assert coarse_knots([30], 30) is None and coarse_knots([30], 40) is None  # not coarser
    assert coarse_knots([400], False) is None


@pytest.mark.unit
def test_the_file_field_is_checked(tmp_path):
    assert hybridopt.load(_bryson(tmp_path, 40, coarse=10)).coarse == 10
    assert hybridopt.load(_bryson(tmp_path, 40, coarse=False)).coarse is False
    assert hybridopt.load(_bryson(tmp_path, 40)).coarse is None
    for bad in (1, "yes", 2.5):
        with pytest.raises(ConfigError) as err:
            hybridopt.load(_bryson(tmp_path, 40, coarse=bad))
        assert "transcription.coarse" in str(err.value)
    problem = hybridopt.load(_bryson(tmp_path, 120))
    assert isinstance(problem.strategy(), CoarseStart) and problem.strategy().knots == (20,)
    assert "started from the answer on 20 knots" in problem.describe()


@pytest.mark.unit
def test_interpolation_onto_the_fine_grid_is_exact_for_a_straight_line(tmp_path):
    fine = hybridopt.load(_bryson(tmp_path, 40)).transcribe()
    coarse = fine.with_knots([7])
    assert [ph.knots for ph in coarse.phases] == [7]
    src = coarse.unpack(coarse.linear_guess())
    for tr in src:  # x = 0.1 + 0.2 s, v = -0.3 s, u = 0.5 s on the normalized time s
        s = (tr.t - tr.t[0]) / tr.duration
        tr.X[:] = np.vstack([0.1 + 0.2 * s, -0.3 * s])
        tr.U[:] = 0.5 * s
    out = fine.unpack(fine.guess_from_trajectory(src))[0]
    s = (out.t - out.t[0]) / out.duration
    assert len(out.t) == len(fine.fractions(fine.phases[0]))
    inner = slice(1, -1)  # the end states are held by the boundary conditions (the guess is clipped)
    assert np.allclose(out.X[0, inner], 0.1 + 0.2 * s[inner], atol=1e-12)
    assert np.allclose(out.X[1, inner], -0.3 * s[inner], atol=1e-12)
    assert np.allclose(out.U[0], 0.5 * s, atol=1e-12)


@pytest.mark.solve
def test_bryson_denham_from_the_coarse_start_reaches_the_cold_optimum(tmp_path):
    cold = hybridopt.load(_bryson(tmp_path, 200, coarse=False)).solve(verify=False)
    warm = hybridopt.load(_bryson(tmp_path, 200)).solve(verify=False)
    assert cold.success and warm.success
    assert abs(warm.summary["objective"] - 4.0) < 1e-5  # the analytic optimum
    # the same optimum, to what Ipopt's tol (1e-8) leaves between two converged solves
    assert warm.summary["objective"] == pytest.approx(cold.summary["objective"], rel=1e-7)
    record = warm.summary["coarse_start"]
    assert record["knots"] == [20] and record["status"] == "Solve_Succeeded"
    assert record["fine_start"] == "the coarse answer"
    assert abs(record["objective"] - 4.0) < 1e-2  # the coarse grid's own answer is close
    assert "coarse_start" not in cold.summary
    x = warm.phases[0].states["x"]
    assert x.max() <= 1 / 9 + 1e-7


@pytest.mark.solve
def test_a_failed_coarse_solve_falls_back_to_the_cold_start(tmp_path, monkeypatch):
    class FailsCoarse(Direct):
        def run(self, tr, w0, solver_options, verbose=False, built=None):
            out = super().run(tr, w0, solver_options, verbose, built)
            if tr.phases[0].knots < 200:  # the coarse grid "fails"
                out = dataclasses.replace(out, success=False, status="Maximum_Iterations_Exceeded")
            return out

    monkeypatch.setattr(coarse_start, "Direct", FailsCoarse)
    sol = hybridopt.load(_bryson(tmp_path, 200)).solve(verify=False)
    assert sol.success and abs(sol.summary["objective"] - 4.0) < 1e-5
    record = sol.summary["coarse_start"]
    assert record["fine_start"].startswith("the cold start (the coarse solve ended Maximum_Iterations")


@pytest.mark.solve
@pytest.mark.skipif(not forked.enabled(), reason="fork needs Linux and two cores")
def test_the_coarse_solve_in_a_forked_copy_gives_the_same_solve(tmp_path, monkeypatch):
    """The copy's coarse answer is the inline one: the same fine solve, iteration for iteration."""
    answers = []
    result = forked.ForkedCopy.result

    def spy(self, *args, **kwargs):
        got = result(self, *args, **kwargs)
        answers.append(got)
        return got

    monkeypatch.setattr(forked.ForkedCopy, "result", spy)
    problem = hybridopt.load(_bryson(tmp_path, 200))
    inline = problem.solve(verify=False)
    copied = problem.solve(verify=False, fork=True)
    coarse = [a for a in answers if isinstance(a, Outcome)]  # (the measurements' copy answers too)
    assert len(coarse) == 1 and coarse[0].iterations == inline.summary["coarse_start"]["iterations"]
    assert copied.summary["objective"] == inline.summary["objective"]
    assert copied.summary["iterations"] == inline.summary["iterations"]
    drop = {"seconds"}
    assert ({k: v for k, v in copied.summary["coarse_start"].items() if k not in drop}
            == {k: v for k, v in inline.summary["coarse_start"].items() if k not in drop})
    np.testing.assert_array_equal(copied.phases[0].states["x"], inline.phases[0].states["x"])


@pytest.mark.unit
def test_the_terminal_summary_names_the_coarse_solve():
    from hybridopt.cli import _summary_table

    summary = {"status": "Solve_Succeeded", "objective": 4.0, "iterations": 36,
               "coarse_start": {"knots": [20, 10], "iterations": 25, "status": "Solve_Succeeded",
                                "fine_start": "the coarse answer"}}
    table = _summary_table(summary)
    assert "coarse start       20/10 knots: 25 iterations, Solve_Succeeded; the fine grid from the " \
           "coarse answer" in table
    assert "coarse start" not in _summary_table({**summary, "coarse_start": None})
