"""``hybridopt sweep``: known answers over a grid, locally and on Dask; continuation; multi-start;
interruption and resumption; bad arguments."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import DATA, ROOT

from hybridopt.cli import main

pytestmark = pytest.mark.solve

BLOCK = DATA / "block_move.yaml"
BLOCK_GRID = ["--vary", "final.x=0.5:2:4", "--vary", "sequence[0].duration=1,1.5,2",
              "--set", "output.plot=false"]
TIMING = {"build_seconds", "solve_seconds", "dir"}


def rows_of(out: Path) -> list[dict[str, str]]:
    with open(out / "sweep.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def summaries_of(out: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sorted((out / "points").glob("*/summary.json"))}


def check_block_closed_form(out: Path) -> None:
    """J* = 12 d²/T³ at every point of the d × T grid, each point a full result directory."""
    rows = rows_of(out)
    assert len(rows) == 12 and sorted(int(r["index"]) for r in rows) == list(range(12))
    for r in rows:
        d, T = float(r["final.x"]), float(r["sequence[0].duration"])
        assert r["success"] == "true" and r["verification"] == "ok"
        assert float(r["objective"]) == pytest.approx(12 * d**2 / T**3, rel=1e-6)
        assert float(r["max_defect"]) < 1e-9 and float(r["total_duration"]) == pytest.approx(T)
        point = out / r["dir"]
        for name in ("solution.csv", "collocation.csv", "summary.json"):
            assert (point / name).is_file()
    assert {(float(r["final.x"]), float(r["sequence[0].duration"])) for r in rows} == \
        {(d, T) for d in (0.5, 1.0, 1.5, 2.0) for T in (1.0, 1.5, 2.0)}
    sweep = json.loads((out / "sweep.json").read_text())
    assert sweep["done"] == sweep["points"] == 12 and sweep["converged"] == 12
    assert (out / "sweep.png").stat().st_size > 10_000  # a heat map for two axes


@pytest.fixture(scope="module")
def local_block_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "sweep"
    code = main(["sweep", str(BLOCK), *BLOCK_GRID, "--out", str(out), "--workers", "2", "--quiet",
                 "--plot", "iterations", "--plot", "phases[0].duration"])
    return code, out


def test_block_move_grid_matches_the_closed_form_with_local_workers(local_block_sweep):
    code, out = local_block_sweep
    assert code == 0
    check_block_closed_form(out)
    rows = rows_of(out)
    for r in rows:  # the --plot fields are columns too
        assert int(r["iterations"]) >= 1
        assert float(r["phases[0].duration"]) == float(r["sequence[0].duration"])
    workers = {s["sweep"]["worker"] for s in summaries_of(out).values()}
    assert 1 <= len(workers) <= 2  # 12 points on at most 2 processes: imports paid per worker
    assert all(s["overrides"][-2:] == [f"--vary final.x=0.5:2:4 (value {s['sweep']['values']['final.x']!r})",
                                       "--vary sequence[0].duration=1,1.5,2 (value "
                                       f"{s['sweep']['values']['sequence[0].duration']!r})"]
               for s in summaries_of(out).values())


def test_block_move_grid_on_a_dask_local_cluster_agrees(local_block_sweep, tmp_path):
    from distributed import LocalCluster

    out = tmp_path / "dask"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        code = main(["sweep", str(BLOCK), *BLOCK_GRID, "--out", str(out), "--quiet",
                     "--plot", "iterations", "--plot", "phases[0].duration",
                     "--scheduler", cluster.scheduler_address])
        workers = {s["sweep"]["worker"] for s in summaries_of(out).values()}
        pids = {f"{os.uname().nodename}:{w.pid}" for w in cluster.workers.values() if hasattr(w, "pid")}
    assert code == 0
    check_block_closed_form(out)
    assert len(workers) <= 2 and (not pids or workers <= pids)  # solved on the cluster's workers
    local, remote = rows_of(local_block_sweep[1]), rows_of(out)
    assert list(local[0]) == list(remote[0])
    for a, b in zip(local, remote):
        for key in a:
            if key in TIMING:
                continue
            try:
                assert float(a[key]) == pytest.approx(float(b[key]), rel=1e-9, abs=1e-14), key
            except ValueError:
                assert a[key] == b[key], key


HOPPER_FAMILY = ["--vary", "final.xb,final.xf=1.4:1.8:5", "--set", "transcription.knots=12",
                 "--set", "output.animate=false", "--set", "output.plot=false"]


def test_continuation_takes_fewer_iterations_than_cold_starts(tmp_path, capsys):
    """The hopper's gait family over forward distance: each point warm-started from the last."""
    hopper = ROOT / "configs" / "hopper.yaml"
    assert main(["sweep", str(hopper), *HOPPER_FAMILY, "--out", str(tmp_path / "cold"), "--workers", "2",
                 "--quiet"]) == 0
    assert main(["sweep", str(hopper), *HOPPER_FAMILY, "--out", str(tmp_path / "warm"), "--continuation",
                 "--quiet"]) == 0
    cold, warm = rows_of(tmp_path / "cold"), rows_of(tmp_path / "warm")
    assert all(r["success"] == "true" for r in cold + warm)
    for a, b in zip(cold, warm):  # the same optimum, found faster
        assert float(b["objective"]) == pytest.approx(float(a["objective"]), rel=1e-6)
    n_cold, n_warm = (sum(int(r["iterations"]) for r in rows) for rows in (cold, warm))
    print(f"hopper distance family, 5 points: {n_cold} Ipopt iterations cold, {n_warm} with continuation")
    assert n_warm < n_cold
    chain = summaries_of(tmp_path / "warm")
    assert chain["0"]["sweep"]["guess"] is None
    for k in range(1, 5):  # each from the last converged point
        assert chain[str(k)]["sweep"]["guess"] == str((tmp_path / "warm" / "points" / str(k - 1)
                                                       / "solution.csv").resolve())


