"""Forked copies: the protocol, the fallbacks, and the measurements and coarse start equal to inline."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

import hybridopt
from hybridopt.solve import forked, pipeline
from hybridopt.solve.forked import ForkedCopy

ROOT = Path(__file__).resolve().parent.parent

needs_fork = pytest.mark.skipif(not forked.enabled(), reason="fork needs Linux and two cores")


@pytest.fixture(autouse=True)
def _an_idle_core(monkeypatch):
    """A copy with a warm-up is made only when the load leaves a core idle; here, always (the
    gate itself is tested below)."""
    monkeypatch.setattr(forked, "idle_core", lambda: True)


def _ready(copy: ForkedCopy, within: float = 10.0) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        if copy.ready():
            return True
        time.sleep(0.005)
    return False


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.unit
@needs_fork
def test_the_copy_answers_what_its_function_returns_for_what_is_sent():
    warmed = []
    copy = ForkedCopy.start(lambda sent: {"twice": 2 * sent["x"], "pid": os.getpid()},
                            lambda: warmed.append(1))
    assert copy is not None and _ready(copy)
    assert copy.submit({"x": np.arange(3.0)})
    answer = copy.result()
    np.testing.assert_array_equal(answer["twice"], [0.0, 2.0, 4.0])
    assert answer["pid"] != os.getpid()  # computed in the copy
    assert warmed == []  # ... whose warm-up ran there, not here


@pytest.mark.unit
@needs_fork
def test_a_large_outcome_and_answer_cross_the_pipes_whole():
    w = np.linspace(0.0, 1.0, 300_000)  # 2.4 MB each way, far beyond a pipe's buffer
    copy = ForkedCopy.start(lambda sent: sent[::-1])
    assert _ready(copy) and copy.submit(w)
    np.testing.assert_array_equal(copy.result(), w[::-1])


@pytest.mark.unit
@needs_fork
def test_a_copy_that_fails_or_dies_gives_none_and_is_reaped():
    def fails(sent):
        raise ValueError("no")

    for measure in (fails, lambda sent: os._exit(3)):
        copy = ForkedCopy.start(measure)
        pid = copy._pid
        assert _ready(copy) and copy.submit(1)
        assert copy.result() is None
        assert _gone(pid)


@pytest.mark.unit
@needs_fork
def test_a_copy_still_warming_up_is_ended_and_the_caller_measures_inline():
    copy = ForkedCopy.start(lambda sent: sent, lambda: time.sleep(30))
    pid = copy._pid
    t0 = time.perf_counter()
    assert copy.submit(1) is False  # not ready: waiting would be slower than measuring here
    assert copy.result() is None
    assert time.perf_counter() - t0 < 5.0 and _gone(pid)


@pytest.mark.unit
@needs_fork
def test_a_copy_without_input_answers_at_once_and_may_keep_the_output(capfd):
    copy = ForkedCopy.start(lambda _: print("from the copy") or os.getpid(), takes_input=False, output=True)
    pid = copy.result(30.0)
    assert pid is not None and pid != os.getpid()
    assert "from the copy" in capfd.readouterr().out
    silent = ForkedCopy.start(lambda _: print("unseen") or 1, takes_input=False)
    assert silent.result(30.0) == 1
    assert "unseen" not in capfd.readouterr().out


@pytest.mark.unit
@needs_fork
def test_a_busy_machine_gets_no_speculative_copy(monkeypatch):
    monkeypatch.setattr(forked, "idle_core", lambda: False)
    assert ForkedCopy.start(lambda sent: sent, lambda: None) is None  # a warm-up: speculation
    copy = ForkedCopy.start(lambda _: 7, takes_input=False)  # work that is needed anyway
    assert copy is not None and copy.result(30.0) == 7


@pytest.mark.unit
def test_the_load_gate_reads_the_tasks_runnable_now(monkeypatch, tmp_path):
    """Fewer runnable tasks of other processes than the other cores: a core is free, whatever
    the minute's average says (this process's own running threads are not others); without
    the kernel's count, the average with half a core spare."""
    monkeypatch.undo()  # the real gate
    monkeypatch.setattr(forked.os, "cpu_count", lambda: 4)
    monkeypatch.setattr(forked.os, "getloadavg", lambda: (3.9, 0.0, 0.0))
    loadavg, tasks = tmp_path / "loadavg", tmp_path / "task"
    for k, state in enumerate("RSR"):  # two of this process's threads running
        (tasks / str(100 + k)).mkdir(parents=True)
        (tasks / str(100 + k) / "stat").write_text(f"{100 + k} (py (th) {k}) {state} 1 2 3\n")
    monkeypatch.setattr(forked, "LOADAVG", str(loadavg))
    monkeypatch.setattr(forked, "TASKS", str(tasks))
    loadavg.write_text("3.90 2.10 1.50 4/412 31456\n")
    assert forked.others_runnable() == 2 and forked.idle_core()
    loadavg.write_text("0.20 0.10 0.05 5/412 31456\n")
    assert forked.others_runnable() == 3 and not forked.idle_core()
    loadavg.unlink()  # no such count: the load average
    assert forked.others_runnable() is None and not forked.idle_core()
    monkeypatch.setattr(forked.os, "getloadavg", lambda: (3.4, 0.0, 0.0))
    assert forked.idle_core()  # about one core's worth free


