"""``--set PATH=VALUE``: applied to the parsed document, checked like the file, recorded in the summary."""

from __future__ import annotations

import json

import pytest
from conftest import DATA

from hybridopt.cli import main
from hybridopt.study.overrides import OverrideError, load_with_overrides, parse_path, parse_set

pytestmark = pytest.mark.solve

BLOCK = DATA / "block_move.yaml"


def test_paths_parse_like_the_field_paths_of_error_messages():
    assert parse_path("sequence[0].knots", "x") == ("sequence", 0, "knots")
    assert parse_path("params.k", "x") == ("params", "k")
    assert parse_path("a.b[1][2].c", "x") == ("a", "b", 1, 2, "c")
    for bad in ("1a", "a..b", "a.", "[0]", "a b", ""):
        with pytest.raises(OverrideError, match="field path"):
            parse_path(bad, f"--set {bad}=1")


def test_values_are_yaml():
    assert parse_set("params.k=16000").value == 16000
    assert parse_set("transcription.scheme=radau").value == "radau"
    assert parse_set("bounds.inputs.u=[-5, 5]").value == [-5, 5]
    assert parse_set("solver.tol=1e-10").value == 1e-10  # 1e-10 is a number, as in a file
    with pytest.raises(OverrideError, match="no '='"):
        parse_set("params.k")
    with pytest.raises(OverrideError, match="not YAML"):
        parse_set("final.x=[1")
    with pytest.raises(OverrideError, match="not allowed"):
        parse_set("final.x=!!python/object:os.system x")


def test_an_override_changes_the_known_answer():
    """Block move over d in time T: J = 12 d²/T³; the file says d = 1, T = 1."""
    problem = load_with_overrides(BLOCK, [parse_set("final.x=2"), parse_set("sequence[0].duration=2"),
                                          parse_set("transcription.scheme=radau"),
                                          parse_set("sequence[0].knots=8")])
    assert problem.scheme.name == "radau" and problem.phases[0].knots == 8
    sol = problem.solve(verify=False)
    assert sol.summary["objective"] == pytest.approx(12 * 2**2 / 2**3, rel=1e-8)


def test_missing_mappings_are_created():
    problem = load_with_overrides(BLOCK, [parse_set("bounds.inputs.u=[-5, 5]"),
                                          parse_set("solver.max_iter=7")])
    assert problem.input_bounds["u"] == (-5.0, 5.0) and problem.solver["max_iter"] == 7


@pytest.mark.parametrize("arg, words", [
    ("sequence[0].knots=abc", ["sequence[0].knots (from --set sequence[0].knots=abc)",
                               "expected a whole number", "found text 'abc'"]),
    ("final.y=2", ["final.y (from --set final.y=2)", "unknown state 'y'"]),
    ("transcription.scheme=simpson", ["(from --set transcription.scheme=simpson)", "expected one of"]),
    ("sequence[3].knots=3", ["--set sequence[3].knots=3", "sequence has 1 item(s)"]),
    ("cost.running.x=1", ["--set cost.running.x=1", "cost.running is not a mapping"]),
    ("initial.x=[1", ["--set initial.x=[1", "not YAML"]),
    ("knots", ["--set knots", "PATH=VALUE"]),
])
@pytest.mark.parametrize("command", ["solve", "check"])
def test_a_bad_override_exits_2_naming_the_argument(command, arg, words, tmp_path, capsys):
    extra = ["--out", str(tmp_path / "o"), "--quiet"] if command == "solve" else []
    assert main([command, str(BLOCK), "--set", arg, *extra]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for w in words:
        assert w in err
    assert not (tmp_path / "o").exists()


def test_an_error_elsewhere_in_the_file_keeps_its_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(BLOCK.read_text().replace("final: {x: 1, v: 0}", "final: {x: 1, w: 0}"))
    assert main(["check", str(path), "--set", "final.x=abc"]) == 2
    err = capsys.readouterr().err
    assert "final.x (from --set final.x=abc): expected" in err
    assert "final.w (line 12): unknown state 'w'" in err


def test_solve_records_the_overrides_and_check_accepts_them(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["solve", str(BLOCK), "--set", "final.x=0.5", "--set", "sequence[0].knots=10",
                 "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["overrides"] == ["--set final.x=0.5", "--set sequence[0].knots=10"]
    assert summary["objective"] == pytest.approx(12 * 0.25, rel=1e-8)
    assert main(["check", str(BLOCK), "--set", "sequence[0].knots=7"]) == 0
    assert "knots 7" in capsys.readouterr().out
