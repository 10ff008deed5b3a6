"""Malformed problem files: exit code 2, no traceback, the message names the field."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hybridopt.cli import main

pytestmark = pytest.mark.unit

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

INLINE_MODEL = GOOD[GOOD.index("model:\n"):GOOD.index("sequence:")]


def with_model(ref: str) -> str:
    """GOOD with its inline model replaced by a reference to a model module."""
    return GOOD.replace(INLINE_MODEL, f"model: {ref}\n")


# (case id, file text, field path, the words of the cause, line the message names or None):
# the file's only error message must be "error: FILE: FIELD (line N): ..." with the cause in it
CASES = [
    ("unknown top-level key", GOOD + "colour: red\n", "colour", "unknown key 'colour'; allowed keys", 14),
    ("wrong type", GOOD.replace("knots: 10", "knots: ten"), "sequence[0].knots",
     "expected a whole number from 1 to 10000, found text 'ten'", 10),
    ("unknown mode", GOOD.replace("{mode: move,", "{mode: jump,"), "sequence[0].mode",
     "unknown mode 'jump'; the model's modes are: move", 10),
    ("undeclared transition",
     GOOD.replace("modes:\n    move:", "modes:\n    fly:\n      dynamics: {x: v, v: u}\n    move:")
     .replace("initial:", "  - {mode: fly, duration: 1.0}\ninitial:"), "sequence[1]",
     "switches move->fly, but the model declares no such transition", 13),
    ("non-positive duration", GOOD.replace("duration: 1.0", "duration: -1"), "sequence[0].duration",
     "expected a positive number, found number -1", 10),
    ("unknown name in expression", GOOD.replace('"u^2"', '"u^2 + w"'), "cost.running",
     "unknown name 'w'; known names are: k, t, u, v, x", 13),
    ("python code in expression", GOOD.replace('"u^2"', '"__import__(\'os\').system(\'touch PWNED\')"'),
     "cost.running", "only calls of the built-in functions are allowed", 13),
    ("attribute access", GOOD.replace('"u^2"', '"u.real"'), "cost.running",
     "attribute access is not allowed", 13),
    ("python yaml tag", GOOD.replace("name: block", "name: !!python/object/apply:os.system ['touch PWNED']"),
     "name", "YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed", 1),
    ("yaml syntax error", GOOD.replace("initial: {x: 0, v: 0}", "initial: {x: 0, v: 0"), "(file)",
     "YAML syntax error: did not find expected ',' or '}'", None),
    ("missing dynamics entry", GOOD.replace("{x: v, v: u}", "{x: v}"), "model.modes.move.dynamics",
     "missing dynamics entry for state 'v'", 8),
    ("reversed bounds", GOOD.replace("[-10, 10]", "[10, -10]"), "model.inputs.u",
     "expected lo <= hi, found reversed bounds [10.0, -10.0]", 4),
    ("missing model file", with_model("nowhere/model.py"), "model",
     "expected a Python model file, found no file at DIR/nowhere/model.py", 2),
    ("empty file", "", "(top level)", "expected a mapping of problem fields, found an empty file", None),
    ("top level not a mapping", "- just\n- a list\n", "(top level)",
     "expected a mapping of problem fields at the top level, found the list ['just', 'a list']", 1),
    ("absurd knot count", GOOD.replace("knots: 10", "knots: 1000000000000"), "sequence[0].knots",
     "expected a whole number from 1 to 10000, found number 1000000000000", 10),
    ("unknown parameter override", GOOD + "params: {kk: 2}\n", "params.kk",
     "unknown parameter 'kk'; the model's parameters are: k", 14),
    ("unknown state in initial", GOOD.replace("initial: {x: 0, v: 0}", "initial: {y: 0}"), "initial.y",
     "unknown state 'y'; states are: x, v", 11),
    ("unknown built-in model", with_model("no_such_model"), "model",
     "unknown built-in model 'no_such_model'; built-in models are: ball, biped5_mech, brick, "
     "compass_gait_mech, hopper", 2),
    ("bad scheme", GOOD + "transcription: {scheme: euler}\n", "transcription.scheme",
     "expected one of trapezoidal, hermite-simpson, radau, found text 'euler'", 14),
    ("sequence item not a mapping", GOOD.replace("  - {mode: move, knots: 10, duration: 1.0}", "  - 3"),
     "sequence[0]", "expected a phase {mode, knots, duration} or {repeat, phases}, found number 3", 10),
    ("unknown solver option", GOOD + "solver: {max_itr: 5}\n", "solver.max_itr",
     "'max_itr' is not an Ipopt option a problem file may set; allowed: ", 14),
    ("duplicate key", GOOD + "name: again\n", "name", "key 'name' appears twice", 14),
    ("guess csv missing", GOOD + "guess: {csv: nope.csv}\n", "guess.csv",
     "expected an existing CSV file, found no file at nope.csv", 14),
    ("strict inequality constraint", GOOD + "constraints: ['x < 2']\n", "constraints[0]",
     "strict < and > are not constraints; use <= or >=", 14),
    ("input in the terminal cost", GOOD.replace('{running: "u^2"}', '{running: "u^2", terminal: "x + u"}'),
     "cost.terminal", "'u' is an input, t, or a name that depends on them; a terminal cost is a "
     "function of the final state", 13),
    ("free offset in the short form", GOOD.replace("final: {x: 1, v: 0}", "periodic: {x: free}"),
     "periodic.x", "a free or bounded offset needs the long form: periodic: {states: [x], "
     "offset: {x: free}}", 12),
    ("unknown dotted name", GOOD.replace('"u^2"', '"u^2 + offset.x"'), "cost.running",
     "unknown name 'offset.x'; known names are: k, t, u, v, x", 13),
    ("contact force in the terminal cost", with_model("hopper_mech").replace(
        '{running: "u^2"}', '{running: "F^2", terminal: "1e-3*foot.normal"}')
     .replace("initial: {x: 0, v: 0}\nfinal: {x: 1, v: 0}\n", "").replace(
        "  - {mode: move, knots: 10, duration: 1.0}", "  - {mode: stance, knots: 10, duration: 0.3}"),
     "cost.terminal", "'foot.normal' is a contact force (a function of the state and the inputs)", None),
]


@pytest.mark.parametrize("case,text,field,cause,line", CASES, ids=[c[0] for c in CASES])
def test_malformed_file_exits_2_naming_the_field(tmp_path, capsys, monkeypatch, case, text, field, cause,
                                                 line):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    messages = [m for m in err.splitlines() if m.startswith("error: ")]
    assert len(messages) == 1, err  # one problem, one message: no follow-on errors
    where = f"error: {path}: {field}" + (f" (line {line}): " if line is not None else "")
    assert messages[0].startswith(where), err
    assert cause.replace("DIR", str(tmp_path)) in messages[0], err
    assert not (tmp_path / "PWNED").exists()


def test_several_errors_are_reported_together(tmp_path, capsys):
    text = GOOD.replace("knots: 10", "knots: -1").replace('"u^2"', '"q"') + "colour: red\n"
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: sequence[0].knots (line 10): expected a whole number from 1 to 10000, found number -1" \
        in err
    assert f"{path}: cost.running (line 13): unknown name 'q'" in err
    assert f"{path}: colour (line 14): unknown key 'colour'" in err
    assert err.count("error:") == 3


def test_good_file_checks(tmp_path, capsys):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "phases    1" in out and "variables" in out


def test_a_fixed_long_form_offset_is_a_number_in_the_terminal_cost(tmp_path):
    """A long-form ``periodic`` without jump or free offsets is read as the short form; its
    ``offset.<s>`` is still the terminal cost's name, with the fixed value."""
    from hybridopt.spec.problem_file import load_problem

    path = tmp_path / "cycle.yaml"
    path.write_text(GOOD.replace("final: {x: 1, v: 0}\n", "periodic: {states: [x, v], offset: {x: 1.5}}\n")
                    .replace('{running: "u^2"}', '{running: "u^2", terminal: "2*offset.x"}'))
    problem = load_problem(path)
    assert problem.periodic == {"x": 1.5, "v": 0.0} and problem.cycle is None
    assert float(problem.terminal) == 3.0


