"""The safe expression language of problem files: an ``ast`` walk into CasADi SX.

Accepted: numbers, names from a given table, ``+ - * / ** ^`` (``^`` is power), unary ``-``/``+``,
parentheses, calls of the whitelisted functions below and the constant ``pi``. A constraint is
``A <= B``, ``A >= B``, ``A == B`` or ``lo <= A <= hi`` with constant ``lo``/``hi``.
Nothing is ever passed to ``eval``/``exec``; any other syntax is an :class:`ExpressionError`.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca

from hybridopt.errors import InputError

#: name -> (number of arguments, CasADi function)
FUNCTIONS: dict[str, tuple[int, object]] = {
    "sin": (1, ca.sin),
    "cos": (1, ca.cos),
    "tan": (1, ca.tan),
    "asin": (1, ca.asin),
    "acos": (1, ca.acos),
    "atan": (1, ca.atan),
    "atan2": (2, ca.atan2),
    "sinh": (1, ca.sinh),
    "cosh": (1, ca.cosh),
    "tanh": (1, ca.tanh),
    "exp": (1, ca.exp),
    "log": (1, ca.log),
    "sqrt": (1, ca.sqrt),
    "abs": (1, ca.fabs),
    "sign": (1, ca.sign),
    "min": (2, ca.fmin),
    "max": (2, ca.fmax),
}
CONSTANTS = {"pi": math.pi}

#: longest expression string accepted; keeps the parser's work bounded
MAX_LENGTH = 10_000


class ExpressionError(InputError):
    """An expression string that is not in the language, or names something unknown."""


@dataclass
class Constraint:
    """``lo <= expr <= hi`` (``lo == hi`` for an equality)."""

    expr: ca.SX
    lo: float
    hi: float
    text: str = ""


def _known_list(names: Mapping[str, object]) -> str:
    known = sorted(names) + sorted(CONSTANTS)
    return ", ".join(known) if known else "(none)"


_SYMBOLS = {"Mod": "%", "FloorDiv": "//", "BitAnd": "&", "BitOr": "|", "BitXor": "xor", "LShift": "<<",
            "RShift": ">>", "MatMult": "@", "Invert": "~", "Not": "not", "NotEq": "!=", "Is": "is",
            "IsNot": "is not", "In": "in", "NotIn": "not in", "And": "and", "Or": "or"}


def _symbol(op: ast.AST) -> str:
    """Return how the file wrote an operator (``%``, ``!=``), not the parser's name for it."""
    return repr(_SYMBOLS.get(type(op).__name__, "?"))


def _found(value: object) -> str:
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return "nothing (null)" if value is None else "a value that is not text"


