"""Fuzzing the public path: mutated shipped configs through ``hybridopt check`` (and a few solves).

Every case must end in exit 0, 1 or 2 with messages hybridopt meant to give — never an
"internal failure", a traceback, a Python type name or a CasADi source path. Derandomized, so a
CI run is reproducible; bounded to well under a minute.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hybridopt.cli import main  # noqa: E402

pytestmark = pytest.mark.solve

CONFIGS = {p.stem: yaml.safe_load(p.read_text())
           for p in sorted((Path(__file__).parent.parent / "configs").glob("*.yaml"))}

#: values a mutation puts in place of a field: wrong types, edge numbers, hostile text
ODD_VALUES = [None, True, False, 0, -1, 1, 2.5, -1e-300, 1e308, -1e308, math.nan, math.inf, -math.inf,
              10**400, -(10**30), "", "x", "flight", "stance", "../../x", "/etc/passwd", "1e999",
              "sin(", "x^^2", "__import__('os')", "a" * 300, "1/0", "10^400", [], [1], [None, None],
              [1, 2, 3], ["x", "y"], [[1]], {}, {"a": 1}, {"mode": "flight"}, {"x": None}]


def _paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    """Every field path in a document (the root excluded)."""
    out = []
    if isinstance(data, dict):
        for k, v in data.items():
            out.append(prefix + (k,))
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out.append(prefix + (i,))
            out += _paths(v, prefix + (i,))
    return out


def _mutate(data: Any, path: tuple, how: str, value: Any) -> Any:
    value = copy.deepcopy(value)  # never share (and so never mutate) the pool's lists and maps
    parent = data
    for p in path[:-1]:
        parent = parent[p]
    key = path[-1]
    if how == "delete" and isinstance(parent, dict):
        del parent[key]
    elif how == "delete" and isinstance(parent, list) and len(parent) > 1:
        parent.pop(key)
    elif how == "wrap":
        parent[key] = [parent[key]]
    elif how == "add" and isinstance(parent, dict):
        parent["unexpected_key"] = value
    else:
        parent[key] = value
    return data


@st.composite
def mutated(draw) -> tuple[str, dict]:
    name = draw(st.sampled_from(sorted(CONFIGS)))
    data = copy.deepcopy(CONFIGS[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        how = draw(st.sampled_from(["replace", "replace", "replace", "delete", "wrap", "add"]))
        data = _mutate(data, path, how, draw(st.sampled_from(ODD_VALUES)))
    return name, data


BAD_MARKS = ("internal failure", "Traceback", "NoneType", ".cpp:", "set_int_max_str_digits",
             "<unicode string>", "unhashable")


def _run(capsys, argv: list[str]) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(argv)
    return rc, capsys.readouterr().err


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=mutated())
def test_check_of_a_mutated_config_ends_in_a_planned_exit(case, tmp_path, capsys):
    name, data = case
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    rc, err = _run(capsys, ["check", str(path)])
    assert rc in (0, 1, 2)
    assert not any(m in err for m in BAD_MARKS), err


@settings(max_examples=8, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=mutated())
def test_solve_of_a_mutated_config_ends_in_a_planned_exit(case, tmp_path, capsys):
    name, data = case
    if isinstance(data, dict):
        data["solver"] = {"max_iter": 3, "print_level": 0}
        data["output"] = {"plot": False}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    rc, err = _run(capsys, ["solve", str(path), "--out", str(tmp_path / "out"), "--quiet", "--force"])
    assert rc in (0, 1, 2)
    assert not any(m in err for m in BAD_MARKS), err
