"""A solved trajectory: named per-phase arrays, the solve's record, and its measured residuals."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hybridopt.output import files
from hybridopt.transcription.base import PhaseArrays

if TYPE_CHECKING:
    from hybridopt.output.plot_worker import PlotWorker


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


#: one phase of a solution (the transcriptions' per-phase record)
PhaseSolution = PhaseArrays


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
    #: the local errors behind the discretization-error estimate (the verification reuses them)
    local_errors: Any = None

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
            for k in range(len(ph.points_t)):
                kind = "knot" if k % ph.stride == 0 else "interior"
                row = [ph.index, ph.mode, ph.points_t[k], kind]
                row += list(ph.points_X[:, k]) + (list(ph.points_U[:, k]) if ph.points_U.size else [])
                rows.append(row)
        return header, rows

    def to_csv(self, path: str | Path) -> Path:
        """Write ``solution.csv`` (one row per knot) atomically; return the path."""
        header, rows = self.rows()
        return files.write_csv(path, header, rows)

    def write_tables(self, out_dir: str | Path, *, csv: bool = True, plot: bool = True,
                     animate: bool = False, force: bool = False, report: bool = False) -> list[Path]:
        """Journal every file :meth:`write` writes with these options, and write the tables
        (solution.csv, collocation.csv) now: they hold the trajectory alone, so they can be
        written while its measurements are still being made; return the files written."""
        out = Path(out_dir)
        guard = files.OutputDir(out, force=force)
        # the journal first (output/files.py): what this run writes, before it writes it
        guard.begin(output_files(csv=csv, plot=plot, animate=animate, report=report))
        written: list[Path] = []
        try:
            if csv:
                written.append(self.to_csv(out / "solution.csv"))
                header, rows = self.point_rows()
                if rows:
                    written.append(files.write_csv(out / "collocation.csv", header, rows))
        except BaseException:
            guard.release()  # the journal says "writing": a re-run may replace what got written
            raise
        return written

    def write(self, out_dir: str | Path, *, csv: bool = True, plot: bool = True,
              animate: bool = False, force: bool = False, report: bool = False,
              figure: PlotWorker | None = None, tables: list[Path] | None = None) -> list[Path]:
        """Write the outputs into ``out_dir``; return the files written. ``figure``: a worker
        drawing solution.png already (it is drawn here when the worker returns nothing);
        ``tables``: what :meth:`write_tables` wrote already, with the same options."""
        out = Path(out_dir)
        guard = files.OutputDir(out, force=force)
        if tables is None:
            tables = self.write_tables(out, csv=csv, plot=plot, animate=animate, force=force,
                                       report=report)
        written = list(tables)
        try:
            if plot:
                png = figure.result() if figure is not None else None
                if png is not None:
                    written.append(files.write_bytes(out / "solution.png", png))
                else:
                    # matplotlib loads only when a figure is drawn here (most of the import time)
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
        except BaseException:
            guard.release()  # the journal says "writing": a re-run may replace what got written
            raise
        guard.commit(written)
        return written
