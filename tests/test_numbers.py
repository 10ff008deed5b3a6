"""Every number in a problem file finite and in range; boundary values inside the state bounds."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import no_internal_failure, run_cli

pytestmark = pytest.mark.solve

BALL = (Path(__file__).parent.parent / "configs" / "ball.yaml").read_text()


def _ball(tmp_path, old: str, new: str) -> Path:
    assert old in BALL
    path = tmp_path / "ball.yaml"
    path.write_text(BALL.replace(old, new))
    return path


@pytest.mark.parametrize("value, words", [(".nan", "not a number"), (".inf", "finite"),
                                          ("-.inf", "finite")])
def test_a_non_finite_boundary_value_is_refused_by_check(tmp_path, capsys, value, words):
    path = _ball(tmp_path, "initial: {x: 0, z: 1}", f"initial: {{x: {value}, z: 1}}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "initial.x" in err and words in err


def test_nan_initial_value_never_converges_silently(tmp_path, capsys):
    path = _ball(tmp_path, "initial: {x: 0, z: 1}", "initial: {x: .nan, z: 1}")
    rc, _, err = run_cli(capsys, "solve", path, "--out", tmp_path / "o", "--quiet")
    assert rc == 2 and "initial.x" in err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_inf_anywhere_names_its_field(tmp_path, capsys):
    path = _ball(tmp_path, "params: {g: 9.81, e: 0.8}", "params: {g: .inf, e: 0.8}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "model.params.g" in err


def test_an_integer_beyond_float_range_is_exit_2(tmp_path, capsys):
    path = _ball(tmp_path, "initial: {x: 0, z: 1}", "initial: {x: 1" + "0" * 400 + ", z: 1}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "initial.x" in err and no_internal_failure(err)


def test_an_integer_too_long_to_read_is_exit_2_without_python_advice(tmp_path, capsys):
    path = _ball(tmp_path, "initial: {x: 0, z: 1}", "initial: {x: 1" + "0" * 5000 + ", z: 1}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "initial.x" in err and "line" in err
    assert no_internal_failure(err) and "sys." not in err


def test_an_integer_beyond_float_range_in_an_expression_is_exit_2(tmp_path, capsys):
    path = _ball(tmp_path, 'vx: "0"', 'vx: "1' + "0" * 400 + '"')
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "model.modes.flight.dynamics.vx" in err and no_internal_failure(err)


def test_an_expression_that_evaluates_to_inf_is_exit_2(tmp_path, capsys):
    path = _ball(tmp_path, 'vx: "0"', 'vx: "10^400"')
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "model.modes.flight.dynamics.vx" in err and "finite" in err


def test_a_final_value_outside_the_state_bounds_is_caught_by_check(tmp_path, capsys):
    path = _ball(tmp_path, "final: {x: 4, z: 0}", "final: {x: 4, z: -1}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "final.z" in err and "bounds" in err
    assert "LBX" not in err and "Ipopt" not in err


def test_an_initial_value_outside_overridden_bounds_is_caught(tmp_path, capsys):
    path = _ball(tmp_path, "initial: {x: 0, z: 1}",
                 "bounds: {states: {x: [1, 2]}}\ninitial: {x: 0, z: 1}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "initial.x" in err and "[1, 2]" in err


def test_a_range_that_misses_the_bounds_is_caught(tmp_path, capsys):
    path = _ball(tmp_path, "final: {x: 4, z: 0}", "final: {x: 4, z: [-2, -1]}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 2 and "final.z" in err


def test_boundary_values_on_the_bounds_are_fine(tmp_path, capsys):
    path = _ball(tmp_path, "final: {x: 4, z: 0}", "final: {x: 4, z: 0.0, vx: 20}")
    rc, _, err = run_cli(capsys, "check", path)
    assert rc == 0, err