def test_a_closed_pipe_stops_quietly(tmp_path):
    """`hybridopt check FILE | head -1`: the reader goes; no traceback, no 'internal failure'."""
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader has gone before the first line: every write fails (EPIPE)
    proc = subprocess.run([sys.executable, "-m", "hybridopt.cli", "check", str(path)],
                          stdout=write_end, stderr=subprocess.PIPE)
    os.close(write_end)
    err = proc.stderr.decode()
    assert proc.returncode == 1, err
    assert "Traceback" not in err and "internal failure" not in err and "Broken pipe" not in err
    assert "BrokenPipeError" not in err and "Exception ignored" not in err


def test_real_process_exit_code_and_no_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace("knots: 10", "knots: ten"))
    proc = subprocess.run([sys.executable, "-m", "hybridopt.cli", "solve", str(path)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert f"{path}: sequence[0].knots (line 10): expected a whole number from 1 to 10000, found text 'ten'" \
        in proc.stderr
    assert not Path(tmp_path / "results").exists()


def test_a_failing_python_model_is_a_file_error(tmp_path, capsys):
    (tmp_path / "broken.py").write_text("def build():\n    raise RuntimeError('no such thing')\n")
    path = tmp_path / "p.yaml"
    path.write_text(with_model("broken.py"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert (f"{path}: model (line 2): build() of model {tmp_path / 'broken.py'}, line 2: raised "
            "RuntimeError: no such thing") in err
    assert err.count("error:") == 1 and "Traceback" not in err


# -- reliability round 2 (issue 11): every bad value is a clear exit 2 ---------------------------

BALL = (Path(__file__).parent.parent / "configs" / "ball.yaml").read_text()


def _check(tmp_path, capsys, text: str, name: str = "p.yaml") -> tuple[int, str]:
    from conftest import run_cli

    path = tmp_path / name
    path.write_text(text)
    rc, _, err = run_cli(capsys, "check", path)
    return rc, err


def _ball(old: str, new: str) -> str:
    assert old in BALL
    return BALL.replace(old, new)


@pytest.mark.parametrize("old, new, field", [
    ("- {mode: flight,", "- {mode: [flight],", "sequence[0].phases[0].mode"),
    ("- {mode: flight,", "- {mode: {a: 1},", "sequence[0].phases[0].mode"),
    ("guard: ground,", "guard: [ground],", "model.transitions[0].guard"),
    ("from: flight,", "from: {a: 1},", "model.transitions[0].from"),
    ("to: flight,", "to: [flight],", "model.transitions[0].to"),
])
def test_a_list_or_map_where_a_name_belongs_is_exit_2(tmp_path, capsys, old, new, field):
    from conftest import no_internal_failure

    rc, err = _check(tmp_path, capsys, _ball(old, new))
    assert rc == 2 and field in err and no_internal_failure(err)
    assert "unhashable" not in err


@pytest.mark.parametrize("old, new, field", [
    ("radius: 0.08", "radius: big", "model.drawing.bodies[0].radius"),
    ("radius: 0.08", "radius: [1]", "model.drawing.bodies[0].radius"),
    ("bodies: [{name: ball, x: x, z: z, radius: 0.08, color: C3}]", "bodies: 5", "model.drawing.bodies"),
    ("bodies: [{name: ball, x: x, z: z, radius: 0.08, color: C3}]", "bodies: {a: 1}",
     "model.drawing.bodies"),
    ("x: x, z: z, radius", "x: [x], z: z, radius", "model.drawing.bodies[0].x"),
])
def test_a_bad_drawing_value_is_exit_2(tmp_path, capsys, old, new, field):
    from conftest import no_internal_failure

    rc, err = _check(tmp_path, capsys, _ball(old, new))
    assert rc == 2 and field in err and no_internal_failure(err)


def test_one_root_cause_gives_one_message(tmp_path, capsys):
    rc, err = _check(tmp_path, capsys, _ball('vz: "-g"', 'vz: "-gg"'))
    assert rc == 2 and "unknown name 'gg'" in err
    assert "unknown mode 'flight'" not in err
    assert err.count("error:") == 1


def test_a_control_character_is_reported_with_its_line(tmp_path, capsys):
    rc, err = _check(tmp_path, capsys, _ball("name: ball", "name: ba\x07ll"))
    assert rc == 2 and "line 4" in err and "U+0007" in err
    assert "<unicode string>" not in err and "position" not in err


@pytest.mark.parametrize("name", ["../../x", "/tmp/x", "a/b", ".hidden", "a" * 300])
def test_a_name_that_is_not_a_plain_file_name_is_refused(tmp_path, capsys, name):
    rc, err = _check(tmp_path, capsys, _ball("name: ball", f"name: {name!r}"))
    assert rc == 2 and "name (line 4)" in err


def _limit_memory():  # a reader that never stops must not take the machine with it
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


def test_check_of_dev_zero_is_refused_at_once():
    proc = subprocess.run([sys.executable, "-m", "hybridopt.cli", "check", "/dev/zero"],
                          capture_output=True, text=True, timeout=60, preexec_fn=_limit_memory)
    assert proc.returncode == 2 and "device" in proc.stderr


def test_check_of_a_fifo_is_refused_without_hanging(tmp_path):
    import os

    fifo = tmp_path / "p.yaml"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "hybridopt.cli", "check", str(fifo)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "FIFO" in proc.stderr


def test_a_problem_file_over_the_size_cap_is_refused_before_reading(tmp_path, capsys):
    path = tmp_path / "big.yaml"
    with open(path, "wb") as fh:
        fh.truncate(50_000_000)  # sparse: costs no disk
    from conftest import run_cli

    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "at most" in err and "bytes" in err


SINGULAR = """\
name: singular
method: contact-implicit
model:
  coordinates: [x, y]
  velocities: [vx, vy]
  params: {m: 1.0, g: 9.81}
  mass: [[m, 0], [0, 0]]
  forces: {vy: "-m*g"}
  contacts:
    ground: {distance: y, tangent: x, friction: 0.5}
horizon: {knots: 10, duration: 1.0}
initial: {x: 0, y: 0.5, vx: 0, vy: 0}
"""


def test_a_singular_mass_matrix_is_refused(tmp_path, capsys):
    rc, err = _check(tmp_path, capsys, SINGULAR)
    assert rc == 2 and "model.mass (line 7)" in err and "positive definite" in err


def test_a_q_dependent_mass_matrix_singular_at_zero_only_is_fine(tmp_path, capsys):
    rc, err = _check(tmp_path, capsys, SINGULAR.replace("[0, 0]]", "[0, x^2]]"))
    assert rc == 0, err
