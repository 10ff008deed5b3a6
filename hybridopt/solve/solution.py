"""A solved trajectory: named per-phase arrays, the solve's record, and its measured residuals."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.output import files


def output_files(*, csv: bool, plot: bool, animate: bool, report: bool = False) -> list[str]:
    """Return the names :meth:`Solution.write` writes with these options."""
    names = ["summary.json"]
    if csv:
        names += ["solution.csv", "collocation.csv"]
    if plot:
        names.append("solution.png")
    if animate:
        names.append("animation.gif")
    if report:
        names.append("report.html")
    return names


@dataclass
class PhaseSolution:
    """One phase: knot times and named state/input arrays, plus every collocation point.

    ``states``/``inputs`` hold values at the knots (the CSV rows); ``points_t``, ``points_X``
    and ``points_U`` hold all collocation points (knots and interior points) in time order.
    ``extra`` holds further named per-knot columns (e.g. contact forces ``ground.normal``).
    """

    index: int
    mode: str
    t: np.ndarray
    states: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    duration: float
    points_t: np.ndarray | None = None
    points_X: np.ndarray | None = None
    points_U: np.ndarray | None = None
    modes: list[str] | None = None  # per-knot mode labels, when a phase holds several
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def t0(self) -> float:
        return float(self.t[0])

    def state_matrix(self, names: list[str]) -> np.ndarray:
        """Return the knot values of ``names`` as an (n, K) array."""
        return np.array([self.states[n] for n in names])

    def input_matrix(self, names: list[str]) -> np.ndarray:
        return np.array([self.inputs[n] for n in names]) if names else np.zeros((0, len(self.t)))


@dataclass
class Solution:
    """The answer of one solve, with everything needed to write and check it."""

    name: str
    state_names: list[str]
    input_names: list[str]
    phases: list[PhaseSolution]
    summary: dict[str, Any]
    scheme: str = "hermite-simpson"
    problem: Any = None

    @property
    def success(self) -> bool:
        return bool(self.summary.get("success"))

    @property
    def t_final(self) -> float:
        return float(self.phases[-1].t[-1])

    def extra_names(self) -> list[str]:
        names: list[str] = []
        for ph in self.phases:
            for k in ph.extra:
                if k not in names:
                    names.append(k)
        return names

    def rows(self) -> tuple[list[str], list[list[Any]]]:
        """Return the CSV header and rows: one per knot, in time order, phase by phase."""
        extra = self.extra_names()
        header = ["phase", "mode", "t", *self.state_names, *self.input_names, *extra]
        rows = []
        for ph in self.phases:
            for k in range(len(ph.t)):
                mode = ph.modes[k] if ph.modes else ph.mode
                row = [ph.index, mode, ph.t[k]]
                row += [ph.states[n][k] for n in self.state_names]
                row += [ph.inputs[n][k] for n in self.input_names]
                row += [ph.extra[n][k] if n in ph.extra else float("nan") for n in extra]
                rows.append(row)
        return header, rows

    def point_rows(self) -> tuple[list[str], list[list[Any]]]:
        """Return header and rows of every collocation point (``point``: knot or interior)."""
        header = ["phase", "mode", "t", "point", *self.state_names, *self.input_names]
        rows = []
        for ph in self.phases:
            if ph.points_t is None:
                continue
            stride = max(1, (len(ph.points_t) - 1) // max(1, len(ph.t) - 1))
            for k in range(len(ph.points_t)):
                kind = "knot" if k % stride == 0 else "interior"
                row = [ph.index, ph.mode, ph.points_t[k], kind]
                row += list(ph.points_X[:, k]) + (list(ph.points_U[:, k]) if ph.points_U.size else [])
                rows.append(row)
        return header, rows

    def to_csv(self, path: str | Path) -> Path:
        """Write ``solution.csv`` (one row per knot) atomically; return the path."""
        header, rows = self.rows()
        return files.write_csv(path, header, rows)

    def write(self, out_dir: str | Path, *, csv: bool = True, plot: bool = True,
              animate: bool = False, force: bool = False, report: bool = False) -> list[Path]:
        """Write the outputs into ``out_dir``; return the files written."""
        out = Path(out_dir)
        guard = files.OutputDir(out, force=force)
        guard.check(output_files(csv=csv, plot=plot, animate=animate, report=report))
        written = []
        if csv:
            written.append(self.to_csv(out / "solution.csv"))
            header, rows = self.point_rows()
            if rows:
                written.append(files.write_csv(out / "collocation.csv", header, rows))
        if plot:
            from hybridopt.output.plots import plot_solution

            written.append(plot_solution(self, out / "solution.png"))
        if animate:
            from hybridopt.output.plots import animate_solution

            path = animate_solution(self, out / "animation.gif")
            if path is not None:
                written.append(path)
        written.append(files.write_json(out / "summary.json", self.summary))
        if report:
            from hybridopt.output.report import write_report

            written.append(write_report(out, self))
        guard.record(written)
        return written