def test_multistart_finds_the_bang_bang_push_a_single_penalty_solve_misses(tmp_path):
    """Minimum-time push over 1 m, |fx| <= 20: T* = v/a1 + v/a2, a1,2 = 20 ∓ μ m g, v = √(2/(1/a1 + 1/a2))."""
    out = tmp_path / "ms"
    code = main(["sweep", str(ROOT / "configs" / "brick_push.yaml"), "--set", "horizon.duration=[0.1, 2.0]",
                 "--set", "cost={time: 1}", "--vary", "params.mu=0.5", "--multistart", "4", "--seed", "0",
                 "--set", "output.plot=false",
                 "--out", str(out), "--workers", "1", "--quiet"])
    assert code == 0
    a1, a2 = 20 - 0.5 * 9.81, 20 + 0.5 * 9.81
    v = math.sqrt(2 / (1 / a1 + 1 / a2))
    (row,) = rows_of(out)
    summary = summaries_of(out)["0"]
    ms = summary["multistart"]
    assert ms["objectives"][0] == pytest.approx(0.512, abs=1e-3)  # the file's own guess: stuck at 0.512 s
    assert float(row["total_duration"]) == pytest.approx(v / a1 + v / a2, abs=1e-3)  # 0.4613 s
    assert float(row["objective"]) == pytest.approx(v / a1 + v / a2, abs=1e-3)
    assert int(row["starts"]) == 4 and int(row["converged_starts"]) == ms["converged"] >= 2
    assert float(row["objective_spread"]) > 0.04 and ms["best_start"] > 0
    assert summary["verification"]["ok"] is True


