"""YAML to plain Python data, with the line of every field and no object construction.

The document is composed into nodes by PyYAML's safe composer, then turned into dicts, lists
and scalars here. Only the standard scalar tags (str, int, float, bool, null) and plain
mappings/sequences are accepted, so a ``!!python/...`` tag is an error, never a call.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import yaml

from hybridopt.errors import InputError

FieldPath = tuple[str | int, ...]

_ALLOWED_SCALAR_TAGS = {
    "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
}
# libyaml's composer when PyYAML was built with it: same nodes and marks, several times faster
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_EXPONENT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")
_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"

#: largest problem file read at all; a problem file is a page or two of text
MAX_BYTES = 2_000_000
MAX_NODES = 200_000


class YAMLProblem(InputError):
    """The text is not YAML we accept; ``line`` is 1-based when known."""

    def __init__(self, message: str, line: int | None = None, path: FieldPath = ()):
        super().__init__(message)
        self.line = line
        self.path = path


@dataclass
class Document:
    """Plain data and the source line of each field path (``origins``: fields set elsewhere)."""

    data: Any
    lines: dict[FieldPath, int] = field(default_factory=dict)
    #: field path -> where its value came from instead of the file (e.g. ``--set params.k=16000``)
    origins: dict[FieldPath, str] = field(default_factory=dict)

    def origin(self, path: FieldPath) -> str | None:
        """Return where ``path`` (or a field enclosing it) was set, if not in the file."""
        p = tuple(path)
        while p:
            if p in self.origins:
                return self.origins[p]
            p = p[:-1]
        return None

    def line(self, path: FieldPath) -> int | None:
        """Return the line of ``path``, or of its nearest enclosing field."""
        p = tuple(path)
        while p:
            if p in self.lines:
                return self.lines[p]
            p = p[:-1]
        return self.lines.get((), None)


def format_path(path: FieldPath) -> str:
    """Return ``sequence[2].knots`` for ``("sequence", 2, "knots")``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _scalar(node: yaml.ScalarNode, constructor: yaml.constructor.SafeConstructor, path: FieldPath):
    if node.tag not in _ALLOWED_SCALAR_TAGS:
        raise YAMLProblem(
            f"YAML tag {node.tag!r} is not allowed (only plain values, lists and mappings)",
            node.start_mark.line + 1, path)
    try:
        value = constructor.construct_object(node)
    except ValueError:  # an integer of more digits than Python converts
        raise YAMLProblem(f"expected a number, found one of {len(node.value)} characters "
                          "(too long to read)", node.start_mark.line + 1, path) from None
    # YAML 1.1 reads 1e-8 (no dot) as text; a person writing a tolerance means a number
    if node.tag == "tag:yaml.org,2002:str" and not node.style and _EXPONENT.match(value):
        return float(value)
    return value


def _convert(node: yaml.Node, path: FieldPath, lines: dict, constructor, depth: int = 0):
    if depth > 50:
        raise YAMLProblem("nesting deeper than 50 levels", node.start_mark.line + 1, path)
    lines[path] = node.start_mark.line + 1
    if len(lines) > MAX_NODES:  # aliases can expand a small file into a huge tree
        raise YAMLProblem(f"more than {MAX_NODES} values in the file", node.start_mark.line + 1, path)
    if isinstance(node, yaml.ScalarNode):
        return _scalar(node, constructor, path)
    if isinstance(node, yaml.SequenceNode):
        if node.tag != _SEQ_TAG:
            raise YAMLProblem(f"YAML tag {node.tag!r} is not allowed", node.start_mark.line + 1, path)
        return [_convert(n, path + (i,), lines, constructor, depth + 1) for i, n in enumerate(node.value)]
    if isinstance(node, yaml.MappingNode):
        if node.tag != _MAP_TAG:
            raise YAMLProblem(f"YAML tag {node.tag!r} is not allowed", node.start_mark.line + 1, path)
        out: dict = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise YAMLProblem("mapping keys must be plain names", knode.start_mark.line + 1, path)
            key = _scalar(knode, constructor, path)
            if not isinstance(key, str):
                key = str(key) if key is not None else "null"
            if key in out:
                raise YAMLProblem(f"key {key!r} appears twice", knode.start_mark.line + 1, path + (key,))
            out[key] = _convert(vnode, path + (key,), lines, constructor, depth + 1)
        return out
    raise YAMLProblem("unsupported YAML node", node.start_mark.line + 1, path)


def load_text(text: str) -> Document:
    """Return the plain data of one YAML document with its field lines."""
    if len(text) > MAX_BYTES:
        raise YAMLProblem(f"file larger than {MAX_BYTES} bytes")
    try:
        loader = _Loader(text)
        try:
            root = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        what = exc.problem or exc.context or "syntax error"
        raise YAMLProblem(f"YAML syntax error: {what}", line) from None
    except yaml.reader.ReaderError as exc:  # a control character: say where, by line
        line = text[: exc.position].count("\n") + 1
        raise YAMLProblem(f"control character U+{exc.character:04X} is not allowed in a problem file",
                          line) from None
    except yaml.YAMLError as exc:
        raise YAMLProblem(f"YAML error: {exc}") from None
    if root is None:
        return Document(None, {})
    lines: dict[FieldPath, int] = {}
    constructor = yaml.constructor.SafeConstructor()
    return Document(_convert(root, (), lines, constructor), lines)
