"""``--vary`` axes, the grid and the continuation order."""

from __future__ import annotations

import pytest

from hybridopt.study.grid import check_axes, grid, parse_vary, probe_points, snake
from hybridopt.study.overrides import OverrideError, parse_set

pytestmark = pytest.mark.solve


def test_ranges_lists_and_tied_paths():
    assert parse_vary("final.x=0.5:2:4").values == (0.5, 1.0, 1.5, 2.0)
    assert parse_vary("sequence[0].knots=10:40:4").values == (10, 20, 30, 40)  # whole numbers stay whole
    assert parse_vary("k=10:40:3").values == (10, 25, 40)
    assert parse_vary("transcription.scheme=radau,trapezoidal").values == ("radau", "trapezoidal")
    tied = parse_vary("final.xb,final.xf=1:2:3")
    assert tied.paths == (("final", "xb"), ("final", "xf")) and tied.values == (1, 1.5, 2)
    assert parse_vary("x=3:3:1").values == (3,)


@pytest.mark.parametrize("arg, words", [
    ("final.x=a:2:3", "numbers, found LO 'a'"),
    ("final.x=0:b:3", "found HI 'b'"),
    ("final.x=0:1:0", "N >= 1"),
    ("final.x=0:1:-2", "N >= 1"),
    ("final.x=0:1:2.5", "whole number"),
    ("final.x=0:1", "three parts"),
    ("final.x=0:1:1", "one point cannot span"),
    ("final.x=", "no values"),
    ("final..x=1", "field path"),
    ("final.x=1,1", "appears twice"),
    ("final.x=0:inf:3", "finite"),
])
def test_bad_axes_name_the_argument(arg, words):
    with pytest.raises(OverrideError) as err:
        parse_vary(arg)
    assert f"--vary {arg}" in str(err.value) and words in str(err.value)


def test_a_field_set_twice_is_refused():
    with pytest.raises(OverrideError, match="also set by --set final.x=1"):
        check_axes([parse_vary("final.x=1,2")], [parse_set("final.x=1")])
    with pytest.raises(OverrideError, match="also set by --vary final.x=1,2"):
        check_axes([parse_vary("final.x=1,2"), parse_vary("final.v,final.x=3,4")], [])


def test_grid_order_and_snake_neighbours():
    axes = [parse_vary("a=0:1:3"), parse_vary("b=1,2,3"), parse_vary("c=0:1:2")]
    points = grid(axes)
    assert len(points) == 18 and points[1].coords == (0, 0, 1) and points[2].coords == (0, 1, 0)
    chain = snake(points, axes)
    assert sorted(p.index for p in chain) == list(range(18))
    for p, q in zip(chain, chain[1:]):
        assert sum(abs(x - y) for x, y in zip(p.coords, q.coords)) == 1
    probes = probe_points(points, axes)
    for k, axis in enumerate(axes):
        assert {p.values[k] for p in probes} == set(axis.values)
    assert len(probes) == 1 + 2 + 2 + 1
    ov = points[5].overrides(axes)
    assert [o.path for o in ov] == [("a",), ("b",), ("c",)]
    assert ov[1].origin == "--vary b=1,2,3 (value 3)"
