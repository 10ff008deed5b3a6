"""`hybridopt models`: the built-in models listed, and one described."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from hybridopt.cli import main
from hybridopt.spec import catalogue

pytestmark = pytest.mark.unit

PROBLEMS = Path(__file__).parent.parent / "problems"


def test_one_line_per_built_in_model_with_its_docstring_summary(capsys):
    modules = sorted(p.stem for p in PROBLEMS.glob("*.py") if not p.stem.startswith("_"))
    assert catalogue.names() == modules
    assert main(["models"]) == 0
    lines = capsys.readouterr().out.splitlines()
    listed = [ln for ln in lines if ln and ln.split()[0] in modules]
    assert [ln.split()[0] for ln in listed] == modules
    for name, line in zip(modules, listed):
        doc = importlib.import_module(f"hybridopt.problems.{name}").__doc__
        assert doc and doc.strip(), f"problems/{name}.py has no docstring"
        assert doc.strip().splitlines()[0].replace("``", "").rstrip(".") in line
    brick = next(ln for ln in listed if ln.split()[0] == "brick")
    assert brick.split()[1:3] == ["contact", "model"]
    mech = next(ln for ln in listed if ln.split()[0] == "hopper_mech")
    assert mech.split()[1:3] == ["mechanical", "model"]


def test_hopper_description(capsys):
    assert main(["models", "hopper"]) == 0
    text = capsys.readouterr().out
    for expected in ["F    [-100, 200]", "tau  [-50, 50]", "xb   unbounded",   # inputs/states, bounds
                     "m1    5", "lmax  1.5", "mu    1",                          # params with defaults
                     "stance  contact set: foot (φ = 0); domain (φ ≥ 0): none",
                     "flight  contact set: none; domain (φ ≥ 0): foot",
                     "flight -> stance: on guard foot (φ = 0); jump: vxf⁺ = 0, vzf⁺ = 0",
                     "stance -> flight: no guard (the optimizer picks the time); jump: identity",
                     "foot: φ = zf", "normal force >= 0 in stance",
                     "body body at (xb, zb), radius 0.1", "link body — foot", "ground at z = 0"]:
        assert expected in text, expected


def test_contact_model_description_names_coordinates_and_contacts():
    text = catalogue.describe("brick")
    assert "kind: contact model" in text
    assert "coordinates:\n  x  unbounded\n  y  unbounded" in text
    assert "velocities:\n  vx  unbounded\n  vy  unbounded" in text
    assert "ground: distance y, tangent x, friction mu" in text
    assert "mu  0.5" in text
    assert "{ground} -> contact" in text


def test_ball_jump_and_quadrotor_groups_and_missing_drawing():
    assert "flight -> flight: on guard ground (φ = 0); jump: vz⁺ = (-(e*vz))" in catalogue.describe("ball")
    quad = catalogue.describe("quadrotor")
    assert "u1  [0, 3]" in quad and "plot groups: position [m]: x, y, z;" in quad
    assert "drawing: (none" in quad


@pytest.mark.parametrize("argv, needle", [
    (["models", "hoper"],
     "NAME: unknown built-in model 'hoper'; built-in models are: ball, biped5_mech, brick"),
    (["models", "hopper", "extra"], "unrecognized arguments: extra"),
])
def test_bad_model_name_exits_2_naming_the_argument(argv, needle, capsys):
    assert main(argv) == 2
    assert needle in capsys.readouterr().err
