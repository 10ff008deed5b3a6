"""Malformed problem files: exit code 2, no traceback, the message names the field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hybridopt.cli import main

GOOD = """\
name: block
model:
  states: [x, v]
  inputs: {u: [-10, 10]}
  params: {k: 1.0}
  modes:
    move:
      dynamics: {x: v, v: u}
sequence:
  - {mode: move, knots: 10, duration: 1.0}
initial: {x: 0, v: 0}
final: {x: 1, v: 0}
cost: {running: "u^2"}
"""

# (case id, file text, text the message must contain, optional line the message names)
CASES = [
    ("unknown top-level key", GOOD + "colour: red\n", "colour", 14),
    ("wrong type", GOOD.replace("knots: 10", "knots: ten"), "sequence[0].knots", 10),
    ("unknown mode", GOOD.replace("{mode: move,", "{mode: jump,"), "sequence[0].mode", 10),
    ("undeclared transition",
     GOOD.replace("modes:\n    move:", "modes:\n    fly:\n      dynamics: {x: v, v: u}\n    move:")
     .replace("initial:", "  - {mode: fly, duration: 1.0}\ninitial:"), "no such transition", 13),
    ("non-positive duration", GOOD.replace("duration: 1.0", "duration: -1"), "sequence[0].duration", 10),
    ("unknown name in expression", GOOD.replace('"u^2"', '"u^2 + w"'), "cost.running", 13),
    ("python code in expression", GOOD.replace('"u^2"', '"__import__(\'os\').system(\'touch PWNED\')"'),
     "cost.running", 13),
    ("attribute access", GOOD.replace('"u^2"', '"u.real"'), "attribute access", 13),
    ("python yaml tag", GOOD.replace("name: block", "name: !!python/object/apply:os.system ['touch PWNED']"),
     "tag", 1),
    ("yaml syntax error", GOOD.replace("initial: {x: 0, v: 0}", "initial: {x: 0, v: 0"), "syntax", None),
    ("missing dynamics entry", GOOD.replace("{x: v, v: u}", "{x: v}"), "model.modes.move.dynamics", 8),
    ("reversed bounds", GOOD.replace("[-10, 10]", "[10, -10]"), "model.inputs.u", 4),
    ("missing model file", GOOD.replace("model:\n", "model: nowhere/model.py\nxmodel:\n"), "model", None),
    ("empty file", "", "empty file", None),
    ("top level not a mapping", "- just\n- a list\n", "top level", 1),
    ("absurd knot count", GOOD.replace("knots: 10", "knots: 1000000000000"), "sequence[0].knots", 10),
    ("unknown parameter override", GOOD + "params: {kk: 2}\n", "params.kk", 14),
    ("unknown state in initial", GOOD.replace("initial: {x: 0, v: 0}", "initial: {y: 0}"),
     "initial.y", 11),
    ("unknown built-in model", GOOD.replace("model:\n", "model: no_such_model\nxmodel:\n"),
     "unknown built-in model", None),
    ("bad scheme", GOOD + "transcription: {scheme: euler}\n", "transcription.scheme", 14),
    ("sequence item not a mapping", GOOD.replace("  - {mode: move, knots: 10, duration: 1.0}", "  - 3"),
     "sequence[0]", 10),
    ("unknown solver option", GOOD + "solver: {max_itr: 5}\n", "solver.max_itr", 14),
    ("duplicate key", GOOD + "name: again\n", "twice", 14),
    ("guess csv missing", GOOD + "guess: {csv: nope.csv}\n", "guess.csv", 14),
    ("strict inequality constraint", GOOD + "constraints: ['x < 2']\n", "constraints[0]", 14),
]


@pytest.mark.parametrize("case,text,needle,line", CASES, ids=[c[0] for c in CASES])
def test_malformed_file_exits_2_naming_the_field(tmp_path, capsys, monkeypatch, case, text, needle, line):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert needle in err, err
    assert str(path) in err
    if line is not None:
        assert f"(line {line})" in err, err
    assert not (tmp_path / "PWNED").exists()


def test_several_errors_are_reported_together(tmp_path, capsys):
    text = GOOD.replace("knots: 10", "knots: -1").replace('"u^2"', '"q"') + "colour: red\n"
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "sequence[0].knots" in err and "colour" in err
    assert err.count("error:") >= 2


def test_good_file_checks(tmp_path, capsys):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "phases    1" in out and "variables" in out


def test_real_process_exit_code_and_no_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace("knots: 10", "knots: ten"))
    proc = subprocess.run([sys.executable, "-m", "hybridopt.cli", "solve", str(path)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "sequence[0].knots" in proc.stderr
    assert not Path(tmp_path / "results").exists()


def test_a_failing_python_model_is_a_file_error(tmp_path, capsys):
    (tmp_path / "broken.py").write_text("def build():\n    raise RuntimeError('no such thing')\n")
    path = tmp_path / "p.yaml"
    path.write_text(GOOD.replace("model:\n", "model: broken.py\nxmodel:\n"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "model" in err and "RuntimeError: no such thing" in err and "Traceback" not in err
