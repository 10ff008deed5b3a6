"""Contact schedules: read one from a contact-implicit solve, write it as a hybrid ``sequence:``.

The schedule a contact-implicit solution finds (``contact_schedule`` in its summary.json) seeds a
hybrid problem file with the same mode sequence: ``hybridopt schedule FILE``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from hybridopt.errors import InputError, SolverFailure
from hybridopt.output.files import read_summary
from hybridopt.spec.problem_file import load_problem


def sequence_yaml(intervals: list[dict[str, Any]], slack: float = 0.5, min_knots: int = 3,
                  knots_per_second: float | None = None) -> str:
    """Return a hybrid ``sequence:`` YAML snippet from a contact schedule.

    Each interval becomes a phase with its mode and a free duration in [(1−slack) d, (1+slack) d];
    intervals shorter than zero length are dropped. Knots are the interval's knot count (at least
    ``min_knots``), or ``knots_per_second`` × d when given.
    """
    if not (isinstance(slack, (int, float)) and 0 <= slack < 1):
        raise InputError(f"--slack must be a number in [0, 1), found {slack}")
    lines = ["sequence:"]
    for iv in intervals:
        d = iv["t1"] - iv["t0"]
        if d <= 0:
            continue
        n = iv["knots"][1] - iv["knots"][0] + 1
        if knots_per_second:
            n = math.ceil(knots_per_second * d)
        lo, hi = (1 - slack) * d, (1 + slack) * d
        lines.append(f"  - {{mode: {json.dumps(iv['mode'])}, knots: {max(min_knots, n)}, "
                     f"duration: [{lo:.4g}, {hi:.4g}]}}   # found {d:.4g} s")
    return "\n".join(lines) + "\n"




def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _checked(path: Path, schedule: Any) -> list[dict[str, Any]]:
    """Return ``schedule`` if every interval is {mode, t0, t1, knots: [first, last]}, else refuse it."""
    if not isinstance(schedule, list):
        raise InputError(f"{path}: contact_schedule: expected a list of intervals, found "
                         f"{'a mapping' if isinstance(schedule, dict) else 'a single value'}")
    for i, iv in enumerate(schedule):
        ok = (isinstance(iv, dict) and isinstance(iv.get("mode"), str) and _number(iv.get("t0"))
              and _number(iv.get("t1")) and isinstance(iv.get("knots"), list) and len(iv["knots"]) == 2
              and all(isinstance(k, int) and not isinstance(k, bool) for k in iv["knots"]))
        if not ok:
            raise InputError(f"{path}: contact_schedule[{i}]: expected {{mode: NAME, t0: NUMBER, t1: "
                             "NUMBER, knots: [FIRST, LAST]}")
    return schedule


def schedule_from(path: str | Path) -> list[dict[str, Any]]:
    """Return the contact schedule of a ``summary.json``, or of a contact-implicit file solved now."""
    path = Path(path)
    if path.suffix == ".json":
        data = read_summary(path, missing_ok=False)
        if "contact_schedule" not in data:
            raise InputError(f"{path}: no 'contact_schedule' (not a contact-implicit summary)")
        return _checked(path, data["contact_schedule"])
    problem = load_problem(path)
    if problem.method != "contact-implicit":
        raise InputError(f"{path}: method is {problem.method!r}; a schedule comes from "
                         "method 'contact-implicit'")
    solution = problem.solve(verbose=False)
    if not solution.success:
        raise SolverFailure(f"{path}: the solve did not converge ({solution.summary['status']})")
    return solution.summary["contact_schedule"]
