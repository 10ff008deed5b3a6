"""The expression language: what it accepts, what it computes, what it refuses."""

from __future__ import annotations

import math

import casadi as ca
import pytest

from hybridopt.spec.expressions import ExpressionError, parse_constraint, parse_expression

pytestmark = pytest.mark.unit

x, y = ca.SX.sym("x"), ca.SX.sym("y")
NAMES = {"x": x, "y": y, "k": 2.0}


def value(text, xv=0.3, yv=-1.2):
    e = parse_expression(text, NAMES)
    return float(ca.Function("f", [x, y], [e])(xv, yv))


@pytest.mark.parametrize("text,expected", [
    ("x + y * k", 0.3 - 2.4),
    ("k^2*x", 4 * 0.3),              # ^ is power and binds tighter than *
    ("-x**2", -0.09),
    ("atan2(y, x)", math.atan2(-1.2, 0.3)),
    ("min(x, y) + max(x, y)", 0.3 - 1.2),
    ("abs(y) + sign(y)", 0.2),
    ("sqrt(exp(2*x)) - exp(x)", 0.0),
    ("pi/2", math.pi / 2),
    ("sin(x)^2 + cos(x)^2", 1.0),
    ("1e-3 * x", 3e-4),
])
def test_expressions_compute(text, expected):
    assert abs(value(text) - expected) < 1e-12


@pytest.mark.parametrize("text,needle", [
    ("__import__('os')", "unknown function"),
    ("().__class__", "attribute"),
    ("x.real", "attribute"),
    ("x[0]", "indexing"),
    ("open('f')", "unknown function"),
    ("z + 1", "known names are: k, x, y"),
    ("'text'", "only numbers"),
    ("lambda: 1", "not allowed"),
    ("x if y else 1", "not allowed"),
    ("sin(x, y)", "takes 1 argument"),
    ("x +", "not a valid expression"),
    ("x < 1", "comparison"),
])
def test_refused(text, needle):
    with pytest.raises(ExpressionError, match=needle):
        parse_expression(text, NAMES)


@pytest.mark.parametrize("text,lo,hi", [
    ("x <= 1", -math.inf, 1.0),
    ("x >= k", 2.0, math.inf),
    ("x == 0.5", 0.5, 0.5),
    ("-1 <= x + y <= 1", -1.0, 1.0),
    ("1 >= x >= -1", -1.0, 1.0),
])
def test_constraints(text, lo, hi):
    c = parse_constraint(text, NAMES)
    assert (c.lo, c.hi) == (lo, hi)


def test_two_sided_needs_constant_bounds_and_order():
    with pytest.raises(ExpressionError, match="constants"):
        parse_constraint("x <= y <= 1", NAMES)
    with pytest.raises(ExpressionError, match="exceeds"):
        parse_constraint("2 <= x <= 1", NAMES)
    with pytest.raises(ExpressionError, match="strict"):
        parse_constraint("x < 1", NAMES)


@pytest.mark.parametrize("text", ["+".join(["x"] * 3000), "(" * 500 + "x" + ")" * 500])
def test_absurdly_nested_expressions_are_refused_not_crashed(text):
    with pytest.raises(ExpressionError, match="nested too deeply|not a valid expression"):
        parse_expression(text, NAMES)
