"""Numbers in a problem file that may be written as expressions of params and ``pi``."""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

from hybridopt.spec.diagnostics import Report, check_bounds, is_number
from hybridopt.spec.expressions import ExpressionError, parse_expression
from hybridopt.spec.yaml_lines import FieldPath


def constant(report: Report, path: FieldPath, value: Any, consts: dict[str, float]) -> float | None:
    """Return a number, or the value of an expression string of ``consts`` and ``pi``."""
    if is_number(value):
        return float(value)
    if not isinstance(value, str):
        report.expected(path, "a number or an expression of params and pi", value)
        return None
    try:
        expr = parse_expression(value, consts)
    except ExpressionError as exc:
        report.error(path, f"expected an expression of params and pi: {exc}")
        return None
    if not expr.is_constant():
        report.expected(path, "an expression of params and pi only", value)
        return None
    number = float(ca.evalf(expr))
    if not math.isfinite(number):
        report.expected(path, "a finite number", f"{value} = {number}")
        return None
    return number


def bounds(report: Report, path: FieldPath, value: Any,
           consts: dict[str, float]) -> tuple[float, float] | None:
    """Return ``(lo, hi)`` from ``[lo, hi]`` whose entries may be expressions (null: unbounded)."""
    if isinstance(value, list) and len(value) == 2:
        items = []
        for i, v in enumerate(value):
            if isinstance(v, str):
                c = constant(report, path + (i,), v, consts)
                if c is None:
                    return None
                items.append(c)
            else:
                items.append(v)
        value = items
    return check_bounds(report, path, value)


def number_or_bounds(report: Report, path: FieldPath, value: Any,
                     consts: dict[str, float]) -> tuple[float, float] | None:
    """Return ``(v, v)`` for a number or expression, else the bounds of ``[lo, hi]``."""
    if is_number(value) or isinstance(value, str):
        c = constant(report, path, value, consts)
        return None if c is None else (c, c)
    return bounds(report, path, value, consts)
