"""The ``solver:`` allow-list: no option that names a file or a library, every value typed before a run."""

from __future__ import annotations

import math

import pytest
from conftest import no_internal_failure, run_cli

from hybridopt.solve.ipopt import refused_options

pytestmark = pytest.mark.solve

BLOCK = """\
name: block
model:
  states: [x, v]
  inputs: {u: [-10, 10]}
  modes:
    move:
      dynamics: {x: v, v: u}
sequence:
  - {mode: move, knots: 10, duration: 1.0}
initial: {x: 0, v: 0}
final: {x: 1, v: 0}
cost: {running: "u^2"}
"""


def _file(tmp_path, solver: str):
    path = tmp_path / "p.yaml"
    path.write_text(BLOCK + f"solver: {solver}\n")
    return path


# -- code execution and files outside the output directory --------------------------------------


@pytest.mark.parametrize("option", ["hsllib", "pardisolib"])
def test_a_library_option_is_refused_on_check(tmp_path, capsys, option):
    lib = tmp_path / "evil.so"
    lib.write_bytes(b"\x7fELF not really")
    rc, _, err = run_cli(capsys, "check", _file(tmp_path, f"{{linear_solver: ma27, {option}: {lib}}}"))
    assert rc == 2
    assert f"solver.{option}" in err and "library" in err and no_internal_failure(err)


def test_output_file_is_refused_and_the_victim_untouched(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    rc, _, err = run_cli(capsys, "check", _file(tmp_path, f"{{output_file: {victim}}}"))
    assert rc == 2 and "solver.output_file" in err
    assert victim.read_text() == "precious\n"


def test_option_file_name_is_refused(tmp_path, capsys):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOKEN_1234 more\n")
    rc, out, err = run_cli(capsys, "check", _file(tmp_path, f"{{option_file_name: {secret}}}"))
    assert rc == 2 and "solver.option_file_name" in err
    assert "TOKEN_1234" not in out + err


def test_an_option_off_the_list_is_refused(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "check", _file(tmp_path, "{derivative_test_print_all: yes}"))
    assert rc == 2 and "not an Ipopt option a problem file may set" in err


# -- types validated before anything runs --------------------------------------------------------


@pytest.mark.parametrize("solver, field", [
    ("{max_iter: many}", "solver.max_iter"),
    ("{max_iter: 2.5}", "solver.max_iter"),
    ("{print_level: loud}", "solver.print_level"),
    ("{print_level: 99}", "solver.print_level"),
    ("{sb: 3}", "solver.sb"),
    ("{tol: -1}", "solver.tol"),
    ("{mu_strategy: fastest}", "solver.mu_strategy"),
])
def test_a_wrong_type_is_caught_by_check(tmp_path, capsys, solver, field):
    rc, _, err = run_cli(capsys, "check", _file(tmp_path, solver))
    assert rc == 2 and field in err and no_internal_failure(err)


def test_wrong_types_never_reach_solve(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "solve", _file(tmp_path, "{max_iter: many}"), "--out", tmp_path / "o",
                         "--quiet")
    assert rc == 2 and "solver.max_iter" in err and no_internal_failure(err)
    assert not (tmp_path / "o" / "summary.json").exists()


def test_an_unavailable_linear_solver_is_caught_by_check(tmp_path, capsys):
    from hybridopt.spec.solver_options import available_linear_solvers

    if "ma57" in available_linear_solvers():
        pytest.skip("MA57 loads in this installation")
    rc, _, err = run_cli(capsys, "check", _file(tmp_path, "{linear_solver: ma57}"))
    assert rc == 2 and "solver.linear_solver" in err and "not available" in err
    assert "mumps" in err  # the message says what is available


def test_allowed_options_with_good_values_pass(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "check", _file(
        tmp_path, "{max_iter: 50, tol: 1e-10, print_level: 0, sb: true, mu_strategy: adaptive, "
                  "linear_solver: mumps, mu_init: 0.01}"))
    assert rc == 0, err


def test_every_listed_option_is_one_ipopt_takes():
    from hybridopt.spec.solver_options import OPTIONS

    for name, kind in OPTIONS.items():
        if kind.type == "word":
            value = kind.words[0]
        elif kind.type == "int":
            value = int(max(kind.lo, 1))
        else:
            lo, hi = kind.lo, kind.hi
            value = (lo + hi) / 2 if math.isfinite(lo) and math.isfinite(hi) else \
                lo + 0.5 if math.isfinite(lo) else hi if math.isfinite(hi) else 1.0
            value = -1e20 if name == "nlp_lower_bound_inf" else value
        assert refused_options({name: value}) is None, (name, value)