def test_a_failed_point_does_not_stop_the_sweep_and_counts_as_done(tmp_path, capsys):
    # 1 m in 0.2 s needs a peak |u| of 6 d / T² = 150 > 10: that point is infeasible
    args = ["sweep", str(BLOCK), "--vary", "sequence[0].duration=0.2,1", "--set", "bounds.inputs.u=[-10, 10]",
            "--set", "solver.max_iter=60", "--out", str(tmp_path / "f"), "--workers", "2", "--quiet"]
    assert main(args) == 1
    rows = rows_of(tmp_path / "f")
    assert [r["success"] for r in rows] == ["false", "true"]
    assert all((tmp_path / "f" / r["dir"] / "solution.png").is_file() for r in rows)  # the usual files
    assert float(rows[1]["objective"]) == pytest.approx(12.0, rel=1e-6)
    assert "1 converged, 1 failed" in capsys.readouterr().out
    assert main(args) == 1  # resumed: nothing solved again
    assert "2 from an earlier run, 0 solved now" in capsys.readouterr().out


CRASHING_MODEL = """import multiprocessing
import os

from hybridopt.models import HybridModel


def build():
    if CRASH and multiprocessing.parent_process() is not None:  # in a sweep's worker process
        os._exit(1)  # dies as a segfault in a solver would
    m = HybridModel("block")
    v, u = m.state("v"), m.input("u")
    m.state("x")
    m.add_mode("move", {"x": v, "v": u})
    return m
"""


def test_a_point_that_kills_its_worker_process_fails_alone(tmp_path, capsys):
    for name, crash in (("crash.py", True), ("ok.py", False), ("ok2.py", False)):
        (tmp_path / name).write_text(f"CRASH = {crash}\n" + CRASHING_MODEL)
    path = tmp_path / "p.yaml"
    path.write_text(BLOCK.read_text().replace("model:\n  states: [x, v]\n  inputs: [u]\n  modes:\n    move:\n"
                                              "      dynamics: {x: v, v: u}\n", "model: ok.py\n"))
    assert "model: ok.py" in path.read_text()
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--vary", "model=ok.py,crash.py,ok2.py", "--set", "output.plot=false",
                 "--out", str(out), "--workers", "2", "--quiet"]) == 1
    rows = rows_of(out)
    assert [r["success"] for r in rows] == ["true", "false", "true"]
    assert "worker process died" in rows[1]["status"]
    assert all(float(rows[k]["objective"]) == pytest.approx(12.0, rel=1e-8) for k in (0, 2))
    assert not (out / "points" / "1" / "summary.json").exists()  # not done: a re-run tries it again


def _wait_for_rows(out: Path, n: int, proc: subprocess.Popen, timeout: float = 120) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if len(rows_of(out)) >= n:
                return
        except (OSError, csv.Error):
            pass
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the sweep made no progress")


def _quiet(out: Path, seconds: float = 2.0) -> None:
    """Wait until no point's summary changes for ``seconds`` (workers of a killed sweep end)."""
    last = None
    while True:
        now = {p.parent.name: p.stat().st_mtime_ns for p in (out / "points").glob("*/summary.json")}
        if now == last:
            return
        last = now
        time.sleep(seconds)


