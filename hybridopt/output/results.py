"""Read a results directory back into a :class:`Solution`: for ``hybridopt plot`` and ``report``.

The rows come from ``solution.csv`` (and every collocation point from ``collocation.csv`` when it
is there), the record from ``summary.json``; the model — for its drawing, plot groups and
transitions — from the problem file ``summary.json`` names, when it still loads and still has
the CSV's columns. Without it the states are the ones the verification block names, or every
column that is not a contact force.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import ResultError
from hybridopt.output.files import read_csv
from hybridopt.output.report import write_report
from hybridopt.solve.solution import PhaseSolution, Solution

_META = ("phase", "mode", "t", "point")




def _read_summary(directory: Path) -> dict[str, Any]:
    path = directory / "summary.json"
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except ValueError as exc:
        raise ResultError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ResultError(f"{path}: expected a JSON object, found {type(data).__name__}")
    return data


def _load_problem(summary: dict[str, Any], header: list[str]):
    """Return the problem that summary.json names, or None if it is gone or no longer fits."""
    from hybridopt.spec.problem_file import ConfigError, load_problem

    source = summary.get("source")
    if not source or not Path(source).is_file():
        return None
    try:
        problem = load_problem(source)
    except (ConfigError, OSError, ValueError):
        return None
    m = problem.model
    if any(n not in header for n in [*m.state_names, *m.input_names]):
        return None
    return problem


def _names(header: list[str], summary: dict[str, Any], problem) -> tuple[list[str], list[str], list[str]]:
    data = [h for h in header if h not in _META]
    forces = [h for h in data if "." in h]
    if problem is not None:
        m = problem.model
        return list(m.state_names), list(m.input_names), forces
    deviation = (summary.get("verification") or {}).get("state_deviation")
    if isinstance(deviation, dict) and deviation and all(k in data for k in deviation):
        states = [h for h in data if h in deviation]
        return states, [h for h in data if h not in deviation and h not in forces], forces
    return [h for h in data if h not in forces], [], forces


def load_result(directory: str | Path) -> Solution:
    """Return the solution stored in ``directory`` (raises :class:`ResultError` if unreadable)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ResultError(f"{directory}: not a directory (expected the output directory of a solve)")
    csv_path = directory / "solution.csv"
    if not csv_path.is_file():
        raise ResultError(f"{directory}: no solution.csv (expected the output directory of a solve)")
    summary = _read_summary(directory)
    try:
        table = read_csv(csv_path)
    except ValueError as exc:
        raise ResultError(str(exc)) from None
    for col in ("phase", "mode", "t"):
        if col not in table.header:
            raise ResultError(f"{csv_path}: column {col!r} is missing "
                              f"(the header is {', '.join(table.header)})")
    if len(table) == 0:
        raise ResultError(f"{csv_path}: no rows")
    problem = _load_problem(summary, table.header)
    states, inputs, forces = _names(table.header, summary, problem)
    points = _read_points(directory / "collocation.csv", states, inputs)
    contact_implicit = summary.get("method") == "contact-implicit"
    phase_col = table.columns["phase"].astype(int)
    phases = []
    for p in sorted(set(phase_col.tolist())):
        rows = np.flatnonzero(phase_col == p)
        t = table.columns["t"][rows]
        labels = [table.columns["mode"][i] for i in rows]
        ph = PhaseSolution(
            index=p, mode=labels[0] if not contact_implicit else "contact-implicit", t=t,
            states={n: table.columns[n][rows] for n in states},
            inputs={n: table.columns[n][rows] for n in inputs},
            duration=float(t[-1] - t[0]),
            modes=labels if contact_implicit or len(set(labels)) > 1 else None,
            extra={n: table.columns[n][rows] for n in forces})
        if p in points:
            ph.points_t, ph.points_X, ph.points_U = points[p]
        phases.append(ph)
    name = summary.get("problem") or directory.name
    return Solution(str(name), states, inputs, phases, summary,
                    scheme=str(summary.get("scheme", "")), problem=problem)


def _read_points(path: Path, states: list[str], inputs: list[str]) -> dict[int, tuple]:
    """Return phase -> (t, X, U) at every collocation point, or {} without a usable file."""
    if not path.is_file():
        return {}
    try:
        table = read_csv(path)
    except ValueError:
        return {}
    if any(n not in table.header for n in ["phase", "t", *states, *inputs]):
        return {}
    phase_col = table.columns["phase"].astype(int)
    out = {}
    for p in sorted(set(phase_col.tolist())):
        rows = np.flatnonzero(phase_col == p)
        X = np.array([table.columns[n][rows] for n in states]).reshape(len(states), len(rows))
        U = np.array([table.columns[n][rows] for n in inputs]).reshape(len(inputs), len(rows))
        out[p] = (table.columns["t"][rows], X, U)
    return out


def report_directory(directory: str | Path, out: str | Path | None = None) -> Path:
    """Write ``report.html`` for the results in ``directory``, read back from its files.

    A directory with ``sweep.csv`` gets the sweep section too; one with neither file is an error.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise ResultError(f"{directory}: not a directory (expected the output directory of a solve or sweep)")
    has_sweep = (directory / "sweep.csv").is_file()
    solution = load_result(directory) if (directory / "solution.csv").is_file() else None
    if solution is None and not has_sweep:
        raise ResultError(f"{directory}: no solution.csv or sweep.csv (expected the output directory "
                          "of a solve or a sweep)")
    return write_report(directory, solution, out)
