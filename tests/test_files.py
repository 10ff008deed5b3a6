"""Atomic writes, CSV round trips, and the output-directory guard."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridopt.output.files import OutputDir, OutputError, read_csv, write_csv, write_json


@pytest.mark.unit
def test_csv_round_trip_keeps_full_precision(tmp_path):
    v = [1 / 3, np.pi, 1e-17]
    write_csv(tmp_path / "a.csv", ["phase", "mode", "t"], [[0, "m", x] for x in v])
    t = read_csv(tmp_path / "a.csv")
    assert t.columns["mode"] == ["m"] * 3
    assert np.array_equal(t.columns["t"], np.array(v))


@pytest.mark.unit
def test_no_temporary_files_left(tmp_path):
    write_json(tmp_path / "s.json", {"x": np.float64(1.5), "bad": float("inf")})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]
    assert '"bad": "inf"' in (tmp_path / "s.json").read_text()


@pytest.mark.unit
def test_foreign_files_are_not_overwritten(tmp_path):
    (tmp_path / "solution.csv").write_text("mine")
    guard = OutputDir(tmp_path)
    with pytest.raises(OutputError, match="would overwrite solution.csv, which hybridopt did not write"):
        guard.check(["solution.csv"])
    assert OutputDir(tmp_path, force=True).check(["solution.csv"]) is None  # --force: allowed
    assert (tmp_path / "solution.csv").read_text() == "mine"  # checking never touches the file


@pytest.mark.unit
def test_own_files_may_be_rewritten(tmp_path):
    guard = OutputDir(tmp_path)
    path = write_csv(tmp_path / "solution.csv", ["t"], [[0.0]])
    guard.record([path])
    manifest = json.loads((tmp_path / ".hybridopt.json").read_text())
    assert manifest["files"] == ["solution.csv"]
    assert guard.check(["solution.csv"]) is None  # recorded: may be rewritten
    (tmp_path / "notes.txt").write_text("mine")  # ... while a file beside it that it did not write
    with pytest.raises(OutputError, match="would overwrite notes.txt"):
        guard.check(["solution.csv", "notes.txt"])


# -- reliability round 2 (issue 11): output safety ------------------------------------------------

import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
from pathlib import Path  # noqa: E402

from conftest import no_internal_failure, run_cli  # noqa: E402

BALL = Path(__file__).parent.parent / "configs" / "ball.yaml"


def _solve_killed(out: Path) -> int:
    """Solve the ball into ``out`` in a child process that dies like ``kill -9`` when solution.png
    is to be written (drawn here, or taken from the plot worker)."""
    code = textwrap.dedent(f"""
        import os, sys
        import hybridopt.output.plots as plots, hybridopt.output.plot_worker as worker
        plots.plot_solution = lambda *a, **k: os._exit(9)
        worker.PlotWorker.result = lambda *a, **k: os._exit(9)
        from hybridopt.cli import main
        sys.exit(main(["solve", {str(BALL)!r}, "--out", {str(out)!r}, "--quiet"]))
    """)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=300).returncode


@pytest.mark.solve
def test_a_killed_run_never_locks_out_a_plain_rerun(tmp_path, capsys):
    out = tmp_path / "ball"
    assert _solve_killed(out) == 9
    assert (out / "solution.csv").exists()  # written before the kill
    rc, _, err = run_cli(capsys, "solve", BALL, "--out", out, "--quiet")
    assert rc == 0, err
    assert "did not write" not in err


@pytest.mark.solve
def test_a_killed_rerun_never_leaves_a_mix_of_two_runs(tmp_path, capsys):
    out = tmp_path / "ball"
    assert run_cli(capsys, "solve", BALL, "--out", out, "--quiet")[0] == 0
    assert (out / "summary.json").exists() and (out / "solution.png").exists()
    assert _solve_killed(out) == 9  # the new CSVs are written, the plot and summary not yet
    assert not (out / "summary.json").exists() and not (out / "solution.png").exists()
    rc, _, err = run_cli(capsys, "verify", out)
    assert rc == 2 and "interrupted" in err
    assert json.loads((out / ".hybridopt.json").read_text())["state"] == "writing"


@pytest.mark.solve
def test_a_full_disk_is_exit_2_and_never_locks_out_a_rerun(tmp_path, capsys, monkeypatch):
    import errno

    real = os.replace

    def full(src, dst, *args, **kwargs):  # the disk fills up as the plot is written
        if str(dst).endswith("solution.png"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst, *args, **kwargs)

    out = tmp_path / "ball"
    with monkeypatch.context() as m:
        m.setattr(os, "replace", full)
        rc, _, err = run_cli(capsys, "solve", BALL, "--out", out, "--quiet")
    assert rc == 2 and "No space left on device" in err and no_internal_failure(err)
    rc, _, err = run_cli(capsys, "solve", BALL, "--out", out, "--quiet")
    assert rc == 0, err


@pytest.mark.solve
def test_a_second_run_into_a_locked_directory_is_refused_clearly(tmp_path, capsys):
    out = tmp_path / "ball"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom hybridopt.output.files import OutputDir\n"
         f"OutputDir({str(out)!r}).check([])\nprint('locked', flush=True)\ntime.sleep(120)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        rc, _, err = run_cli(capsys, "solve", BALL, "--out", out, "--quiet")
    finally:
        holder.kill()
        holder.wait()
    assert rc == 2 and "another hybridopt run" in err and f"pid {holder.pid}" in err
    assert "did not write" not in err
    assert run_cli(capsys, "solve", BALL, "--out", out, "--quiet")[0] == 0  # the lock died with it


@pytest.mark.unit
def test_files_get_the_users_umask(tmp_path):
    old = os.umask(0o022)
    try:
        write_json(tmp_path / "s.json", {"a": 1})
        os.umask(0o077)
        write_json(tmp_path / "private.json", {"a": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "s.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "private.json").stat().st_mode & 0o777 == 0o600


@pytest.mark.solve
def test_a_users_manifest_named_file_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "ball"
    out.mkdir()
    (out / ".hybridopt.json").write_text("my notes\n")
    rc, _, err = run_cli(capsys, "solve", BALL, "--out", out, "--quiet")
    assert rc == 2 and ".hybridopt.json" in err and "not written by hybridopt" in err
    assert (out / ".hybridopt.json").read_text() == "my notes\n"


@pytest.mark.solve
def test_an_unwritable_output_directory_is_found_before_the_solve(tmp_path, capsys, monkeypatch):
    from hybridopt.solve.problem import Problem

    def never(*args, **kwargs):
        raise AssertionError("solved although the output directory cannot be written")

    monkeypatch.setattr(Problem, "solve", never)
    (tmp_path / "file").write_text("a file, not a directory")
    for out in (tmp_path / "file" / "sub", tmp_path / ("d" * 300)):
        rc, _, err = run_cli(capsys, "solve", BALL, "--out", out, "--quiet")
        assert rc == 2 and "output directory" in err and no_internal_failure(err)


def _summary_with_schedule(tmp_path) -> Path:
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({"contact_schedule": [
        {"mode": "free", "t0": 0.0, "t1": 0.3, "knots": [0, 3]},
        {"mode": "contact: yes", "t0": 0.3, "t1": 1.0, "knots": [3, 10]}]}))
    return path


@pytest.mark.unit
def test_schedule_out_never_overwrites_a_users_file(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("mine\n")
    rc, _, err = run_cli(capsys, "schedule", _summary_with_schedule(tmp_path), "--out", notes)
    assert rc == 2 and "did not write" in err
    assert notes.read_text() == "mine\n"
    rc, _, err = run_cli(capsys, "schedule", _summary_with_schedule(tmp_path), "--out", tmp_path / "s.yaml")
    assert rc == 0, err
    assert run_cli(capsys, "schedule", _summary_with_schedule(tmp_path), "--out", tmp_path / "s.yaml")[0] == 0


@pytest.mark.unit
def test_a_csv_with_a_byte_order_mark_reads_its_first_column(tmp_path):
    path = tmp_path / "a.csv"
    path.write_bytes("\ufeffphase,mode,t\n0,m,0.5\n".encode())
    t = read_csv(path)
    assert t.header == ["phase", "mode", "t"] and t.columns["phase"][0] == 0


@pytest.mark.unit
def test_reading_a_fifo_or_device_is_refused(tmp_path):
    fifo = tmp_path / "f.csv"
    os.mkfifo(fifo)
    code = textwrap.dedent("""
        import sys
        from hybridopt.errors import InputError
        from hybridopt.output.files import read_csv
        try:
            read_csv(sys.argv[1])
        except InputError as exc:
            print(exc)
    """)
    for path, words in ((fifo, "FIFO"), ("/dev/zero", "device")):  # a child: the old reader hung
        proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                              timeout=60)
        assert words in proc.stdout
