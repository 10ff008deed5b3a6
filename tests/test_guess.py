"""Warm starts from a solution CSV."""

from __future__ import annotations

import pytest
import yaml
from conftest import DATA, ROOT, converged, write_variant

import hybridopt
from hybridopt.cli import main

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


# -- reliability round 2 (issue 11): a bad warm start is named, not Invalid_Number_Detected ---------


def _warm_from(tmp_path, capsys, edit) -> tuple[int, str]:
    from conftest import run_cli

    src = write_variant(DATA / "brachistochrone.yaml", tmp_path, "hermite-simpson")
    cold = hybridopt.load(src).solve(verify=False)
    lines = cold.to_csv(tmp_path / "b.csv").read_text().splitlines()
    (tmp_path / "b.csv").write_text("\n".join(edit(lines)) + "\n")
    warm = write_variant(DATA / "brachistochrone.yaml", tmp_path, "hermite-simpson",
                         guess={"csv": str(tmp_path / "b.csv")})
    rc, _, err = run_cli(capsys, "solve", warm, "--out", tmp_path / "o", "--quiet")
    return rc, err


def test_a_nan_in_the_guess_csv_is_named(tmp_path, capsys):
    def nan_cell(lines):
        cells = lines[3].split(",")
        cells[-1] = "nan"
        return [*lines[:3], ",".join(cells), *lines[4:]]

    rc, err = _warm_from(tmp_path, capsys, nan_cell)
    assert rc == 2 and "guess.csv" in err and "b.csv" in err and "non-finite" in err
    assert "Invalid_Number" not in err


def test_a_truncated_guess_csv_is_named(tmp_path, capsys):
    def truncate(lines):
        return [*lines[:5], ",".join(lines[5].split(",")[:3])]

    rc, err = _warm_from(tmp_path, capsys, truncate)
    assert rc == 2 and "guess.csv" in err and "b.csv" in err
    assert "Invalid_Number" not in err


def test_a_simulated_guess_over_an_endless_duration_is_refused_at_once(tmp_path, capsys):
    """`guess: {simulate}` integrates each phase up to its duration's upper bound: an upper bound
    of 1e308 s is an exit-2 message, not a simulation that never ends (found by the fuzz test)."""
    data = yaml.safe_load((ROOT / "configs" / "compass_gait_passive.yaml").read_text())
    data["sequence"][0]["duration"] = [0.3, 1e308]
    path = tmp_path / "endless.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "guess.simulate: cannot seed this problem: phase 0 (step): its duration may reach 1e+308 s" in err