class _Walker:
    def __init__(self, names: Mapping[str, object], text: str):
        self.names = names
        self.text = text

    def fail(self, node: ast.AST, what: str) -> ExpressionError:
        col = getattr(node, "col_offset", None)
        where = f" at column {col + 1}" if col is not None else ""
        return ExpressionError(f"{what}{where} in {self.text!r}")

    def visit(self, node: ast.AST):
        if isinstance(node, ast.Expression):
            return self.visit(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise self.fail(node, f"only numbers are allowed as constants, found {node.value!r}")
            if abs(node.value) > 1.7976931348623157e308:  # an integer literal beyond float range
                raise self.fail(node, "a number beyond the float range (about 1.8e308)")
            return ca.SX(float(node.value))
        if isinstance(node, ast.Name):
            if node.id in self.names:
                value = self.names[node.id]
                return value if isinstance(value, ca.SX) else ca.SX(float(value))
            if node.id in CONSTANTS:
                return ca.SX(CONSTANTS[node.id])
            if node.id in FUNCTIONS:
                raise self.fail(node, f"function {node.id!r} used without arguments")
            raise self.fail(
                node, f"unknown name {node.id!r}; known names are: {_known_list(self.names)}"
            )
        if isinstance(node, ast.BinOp):
            a, b = self.visit(node.left), self.visit(node.right)
            op = node.op
            if isinstance(op, ast.Add):
                return a + b
            if isinstance(op, ast.Sub):
                return a - b
            if isinstance(op, ast.Mult):
                return a * b
            if isinstance(op, ast.Div):
                return a / b
            if isinstance(op, ast.Pow):
                return a**b
            raise self.fail(node, f"operator {_symbol(op)} is not allowed")
        if isinstance(node, ast.UnaryOp):
            a = self.visit(node.operand)
            if isinstance(node.op, ast.USub):
                return -a
            if isinstance(node.op, ast.UAdd):
                return a
            raise self.fail(node, f"operator {_symbol(node.op)} is not allowed")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise self.fail(node, "only calls of the built-in functions are allowed")
            name = node.func.id
            if name not in FUNCTIONS:
                raise self.fail(
                    node,
                    f"unknown function {name!r}; allowed functions are: {', '.join(FUNCTIONS)}",
                )
            if node.keywords:
                raise self.fail(node, f"{name}() takes no keyword arguments")
            arity, fn = FUNCTIONS[name]
            if len(node.args) != arity:
                raise self.fail(node, f"{name}() takes {arity} argument(s), found {len(node.args)}")
            return fn(*[self.visit(a) for a in node.args])
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and f"{node.value.id}.{node.attr}" in self.names:
                value = self.names[f"{node.value.id}.{node.attr}"]  # e.g. offset.x
                return value if isinstance(value, ca.SX) else ca.SX(float(value))
            if isinstance(node.value, ast.Name) and node.value.id not in self.names:  # offset.x, foot.normal
                raise self.fail(node, f"unknown name '{node.value.id}.{node.attr}'; known names are: "
                                f"{_known_list(self.names)}")
            raise self.fail(node, "attribute access is not allowed")
        if isinstance(node, ast.Subscript):
            raise self.fail(node, "indexing is not allowed")
        if isinstance(node, ast.Compare):
            raise self.fail(node, "a comparison is only allowed as a whole constraint")
        seg = ast.get_source_segment(self.text.strip().replace("^", "**"), node) or ""
        raise self.fail(node, f"{seg!r} is not allowed (only numbers, names, + - * / ^ and functions)"
                        if seg else "this syntax is not allowed")


def _parse_tree(text: str) -> ast.Expression:
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    # ``^`` means power with power's precedence; Python would parse it as a low-precedence XOR.
    # The language has no strings, so a textual swap cannot change any other token.
    try:
        return ast.parse(text.strip().replace("^", "**"), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not a valid expression: {text!r} ({exc.msg})") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"expression nested too deeply ({len(text)} characters)") from None


def _walk(text: str, tree: ast.AST, names: Mapping[str, object]):
    try:
        return _Walker(names, text).visit(tree)
    except RecursionError:
        raise ExpressionError(f"expression nested too deeply ({len(text)} characters)") from None


def referenced_names(text: str | int | float) -> set[str]:
    """Return the names an expression string refers to (not functions, not ``pi``); an
    expression that does not parse refers to none (its error comes when it is parsed)."""
    if not isinstance(text, str):
        return set()
    try:
        tree = _parse_tree(text)
    except ExpressionError:
        return set()
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and id(n) not in calls
            and n.id not in CONSTANTS}


def parse_expression(text: str | int | float, names: Mapping[str, object]) -> ca.SX:
    """Return the SX scalar of an expression string over ``names`` (name -> SX or number)."""
    if isinstance(text, bool):
        raise ExpressionError(f"expected an expression, found boolean {text}")
    if isinstance(text, (int, float)):
        return ca.SX(float(text))
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, found {_found(text)}")
    expr = _walk(text, _parse_tree(text), names)
    if expr.is_constant() and not math.isfinite(float(ca.evalf(expr))):
        raise ExpressionError(f"{text!r} evaluates to {float(ca.evalf(expr))}, not a finite number")
    return expr


def _constant_value(expr: ca.SX) -> float | None:
    if expr.is_constant():
        return float(ca.evalf(expr))
    return None


def parse_constraint(text: str, names: Mapping[str, object]) -> Constraint:
    """Return ``lo <= expr <= hi`` for ``A <= B``, ``A >= B``, ``A == B`` or ``lo <= A <= hi``."""
    if not isinstance(text, str):
        raise ExpressionError(f"expected a constraint string, found {_found(text)}")
    tree = _parse_tree(text)
    node = tree.body
    if not isinstance(node, ast.Compare):
        raise ExpressionError(f"a constraint needs <=, >= or ==, found none in {text!r}")
    ops = node.ops
    for op in ops:
        if isinstance(op, (ast.Lt, ast.Gt)):
            raise ExpressionError(f"strict < and > are not constraints; use <= or >= in {text!r}")
        if not isinstance(op, (ast.LtE, ast.GtE, ast.Eq)):
            raise ExpressionError(f"comparison {_symbol(op)} not allowed in {text!r}")
    sides = [_walk(text, node.left, names)] + [_walk(text, c, names) for c in node.comparators]
    if len(ops) == 1:
        a, b = sides
        op = ops[0]
        if isinstance(op, ast.Eq):
            if _constant_value(b) is not None:
                v = _constant_value(b)
                return Constraint(a, v, v, text)
            return Constraint(a - b, 0.0, 0.0, text)
        lhs, rhs = (a, b) if isinstance(op, ast.LtE) else (b, a)  # lhs <= rhs
        lo_const, hi_const = _constant_value(lhs), _constant_value(rhs)
        if hi_const is not None:
            return Constraint(lhs, -math.inf, hi_const, text)
        if lo_const is not None:
            return Constraint(rhs, lo_const, math.inf, text)
        return Constraint(lhs - rhs, -math.inf, 0.0, text)
    if len(ops) == 2 and all(type(o) is type(ops[0]) for o in ops) and not isinstance(
        ops[0], ast.Eq
    ):
        lo, mid, hi = sides if isinstance(ops[0], ast.LtE) else sides[::-1]
        lo_v, hi_v = _constant_value(lo), _constant_value(hi)
        if lo_v is None or hi_v is None:
            raise ExpressionError(f"in 'lo <= A <= hi' both bounds must be constants: {text!r}")
        if lo_v > hi_v:
            raise ExpressionError(f"lower bound {lo_v} exceeds upper bound {hi_v} in {text!r}")
        return Constraint(mid, lo_v, hi_v, text)
    raise ExpressionError(f"expected 'A <= B', 'A >= B', 'A == B' or 'lo <= A <= hi': {text!r}")
