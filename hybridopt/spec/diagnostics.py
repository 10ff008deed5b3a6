"""Collecting problem-file errors: file, field path, line, what was expected, what was found."""

from __future__ import annotations

from typing import Any

from hybridopt.errors import FileError
from hybridopt.spec.yaml_lines import Document, FieldPath, format_path

#: the problem-file error (one or more self-contained sentences); the name the loader raises
ConfigError = FileError


def describe(value: Any) -> str:
    """Return a short description of a found value for an error message."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"number {value!r}"
    if isinstance(value, str):
        text = value if len(value) <= 60 else value[:57] + "..."
        return f"text {text!r}"
    if isinstance(value, list):
        if len(value) <= 6 and all(v is None or isinstance(v, (int, float, str)) for v in value):
            text = "[" + ", ".join("null" if v is None else repr(v) for v in value) + "]"
            if len(text) <= 60:
                return f"the list {text}"
        return f"a list of {len(value)} item(s)"
    if isinstance(value, dict):
        keys = ", ".join(list(value)[:6])
        return f"a mapping with keys {keys}" if value else "an empty mapping"
    return type(value).__name__


class Report:
    """Errors found in one problem file, reported together."""

    def __init__(self, file: str, doc: Document | None = None):
        self.file = file
        self.doc = doc
        self.messages: list[str] = []

    def where(self, path: FieldPath) -> str:
        origin = self.doc.origin(path) if self.doc is not None else None
        if origin:
            return f"{self.file}: {format_path(path)} (from {origin})"
        line = self.doc.line(path) if self.doc is not None else None
        at = f" (line {line})" if line else ""
        return f"{self.file}: {format_path(path)}{at}"

    def error(self, path: FieldPath, message: str) -> None:
        """Record ``message`` about the field at ``path``."""
        self.messages.append(f"{self.where(path)}: {message}")

    def expected(self, path: FieldPath, what: str, found: Any) -> None:
        """Record that the field at ``path`` should be ``what`` but is ``found``."""
        self.error(path, f"expected {what}, found {describe(found)}")

    def unknown_keys(self, path: FieldPath, value: dict, allowed: set[str] | list[str]) -> None:
        """Record every key of ``value`` that is not in ``allowed``."""
        for key in value:
            if key not in allowed:
                self.error(path + (key,),
                           f"unknown key {key!r}; allowed keys here are: {', '.join(sorted(allowed))}")

    @property
    def ok(self) -> bool:
        return not self.messages

    def raise_if_any(self) -> None:
        if self.messages:
            raise ConfigError(list(self.messages))


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_number(report: Report, path: FieldPath, value: Any, *, positive: bool = False,
                 nonnegative: bool = False) -> float | None:
    """Return ``value`` as a float, or record why it is not an acceptable number."""
    if not is_number(value) or value != value:
        report.expected(path, "a number", value)
        return None
    if positive and not value > 0:
        report.expected(path, "a positive number", value)
        return None
    if nonnegative and value < 0:
        report.expected(path, "a number >= 0", value)
        return None
    return float(value)


def check_int(report: Report, path: FieldPath, value: Any, lo: int, hi: int) -> int | None:
    """Return ``value`` as an int in ``[lo, hi]``, or record why not."""
    if isinstance(value, bool) or not isinstance(value, int):
        report.expected(path, f"a whole number from {lo} to {hi}", value)
        return None
    if not lo <= value <= hi:
        report.expected(path, f"a whole number from {lo} to {hi}", value)
        return None
    return value


def check_bounds(report: Report, path: FieldPath, value: Any) -> tuple[float, float] | None:
    """Return ``(lo, hi)`` from ``[lo, hi]`` (``null`` = unbounded side), or record why not."""
    inf = float("inf")
    if value is None:
        return (-inf, inf)
    if not isinstance(value, list) or len(value) != 2:
        report.expected(path, "[lo, hi] (null for an unbounded side)", value)
        return None
    out = []
    for i, (v, default) in enumerate(zip(value, (-inf, inf))):
        if v is None:
            out.append(default)
        elif is_number(v):
            out.append(float(v))
        else:
            report.expected(path + (i,), "a number or null", v)
            return None
    if out[0] > out[1]:
        report.error(path, f"expected lo <= hi, found reversed bounds [{out[0]}, {out[1]}]")
        return None
    return (out[0], out[1])


def check_mapping(report: Report, path: FieldPath, value: Any,
                  allowed: set[str] | None = None) -> dict | None:
    """Return ``value`` if it is a mapping (with only ``allowed`` keys), or record why not."""
    if not isinstance(value, dict):
        report.expected(path, "a mapping", value)
        return None
    if allowed is not None:
        report.unknown_keys(path, value, allowed)
    return value


def check_names(report: Report, path: FieldPath, value: Any) -> list[str] | None:
    """Return a list of distinct identifier names, or record why not."""
    if not isinstance(value, list):
        report.expected(path, "a list of names", value)
        return None
    out = []
    for i, v in enumerate(value):
        if not isinstance(v, str) or not v.isidentifier():
            report.expected(path + (i,), "a name (letters, digits, underscore)", v)
        elif v in out:
            report.error(path + (i,), f"name {v!r} appears twice")
        else:
            out.append(v)
    return out
