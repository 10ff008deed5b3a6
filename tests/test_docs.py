"""docs/problem-file.md: every YAML example passes the loader, and every key the loader accepts is documented.

A ```yaml block is a complete problem file, or a fragment after a marker
``<!-- check: base=NAME [needs=PATH] [track] -->`` whose top-level keys replace those of the
base: a complete block of the page whose ``name`` is NAME, else ``configs/NAME.yaml``.
``needs=PATH`` creates a placeholder file there first (a guess CSV); ``track`` asks for a
``tracking`` section. A ```python block whose first line is ``# FILE.py`` is written next to
the examples (``model: FILE.py``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from hybridopt.spec import accuracy, inline, mechanics, periodic, tracking
from hybridopt.spec.problem_file import SECTION_CHECKS, TOP_KEYS, load_problem

pytestmark = pytest.mark.unit

ROOT = Path(__file__).parent.parent
DOC = ROOT / "docs" / "problem-file.md"
BLOCK = re.compile(r"(?:<!-- check: (?P<marker>[^>]*?) -->\n)?```(?P<lang>yaml|python)\n(?P<body>.*?)```",
                   re.S)


def _blocks() -> list[tuple[int, str, dict, str]]:
    """Return (line, language, marker options, text) of every yaml and python block of the page."""
    text = DOC.read_text(encoding="utf-8")
    out = []
    for m in BLOCK.finditer(text):
        options: dict = {}
        for word in (m["marker"] or "").split():
            key, _, value = word.partition("=")
            options[key] = value or True
        out.append((text.count("\n", 0, m.start("body")), m["lang"], options, m["body"]))
    return out


def _complete(body: str) -> dict | None:
    data = yaml.safe_load(body)
    return data if isinstance(data, dict) and "model" in data else None


def _base(name: str) -> dict:
    for _line, lang, options, body in _blocks():
        data = _complete(body) if lang == "yaml" and not options else None
        if data is not None and data.get("name") == name:
            return data
    path = ROOT / "configs" / f"{name}.yaml"
    assert path.is_file(), f"check marker names base {name!r}: no example of that name, no {path}"
    return yaml.safe_load(path.read_text())


YAML_BLOCKS = [(line, options, body) for line, lang, options, body in _blocks() if lang == "yaml"]


@pytest.fixture
def examples(tmp_path, monkeypatch):
    """A directory holding the page's Python model files, made the current directory."""
    for _line, lang, _options, body in _blocks():
        first = body.splitlines()[0] if body else ""
        if lang == "python" and re.fullmatch(r"# [\w.-]+\.py", first):
            (tmp_path / first[2:]).write_text(body)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("line,options,body", YAML_BLOCKS, ids=[f"line{b[0] + 1}" for b in YAML_BLOCKS])
def test_yaml_example_is_valid(examples, line, options, body):
    if "base" in options:
        data = _base(options["base"])
        data.update(yaml.safe_load(body))
    else:
        data = _complete(body)
        assert data is not None, (f"{DOC.name} line {line + 1}: a yaml fragment without a "
                                  "<!-- check: base=NAME --> marker")
    if "needs" in options:
        need = examples / options["needs"]
        need.parent.mkdir(parents=True, exist_ok=True)
        need.write_text("phase,t\n0,0\n")
    path = examples / f"example_{line + 1}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    problem = load_problem(path)  # raises the file's errors, as `hybridopt check` prints them
    if "track" in options:
        assert "tracking" in problem.sections


def _section(title: str) -> str:
    text = DOC.read_text(encoding="utf-8")
    start = text.index(f"\n{title}\n")
    level = title.split()[0]
    rest = text[start + len(title) + 2:]
    ends = [m.start() for m in re.finditer(rf"^#{{1,{len(level)}}} ", rest, re.M)]
    return rest[:ends[0]] if ends else rest


KEY_SETS = [
    ("## Top-level keys", TOP_KEYS | set(SECTION_CHECKS)),
    ("### Inline hybrid model", inline.HYBRID_KEYS | {"dynamics", "contact", "domain", "bodies", "points",
                                                      "links", "ground"}),
    ("### Inline contact model", inline.CONTACT_KEYS | {"distance", "tangent", "friction"}),
    ("### Inline mechanical model", mechanics.MECH_KEYS | mechanics.MODEL_KEYS | mechanics.CONTACT_KEYS
     | mechanics.TRANSITION_KEYS | {"domain"}),
    ("## `transcription`", {"scheme", "knots", "degree", "refine"} | accuracy.REFINE_KEYS),
    ("## `periodic`", periodic.LONG_KEYS),
    ("## `guess`", {"linear", "csv", "simulate", "initial", "inputs"}),
    ("## `output`", {"dir", "csv", "plot", "animate", "report"}),
    ("### `horizon`", {"knots", "duration", "coarse"}),
    ("## `tracking`", tracking.KEYS),
    ("## `verify`", accuracy.VERIFY_KEYS),
]


@pytest.mark.parametrize("title,keys", KEY_SETS, ids=[t for t, _ in KEY_SETS])
def test_every_accepted_key_is_documented(title, keys):
    text = _section(title)
    # the key inside a code span: `key`, `key: ...`, `{key: ...}`, `a.key`, `key.b`
    missing = sorted(k for k in keys
                     if not re.search(rf"`[^`\n]*(?<![\w-]){re.escape(k)}(?![\w-])[^`\n]*`", text))
    assert not missing, f"{DOC.name}, section {title!r}: accepted keys not documented: {missing}"
