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
