"""Warm starts from a solution CSV."""

from __future__ import annotations

import pytest
from conftest import DATA, converged, write_variant

import hybridopt

pytestmark = pytest.mark.solve


def test_csv_round_trip_onto_more_knots_keeps_the_answer(tmp_path):
    src = write_variant(DATA / "wall_bounce.yaml", tmp_path, "hermite-simpson")
    cold = converged(hybridopt.load(src).solve())
    cold.to_csv(tmp_path / "solution.csv")
    warm_file = write_variant(DATA / "wall_bounce.yaml", tmp_path, "hermite-simpson", knots=30,
                              guess={"csv": str(tmp_path / "solution.csv")})
    warm = converged(hybridopt.load(warm_file).solve())
    assert abs(warm.summary["objective"] - 7.8) < 1e-7
    assert warm.summary["iterations"] <= cold.summary["iterations"]


def test_csv_round_trip_resolves_in_very_few_iterations(tmp_path):
    src = write_variant(DATA / "brachistochrone.yaml", tmp_path, "hermite-simpson")
    cold = converged(hybridopt.load(src).solve())
    cold.to_csv(tmp_path / "b.csv")
    warm = hybridopt.load(write_variant(DATA / "brachistochrone.yaml", tmp_path, "hermite-simpson",
                                        guess={"csv": str(tmp_path / "b.csv")})).solve()
    converged(warm)
    assert abs(warm.phases[0].duration - cold.phases[0].duration) < 1e-6
    assert cold.summary["iterations"] > 30
    assert warm.summary["iterations"] <= 10


def test_a_guess_csv_of_another_problem_is_refused_with_the_field(tmp_path, capsys):
    from hybridopt.cli import main

    (tmp_path / "junk.csv").write_text("a,b\n1,2\n")
    src = write_variant(DATA / "block_move.yaml", tmp_path, guess={"csv": str(tmp_path / "junk.csv")})
    assert main(["solve", str(src), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "guess.csv" in err and "lacks column(s) t, x, v, u" in err
