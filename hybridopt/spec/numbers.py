"""Numbers in a problem file: every one finite and in float range; boundary values inside bounds.

One pass over the whole document before anything is built: a ``.nan``, an ``.inf`` or an integer
beyond the float range is an error naming its field (``null`` is how a file says "unbounded").
"""

from __future__ import annotations

import math
import sys
from typing import Any

from hybridopt.spec.diagnostics import Report
from hybridopt.spec.yaml_lines import FieldPath

FLOAT_MAX = sys.float_info.max


def number_problem(value: Any) -> str | None:
    """Return why ``value`` is not a usable number (None if it is one, or is no number at all)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, float) and not math.isfinite(value):
        if math.isnan(value):
            return "expected a number, found .nan (not a number)"
        return (f"expected a finite number, found {'-' if value < 0 else ''}.inf "
                "(write null for an unbounded side)")
    if isinstance(value, int) and abs(value) > FLOAT_MAX:
        return f"expected a number within ±{FLOAT_MAX:.3g}, found an integer of {len(str(abs(value)))} digits"
    return None


def check_finite(report: Report, data: Any, path: FieldPath = ()) -> None:
    """Record an error for every non-finite or out-of-range number anywhere in ``data``."""
    if isinstance(data, dict):
        for k, v in data.items():
            check_finite(report, v, path + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            check_finite(report, v, path + (i,))
    else:
        why = number_problem(data)
        if why:
            report.error(path, why)


def _fmt(lo: float, hi: float) -> str:
    side = lambda v: "null" if math.isinf(v) else f"{v:g}"  # noqa: E731
    return f"[{side(lo)}, {side(hi)}]"


def check_inside_bounds(report: Report, key: str, values: dict[str, tuple[float, float]],
                        bounds: dict[str, tuple[float, float]]) -> None:
    """Record every ``initial``/``final`` value (or range) that lies outside its state's bounds."""
    for name, (lo, hi) in values.items():
        b_lo, b_hi = bounds.get(name, (-math.inf, math.inf))
        if lo == hi and not b_lo <= lo <= b_hi:
            report.error((key, name), f"expected a value inside the bounds of state {name!r} "
                         f"{_fmt(b_lo, b_hi)}, found {lo:g}")
        elif lo != hi and (lo > b_hi or hi < b_lo):
            report.error((key, name), f"expected a range that meets the bounds of state {name!r} "
                         f"{_fmt(b_lo, b_hi)}, found {_fmt(lo, hi)}")
