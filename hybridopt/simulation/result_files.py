"""A results directory checked against itself: solution.csv against collocation.csv and summary.json.

``verify`` replays collocation.csv; these checks make sure the other files say the same thing,
so a result edited after the solve (or half-written by an interrupted run) never verifies.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import InputError
from hybridopt.output.files import TableCSV, read_csv

#: the files are written with full precision (repr); anything beyond rounding is a disagreement
RTOL, ATOL = 1e-9, 1e-12


def read_table(path: Path, needed: list[str]) -> TableCSV:
    """Read a results CSV with at least the ``needed`` columns and one row (else an InputError)."""
    table = read_csv(path)
    missing = [c for c in needed if c not in table.header]
    if missing:
        raise InputError(f"{path}: no column for {', '.join(missing)} (the header is "
                         f"{', '.join(table.header) or 'empty'})")
    if len(table) == 0:
        raise InputError(f"{path}: a header and no rows (expected one row per knot)")
    return table


def _differs(a: np.ndarray, b: np.ndarray) -> int | None:
    """Return the first index where ``a`` and ``b`` differ beyond rounding, or None."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    bad = ~(np.isclose(a, b, rtol=RTOL, atol=ATOL) | (np.isnan(a) & np.isnan(b)))
    hits = np.flatnonzero(bad)
    return int(hits[0]) if hits.size else None


def consistency_problems(directory: Path, names: list[str], summary: dict[str, Any]) -> list[str]:
    """Return every way solution.csv disagrees with collocation.csv and summary.json (none: [])."""
    sol_path, col_path = directory / "solution.csv", directory / "collocation.csv"
    if not sol_path.is_file():
        return [f"{sol_path}: missing (every solve writes it)"] if col_path.is_file() else []
    columns = ["t", *names]
    sol = read_table(sol_path, columns)
    problems = []
    if col_path.is_file():
        col = read_table(col_path, ["point", *columns])
        knots = np.array([p == "knot" for p in col.columns["point"]])
        if int(knots.sum()) != len(sol):
            problems.append(f"{sol_path} has {len(sol)} rows but {col_path} has {int(knots.sum())} knots")
        else:
            for c in (["phase"] if "phase" in sol.header and "phase" in col.header else []) + columns:
                k = _differs(sol.columns[c], col.columns[c][knots])
                if k is not None:
                    problems.append(f"{sol_path} and {col_path} disagree on {c} at row {k + 1} "
                                    f"(t = {sol.columns['t'][k]:.9g}): {float(sol.columns[c][k])!r} against "
                                    f"{float(col.columns[c][knots][k])!r}")
    t = sol.columns["t"]
    total = summary.get("total_duration")
    if isinstance(total, (int, float)) and not isinstance(total, bool) and \
            _differs(np.array([t[-1] - t[0]]), np.array([float(total)])) is not None:
        problems.append(f"{sol_path} spans {t[-1] - t[0]:.9g} s but summary.json's total_duration "
                        f"is {float(total):.9g} s")
    phases = summary.get("phases")
    if isinstance(phases, list) and "phase" in sol.header:
        found = sorted(set(np.asarray(sol.columns["phase"], float).astype(int).tolist()))
        if len(found) != len(phases):
            problems.append(f"{sol_path} has {len(found)} phase(s) but summary.json lists {len(phases)}")
    return problems
