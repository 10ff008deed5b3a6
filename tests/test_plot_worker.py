"""The plot worker: solution.png drawn in a second process, byte for byte the figure drawn here."""

from __future__ import annotations

import io
import pickle
import struct

import numpy as np
import pytest

from hybridopt.cli import main
from hybridopt.output import plot_worker
from hybridopt.output.figure import draw_solution
from hybridopt.output.figure_data import SeriesPanel, SolutionFigure
from hybridopt.output.plot_worker import PlotWorker, serve


def _figure() -> SolutionFigure:
    t = np.concatenate([np.linspace(0, 1, 11), [np.nan], np.linspace(1, 2, 11)])
    z = np.where(np.isnan(t), np.nan, 1.0 - 0.5 * 9.81 * (t % 1.0) ** 2)
    return SolutionFigure(
        title="drop: converged; modes: fall, bounce", colors={"fall": "#dbe9f6", "bounce": "#fde3c8"},
        spans=[(0.0, 1.0, "#dbe9f6"), (1.0, 2.0, "#fde3c8")], switches=[1.0],
        panels=[SeriesPanel("positions", [("z", t, z)]), SeriesPanel("inputs", [("u", t, 0 * t)])],
        paths=[("ball", t, z, "C0")], contacts=[("ball", [1.0], [0.0])], ground=0.0)


def _frame(payload: bytes) -> bytes:
    return struct.pack(">Q", len(payload)) + payload


@pytest.mark.unit
def test_serve_answers_with_the_png_drawn_here():
    fig = _figure()
    out = io.BytesIO()
    assert serve(io.BytesIO(_frame(pickle.dumps(fig))), out) == 0
    reply = out.getvalue()
    assert reply[:2] == b"OK"
    (n,) = struct.unpack(">Q", reply[2:10])
    assert reply[10:] == draw_solution(fig) and n == len(reply) - 10
    assert reply[10:18] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.unit
def test_serve_reports_a_figure_it_cannot_draw_and_stops_quietly_without_one():
    out = io.BytesIO()
    serve(io.BytesIO(_frame(pickle.dumps({"not": "a figure"}))), out)
    assert out.getvalue()[:2] == b"ER" and b"AttributeError" in out.getvalue()
    empty = io.BytesIO()
    assert serve(io.BytesIO(b""), empty) == 0 and empty.getvalue() == b""  # the parent needed none


@pytest.mark.unit
def test_worker_process_draws_the_same_bytes(monkeypatch):
    monkeypatch.setattr(plot_worker.os, "cpu_count", lambda: 2)
    monkeypatch.delenv(plot_worker.ENV_SWITCH, raising=False)
    worker = PlotWorker.start()
    assert worker is not None
    fig = _figure()
    worker.submit(fig)
    assert worker.result() == draw_solution(fig)
    assert worker._proc.poll() is not None  # it has exited (and been reaped)


@pytest.mark.unit
def test_a_worker_that_fails_gives_none_and_is_stopped(monkeypatch):
    monkeypatch.setattr(plot_worker.os, "cpu_count", lambda: 2)
    worker = PlotWorker.start()
    worker.submit({"not": "a figure"})  # it answers with an error message
    assert worker.result() is None
    killed = PlotWorker.start()
    killed._proc.kill()
    killed.submit(_figure())  # the pipe is gone: no exception here, None from result()
    assert killed.result() is None
    unused = PlotWorker.start()
    unused.close()  # never given a figure: killed, not waited for
    assert unused._proc.poll() is not None
    assert unused.result() is None


@pytest.mark.unit
def test_switched_off_by_the_environment_or_one_core(monkeypatch):
    monkeypatch.setattr(plot_worker.os, "cpu_count", lambda: 2)
    monkeypatch.setenv(plot_worker.ENV_SWITCH, "0")
    assert PlotWorker.start() is None
    monkeypatch.delenv(plot_worker.ENV_SWITCH)
    monkeypatch.setattr(plot_worker.os, "cpu_count", lambda: 1)
    assert PlotWorker.start() is None


@pytest.mark.solve
def test_solve_writes_the_same_png_with_and_without_the_worker(tmp_path, monkeypatch):
    pngs = {}
    for switch in ("1", "0"):
        monkeypatch.setenv(plot_worker.ENV_SWITCH, switch)
        out = tmp_path / f"out{switch}"
        assert main(["solve", "configs/ball.yaml", "--quiet", "--out", str(out)]) == 0
        pngs[switch] = (out / "solution.png").read_bytes()
    assert pngs["1"] == pngs["0"] and len(pngs["1"]) > 10_000


@pytest.mark.unit
def test_the_worker_is_not_started_for_a_file_that_turns_the_plot_off(tmp_path):
    off = tmp_path / "off.yaml"
    off.write_text("name: x\noutput: {plot: false, csv: true}\n")
    on = tmp_path / "on.yaml"
    on.write_text("name: x\noutput: {csv: true}\n")
    assert plot_worker.plot_asked(off) is False
    assert plot_worker.plot_asked(on) is True
    assert plot_worker.plot_asked(off, ["output.plot=true"]) is True  # a --set may turn it on
    assert plot_worker.plot_asked(off, ["guess=linear"]) is False
    bad = tmp_path / "bad.yaml"
    bad.write_text("output: [unclosed\n")
    assert plot_worker.plot_asked(bad) is True  # the loader proper reports the error
    assert plot_worker.plot_asked(tmp_path / "missing.yaml") is True
    tagged = tmp_path / "tagged.yaml"
    tagged.write_text("output: !!python/object:os.system {plot: false}\n")
    assert plot_worker.plot_asked(tagged) is True  # no tag is ever constructed


@pytest.mark.solve
def test_solve_of_a_plotless_file_starts_no_worker(tmp_path, monkeypatch):
    from pathlib import Path

    started = []
    real = PlotWorker.start.__func__

    def spy(cls):
        started.append(True)
        return real(cls)

    monkeypatch.setattr(PlotWorker, "start", classmethod(spy))
    data = Path(__file__).parent / "data" / "block_move.yaml"
    text = data.read_text()
    assert "output" not in text
    plotless = tmp_path / "block_move.yaml"
    plotless.write_text(text + "output: {plot: false}\n")
    assert main(["solve", str(plotless), "--quiet", "--out", str(tmp_path / "out")]) == 0
    assert started == [] and not (tmp_path / "out" / "solution.png").exists()
    assert main(["solve", str(data), "--quiet", "--out", str(tmp_path / "out2")]) == 0
    assert started == [True] and (tmp_path / "out2" / "solution.png").exists()
