"""YAML loading: plain data with lines, no object construction."""

from __future__ import annotations

import pytest

from hybridopt.spec.yaml_lines import YAMLProblem, format_path, load_text

pytestmark = pytest.mark.unit


def test_lines_of_nested_fields():
    doc = load_text("a: 1\nb:\n  - {c: 2}\n  - d: 3\n")
    assert doc.data == {"a": 1, "b": [{"c": 2}, {"d": 3}]}
    assert doc.line(("b", 1, "d")) == 4
    assert doc.line(("b", 0, "missing")) == 3


def test_exponent_without_dot_is_a_number():
    assert load_text("tol: 1e-8\nname: '1e-8'\n").data == {"tol": 1e-8, "name": "1e-8"}


@pytest.mark.parametrize("text", [
    "a: !!python/object/apply:os.system ['echo hi']\n",
    "a: !!python/name:os.system\n",
    "!!set {a, b}\n",
    "a: !custom 3\n",
])
def test_tags_refused(text):
    with pytest.raises(YAMLProblem, match="tag"):
        load_text(text)


def test_alias_bomb_refused():
    text = "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
    for i in range(1, 8):
        text += f"{chr(97 + i)}: &{chr(97 + i)} [" + ", ".join([f"*{chr(96 + i)}"] * 10) + "]\n"
    with pytest.raises(YAMLProblem, match="more than"):
        load_text(text)


def test_duplicate_keys_refused():
    with pytest.raises(YAMLProblem, match="twice"):
        load_text("a: 1\na: 2\n")


def test_format_path():
    assert format_path(("sequence", 2, "knots")) == "sequence[2].knots"
