"""The command line: outputs, exit codes, console summary."""

from __future__ import annotations

import json

import pytest
from conftest import DATA, write_variant

from hybridopt.cli import main
from hybridopt.output.files import read_csv


@pytest.mark.solve
def test_solve_writes_outputs_with_names(tmp_path, capsys):
    src = write_variant(DATA / "wall_bounce.yaml", tmp_path, "trapezoidal")
    out = tmp_path / "out"
    code = main(["solve", str(src), "--out", str(out), "--quiet"])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert "max defect" in text and "converged" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is True and summary["status"] == "Solve_Succeeded"
    for key in ("objective", "iterations", "build_seconds", "solve_seconds", "phases", "residuals"):
        assert key in summary
    table = read_csv(out / "solution.csv")
    assert table.header == ["phase", "mode", "t", "x", "v", "u"]
    # at the switch the pre- and post-jump rows share t and differ in phase
    t, phase = table.columns["t"], table.columns["phase"]
    k = int((phase == 0).sum())
    assert t[k - 1] == t[k] and phase[k - 1] == 0 and phase[k] == 1
    assert table.columns["mode"][k - 1] == "out" and table.columns["mode"][k] == "back"
    assert (out / "solution.png").stat().st_size > 10_000
    # solving again into the same directory replaces hybridopt's own files
    assert main(["solve", str(src), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err


@pytest.mark.unit
def test_refuses_to_overwrite_a_users_file(tmp_path, capsys):
    src = write_variant(DATA / "block_move.yaml", tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "solution.csv").write_text("my notes")
    assert main(["solve", str(src), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{out}: would overwrite solution.csv, which hybridopt did not write" in err and "--force" in err
    assert (out / "solution.csv").read_text() == "my notes"


@pytest.mark.solve
def test_solver_failure_exits_1_and_still_writes(tmp_path, capsys):
    src = write_variant(DATA / "brachistochrone.yaml", tmp_path, solver={"max_iter": 3, "print_level": 0})
    out = tmp_path / "out"
    assert main(["solve", str(src), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "the solver did not converge: Maximum_Iterations_Exceeded" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is False


@pytest.mark.solve
def test_infeasible_problem_exits_1(tmp_path, capsys):
    # the block cannot move 1 m in 1 s with |u| <= 1 (it needs peak |u| >= 4)
    src = write_variant(DATA / "block_move.yaml", tmp_path,
                        bounds={"inputs": {"u": [-1, 1]}}, solver={"print_level": 0, "max_iter": 200})
    assert main(["solve", str(src), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    assert "the solver did not converge: Infeasible_Problem_Detected" in capsys.readouterr().err


@pytest.mark.unit
def test_bad_arguments_exit_2(capsys):
    assert main(["solve"]) == 2
    assert "the following arguments are required: file" in capsys.readouterr().err
    assert main(["frobnicate"]) == 2
    assert "invalid choice: 'frobnicate'" in capsys.readouterr().err


@pytest.mark.unit
def test_a_users_collocation_csv_is_refused_before_the_solve(tmp_path, capsys, monkeypatch):
    import hybridopt.solve.problem

    def no_solve(*args, **kwargs):
        raise AssertionError("the output directory should be refused before solving")

    monkeypatch.setattr(hybridopt.solve.problem.Problem, "solve", no_solve)
    src = write_variant(DATA / "block_move.yaml", tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "collocation.csv").write_text("mine")
    assert main(["solve", str(src), "--out", str(out), "--quiet"]) == 2
    assert f"{out}: would overwrite collocation.csv, which hybridopt did not write" in capsys.readouterr().err
    assert not (out / "summary.json").exists()


@pytest.mark.unit
def test_help_speaks_to_users_and_every_command_has_an_example(capsys):
    from hybridopt.cli import build_parser

    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "The ``hybridopt`` command" not in text and "legged robots" in text
    assert "hybridopt new legged mywalker.yaml" in text
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name in sub.choices:
        assert main([name, "--help"]) == 0
        text = capsys.readouterr().out
        assert "example:\n  hybridopt " + name in text, name


@pytest.mark.solve
def test_newcomer_path(tmp_path, monkeypatch, capsys):
    """The README's first four commands, from an empty directory."""
    monkeypatch.chdir(tmp_path)
    assert main(["models"]) == 0
    assert "hopper" in capsys.readouterr().out
    assert main(["new", "legged", "mywalker.yaml"]) == 0
    assert main(["solve", "mywalker.yaml", "--quiet"]) == 0
    assert main(["report", "results/mywalker"]) == 0
    assert "results/mywalker/report.html" in capsys.readouterr().out
    page = (tmp_path / "results" / "mywalker" / "report.html").read_text()
    assert "<h1>mywalker</h1>" in page and 'id="fig-xz"' in page


def _coarse(tmp_path, **top):
    # the hyper-sensitive problem on 6 trapezoidal intervals: Ipopt converges, but each interval's
    # local error (~0.1) is far outside a tight verify tolerance
    return write_variant(DATA / "hypersensitive.yaml", tmp_path, "trapezoidal", 6, **top)


@pytest.mark.solve
def test_exit_code_3_from_the_process_when_verification_fails(tmp_path):
    import subprocess
    import sys

    strict = _coarse(tmp_path, verify={"atol": 1e-4, "rtol": 1e-4})
    cmd = [sys.executable, "-m", "hybridopt.cli", "solve", str(strict), "--quiet"]
    done = subprocess.run([*cmd, "--out", str(tmp_path / "a")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 3, done.stderr
    assert "converged" in done.stdout and "verification FAILED" in done.stdout
    assert "failed its verification: local error too large in phase 0 (run): x off by" in done.stderr
    assert "interval" in done.stderr and "Traceback" not in done.stderr
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["success"] is True and summary["verification"]["ok"] is False
    # the file's own mesh (Hermite–Simpson, 20 intervals) verifies with the default tolerances: 0
    fine = DATA / "hypersensitive.yaml"
    done = subprocess.run([sys.executable, "-m", "hybridopt.cli", "solve", str(fine), "--quiet",
                           "--out", str(tmp_path / "c")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "verification         ok" in done.stdout


@pytest.mark.solve
def test_verify_tolerances_from_the_command_line_and_no_verify(tmp_path, capsys):
    strict = _coarse(tmp_path, verify={"atol": 1e-4, "rtol": 1e-4})
    assert main(["solve", str(strict), "--out", str(tmp_path / "a"), "--quiet"]) == 3
    assert main(["solve", str(strict), "--out", str(tmp_path / "b"), "--quiet", "--atol", "1",
                 "--rtol", "1"]) == 0
    assert main(["solve", str(strict), "--out", str(tmp_path / "c"), "--quiet", "--no-verify"]) == 0
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert "verification" not in summary and "discretization_error" in summary
    bad = write_variant(DATA / "hypersensitive.yaml", tmp_path, verify={"atol": "x", "tol": 1})
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "verify.atol" in err and "unknown key 'tol'" in err


# -- reliability round 2 (issue 11): arguments are checked like file values -------------------------


@pytest.mark.parametrize("argv, words", [
    (["simulate", "configs/ball.yaml", "--initial", "x=nan"], "finite"),
    (["simulate", "configs/ball.yaml", "--initial", "x=1e400"], "finite"),
    (["schedule", "configs"], "directory"),
    (["check", "configs"], "directory"),
])
@pytest.mark.solve
def test_bad_arguments_are_exit_2_with_a_message(tmp_path, capsys, monkeypatch, argv, words):
    from conftest import ROOT, no_internal_failure

    monkeypatch.chdir(ROOT)
    argv = [*argv, "--out", str(tmp_path / "o")] if argv[0] == "simulate" else argv
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and no_internal_failure(err)


@pytest.mark.solve
def test_the_program_ends_a_solve_without_teardown_and_loses_no_output(tmp_path):
    """`hybridopt solve` leaves by os._exit once done: its output is flushed first, its files
    and lock are in place, and the exit code is the command's (also for a bad file: 2)."""
    import subprocess
    import sys
    from pathlib import Path

    ball = Path(__file__).parent.parent / "configs" / "ball.yaml"
    out = tmp_path / "ball"
    done = subprocess.run([sys.executable, "-m", "hybridopt.cli", "solve", str(ball), "--quiet",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "ball: converged" in done.stdout and done.stdout.rstrip().splitlines()[-1].startswith("wrote ")
    assert json.loads((out / "summary.json").read_text())["success"] is True
    assert (out / "solution.png").stat().st_size > 10_000
    again = subprocess.run([sys.executable, "-m", "hybridopt.cli", "solve", str(ball), "--quiet",
                            "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr  # its lock and journal were left in order
    bad = tmp_path / "bad.yaml"
    bad.write_text(ball.read_text().replace("\nname: ball\n", "\nname: ball\ncolour: red\n", 1))
    done = subprocess.run([sys.executable, "-m", "hybridopt.cli", "solve", str(bad), "--out",
                           str(tmp_path / "bad")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "unknown key 'colour'" in done.stderr
