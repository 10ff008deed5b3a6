"""``--set PATH=VALUE``: field overrides applied to the parsed problem document before it is checked.

A path names a field as error messages do: ``params.k``, ``sequence[0].knots``,
``transcription.scheme``. The value is read as YAML (``16000``, ``radau``, ``[0.2, 0.5]``), with
the same restrictions as a file. Missing mappings on the way are created; list items must exist.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hybridopt.spec.diagnostics import Report, describe
from hybridopt.spec.problem_file import load_problem
from hybridopt.spec.yaml_lines import Document, YAMLProblem, format_path, load_text

FieldPath = tuple[str | int, ...]

_NAME = r"[A-Za-z_][A-Za-z0-9_\-]*"
_PATH = re.compile(rf"{_NAME}(\[\d+\])*(\.{_NAME}(\[\d+\])*)*")
_PART = re.compile(rf"({_NAME})|\[(\d+)\]")


class OverrideError(ValueError):
    """A ``--set`` or ``--vary`` argument that cannot be read (exit code 2)."""


@dataclass(frozen=True)
class Override:
    """One field set from the command line; ``origin`` is the argument, for messages."""

    path: FieldPath
    value: Any
    origin: str

    @property
    def field(self) -> str:
        return format_path(self.path)


def parse_path(text: str, origin: str) -> FieldPath:
    """Return ``("sequence", 0, "knots")`` for ``sequence[0].knots``; raise :class:`OverrideError`."""
    text = text.strip()
    if not _PATH.fullmatch(text):
        raise OverrideError(f"{origin}: expected a field path such as params.k or sequence[0].knots "
                            f"before '=', found {text!r}")
    return tuple(name if name else int(index) for name, index in _PART.findall(text))


def parse_value(text: str, origin: str) -> Any:
    """Return the YAML value of ``text`` (a number, word, list or mapping)."""
    try:
        return load_text(text).data
    except YAMLProblem as exc:
        raise OverrideError(f"{origin}: the value {text!r} is not YAML we accept: {exc}") from None


def parse_set(text: str) -> Override:
    """Return the override of one ``--set PATH=VALUE`` argument."""
    origin = f"--set {text}"
    path, sep, value = text.partition("=")
    if not sep:
        raise OverrideError(f"{origin}: expected PATH=VALUE (e.g. params.k=16000), found no '='")
    return Override(parse_path(path, origin), parse_value(value, origin), origin)


def apply_overrides(overrides: Sequence[Override], doc: Document, report: Report) -> None:
    """Set every override's field in ``doc`` (recording its origin), or record why it cannot."""
    for ov in overrides:
        node = doc.data
        for depth, key in enumerate(ov.path):
            last = depth == len(ov.path) - 1
            here = format_path(ov.path[:depth]) if depth else "the top level"
            if isinstance(key, int):
                if not isinstance(node, list):
                    report.messages.append(f"{report.file}: {ov.origin}: {here} is not a list "
                                           f"(found {describe(node)}), so [{key}] names nothing")
                    break
                if key >= len(node):
                    report.messages.append(f"{report.file}: {ov.origin}: {here} has {len(node)} "
                                           f"item(s), so [{key}] names nothing")
                    break
            elif not isinstance(node, dict):
                report.messages.append(f"{report.file}: {ov.origin}: {here} is not a mapping "
                                       f"(found {describe(node)}), so .{key} names nothing")
                break
            if last:
                node[key] = ov.value
                for p in [p for p in doc.origins if p[:len(ov.path)] == ov.path]:
                    del doc.origins[p]
                doc.origins[ov.path] = ov.origin
            else:
                if isinstance(node, dict) and node.get(key) is None:
                    node[key] = {} if isinstance(ov.path[depth + 1], str) else []
                node = node[key]


def load_with_overrides(path: str | Path, overrides: Sequence[Override] = (),
                        out_override: str | None = None):
    """Return the problem in ``path`` with ``overrides`` applied before it is checked."""
    if not overrides:
        return load_problem(path, out_override=out_override)
    return load_problem(path, out_override=out_override,
                        edit=lambda doc, report: apply_overrides(overrides, doc, report))