@pytest.mark.unit
def test_the_switch_turns_the_copy_off(monkeypatch):
    monkeypatch.setenv(forked.ENV_SWITCH, "0")
    assert not forked.enabled()
    assert ForkedCopy.start(lambda sent: sent) is None


def _without_timings(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("build_seconds", "solve_seconds")}


@pytest.mark.solve
@needs_fork
@pytest.mark.parametrize("name", ["hopper", "compass_gait_mech", "ball"])
def test_the_copy_measures_exactly_what_the_inline_path_does(name, monkeypatch, tmp_path):
    """Local errors, their estimate, the local check and the replays of a hybrid plan (a
    hand-written model, a mechanical one with its impact maps, a bouncing ball): the summary and
    the local errors with the copy equal those measured inline, bit for bit."""
    answered = []
    submit, result = ForkedCopy.submit, ForkedCopy.result

    def patient(self, outcome):  # on a loaded machine the copy may still be warming up when
        assert _ready(self, 60.0)  # Ipopt returns (and would be ended); here it is waited for
        return submit(self, outcome)

    def spy(self, *args, **kwargs):
        got = result(self, *args, **kwargs)
        answered.append(got is not None)
        return got

    monkeypatch.setattr(ForkedCopy, "submit", patient)
    monkeypatch.setattr(ForkedCopy, "result", spy)
    problem = hybridopt.load(ROOT / "configs" / f"{name}.yaml", out=str(tmp_path))
    forked = pipeline.solve(problem, fork=True)
    inline = pipeline.solve(problem, fork=False)
    assert answered == [True]
    assert _without_timings(forked.summary) == _without_timings(inline.summary)
    assert list(forked.summary) == list(inline.summary)  # summary.json's order too
    assert forked.summary["verification"]["ok"] is True
    if inline.local_errors is None:
        assert forked.local_errors is None
    else:
        for a, b in zip(inline.local_errors, forked.local_errors, strict=True):
            np.testing.assert_array_equal(a.errors, b.errors)


@pytest.mark.solve
def test_a_contact_implicit_solve_measures_inline(tmp_path):
    """Its QP replay hot-starts each QP from the last: no copy is forked for it."""
    problem = hybridopt.load(ROOT / "configs" / "brick_push.yaml", out=str(tmp_path))
    options = pipeline.verify_options(problem)
    assert pipeline._fork(problem, problem.transcribe(), np.zeros(1), options) is None


@pytest.mark.solve
@needs_fork
def test_a_run_with_copies_writes_the_tables_early_and_the_same_files(tmp_path):
    """``run(fork=True)`` writes solution.csv and collocation.csv once the solution is unpacked
    (the journal begun), while the copy measures, and then the rest: the same files, the same
    tables byte for byte, the same summary but its timings, as a run without copies."""
    from hybridopt.output.files import OutputDir
    from hybridopt.solve.run import run
    from hybridopt.solve.solution import Solution

    seen = []
    write_tables = Solution.write_tables

    def spy(self, out_dir, **kw):
        written = write_tables(self, out_dir, **kw)
        # written before the measurements: no verification in the summary yet, journal "writing"
        seen.append(("verification" in self.summary, OutputDir(out_dir).state(),
                     sorted(p.name for p in written)))
        return written

    mp = pytest.MonkeyPatch()
    mp.setattr(Solution, "write_tables", spy)
    try:
        a = run(ROOT / "configs" / "hopper.yaml", out=str(tmp_path / "fork"), fork=True)
        b = run(ROOT / "configs" / "hopper.yaml", out=str(tmp_path / "inline"), fork=False)
    finally:
        mp.undo()
    assert seen[0] == (False, "writing", ["collocation.csv", "solution.csv"])
    assert sorted(p.name for p in a.files) == sorted(p.name for p in b.files)
    for name in ("solution.csv", "collocation.csv"):
        assert (tmp_path / "fork" / name).read_bytes() == (tmp_path / "inline" / name).read_bytes()
    assert _without_timings(a.solution.summary) == _without_timings(b.solution.summary)
    assert OutputDir(tmp_path / "fork").state() == "complete"