@pytest.mark.parametrize("how", ["SIGINT", "SIGKILL"])
def test_an_interrupted_sweep_resumes_and_solves_each_point_once(how, tmp_path, capsys):
    out = tmp_path / "s"
    args = ["sweep", str(BLOCK), "--vary", "final.x=0.5:2:4", "--vary", "sequence[0].duration=1:2:4",
            "--set", "output.plot=false", "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen([sys.executable, "-m", "hybridopt.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for_rows(out, 3, proc)
        if how == "SIGINT":  # Ctrl-C on a terminal: the whole process group
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    if how == "SIGINT":
        assert proc.returncode == 1 and "interrupted" in stderr and "Traceback" not in stderr
    else:
        assert proc.returncode == -signal.SIGKILL
    _quiet(out)
    before = {k: (out / "points" / k / "summary.json").read_bytes() for k in summaries_of(out)}
    partial = rows_of(out)  # a valid CSV of the points done (after kill -9, perhaps one behind)
    assert 3 <= len(partial) <= len(before) < 16
    assert {r["dir"].split("/")[-1] for r in partial} <= set(before)
    if how == "SIGINT":
        assert len(partial) == len(before)

    assert main([*args, "--quiet"]) == 0
    text = capsys.readouterr().out
    assert f"{len(before)} from an earlier run, {16 - len(before)} solved now" in text
    after = summaries_of(out)
    assert len(after) == 16
    for k, data in before.items():  # not solved again
        assert (out / "points" / k / "summary.json").read_bytes() == data
    first_runs = {json.loads(b)["sweep"]["run"] for b in before.values()}
    second = {s["sweep"]["run"] for k, s in after.items() if k not in before}
    assert len(second) == 1 and not second & first_runs
    rows = rows_of(out)
    assert sorted(int(r["index"]) for r in rows) == list(range(16))
    assert all(r["success"] == "true" for r in rows)


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("extra, words", [
    (["--vary", "final.xx=0:1:2"], ["final.xx (from --vary final.xx=0:1:2 (value 0))", "unknown state 'xx'"]),
    (["--vary", "params.k=1:2:2"], ["params.k (from --vary params.k=1:2:2", "unknown parameter 'k'"]),
    (["--vary", "sequence[4].knots=10,20"], ["--vary sequence[4].knots=10,20", "sequence has 1 item(s)"]),
    (["--vary", "final.x=a:b:3"], ["--vary final.x=a:b:3", "numbers, found LO 'a'"]),
    (["--vary", "final.x=0:1:0"], ["--vary final.x=0:1:0", "N >= 1"]),
    (["--vary", "sequence[0].knots=10,abc"], ["(from --vary sequence[0].knots=10,abc (value 'abc'))",
                                              "expected a whole number"]),
    (["--vary", "final.x=0:1:2", "--set", "sequence[0].knots=abc"],
     ["(from --set sequence[0].knots=abc)", "expected a whole number"]),
    (["--vary", "final.x=0:1:2", "--set", "final.x=3"], ["also set by --set final.x=3"]),
    ([], ["at least one --vary"]),
    (["--vary", "final.x=1,2", "--multistart", "0"], ["--multistart 0"]),
    (["--vary", "final.x=1,2", "--continuation", "--multistart", "3"], ["do not combine"]),
    (["--vary", "final.x=1,2", "--workers", "0"], ["--workers 0"]),
    (["--vary", "final.x=1,2", "--plot", "a..b"], ["--plot a..b"]),
])
def test_bad_sweep_arguments_exit_2_naming_the_argument(extra, words, tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["sweep", str(BLOCK), *extra, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for w in words:
        assert w in err
    assert not (out / "points").exists()


def test_an_unreachable_scheduler_is_an_input_error(tmp_path, capsys, monkeypatch):
    import hybridopt.study.executors as executors

    monkeypatch.setattr(executors, "CONNECT_TIMEOUT", 2.0)
    address = f"tcp://127.0.0.1:{_closed_port()}"
    assert main(["sweep", str(BLOCK), "--vary", "final.x=1,2", "--scheduler", address,
                 "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--scheduler {address}: cannot reach a Dask scheduler" in err and "Traceback" not in err
    assert not (tmp_path / "o" / "points").exists()


def test_without_dask_the_scheduler_option_says_what_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    assert main(["sweep", str(BLOCK), "--vary", "final.x=1,2", "--scheduler", "tcp://127.0.0.1:1",
                 "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'hybridopt[distributed]'" in err and "Traceback" not in err


def test_a_users_file_in_the_sweep_directory_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "sweep.csv").write_text("my notes")
    assert main(["sweep", str(BLOCK), "--vary", "final.x=1,2", "--out", str(out), "--quiet"]) == 2
    assert "did not write" in capsys.readouterr().err and (out / "sweep.csv").read_text() == "my notes"
