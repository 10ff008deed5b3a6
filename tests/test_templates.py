"""`hybridopt new`: every template is a commented problem file that `solve` solves, with known answers."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from hybridopt.cli import main
from hybridopt.output import templates
from hybridopt.output.files import read_csv

pytestmark = pytest.mark.solve

NAMES = ["bouncing", "contact-implicit", "legged", "point-mass", "quadrotor"]


def _solve(template: str, tmp_path, monkeypatch, capsys) -> tuple[dict, dict]:
    """Write the template as mine.yaml in a fresh directory, solve it; return summary and columns."""
    monkeypatch.chdir(tmp_path)
    assert main(["new", template, "mine.yaml"]) == 0
    assert "next: hybridopt solve mine.yaml" in capsys.readouterr().out
    assert main(["solve", "mine.yaml", "--quiet"]) == 0, capsys.readouterr().err
    out = tmp_path / "results" / "mine"                  # named after the file: no `name:` in templates
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] and summary["verification"]["ok"], summary["verification"]["message"]
    return summary, read_csv(out / "solution.csv").columns


def test_the_templates_are_listed_and_commented(capsys):
    assert templates.names() == NAMES
    assert main(["new", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == NAMES
    for name in NAMES:
        text = templates.text(name)
        data = yaml.safe_load(text)
        assert "name" not in data                            # the output directory follows the file
        assert sum(ln.lstrip().startswith("#") or " # " in ln for ln in text.splitlines()) >= 8, name
        assert templates.summary(name) in "\n".join(lines)


def test_point_mass_known_optimum(tmp_path, monkeypatch, capsys):
    summary, cols = _solve("point-mass", tmp_path, monkeypatch, capsys)
    assert summary["objective"] == pytest.approx(12.0, rel=1e-6)      # u = 6 - 12 t, J = 12
    np.testing.assert_allclose(cols["u"], 6 - 12 * cols["t"], atol=1e-5)
    assert len(cols["t"]) == 21                                        # knots: 20 intervals


def test_bouncing_known_optimum(tmp_path, monkeypatch, capsys):
    summary, cols = _solve("bouncing", tmp_path, monkeypatch, capsys)
    # closed form over the launch speed vz0: flight times from z = 1 and the restituted speeds
    g, e = 9.81, 0.8
    vz0 = np.linspace(-5, 10, 1_500_001)
    s1 = np.sqrt(vz0**2 + 2 * g)
    T = (vz0 + s1) / g + 2 * e * s1 / g + 2 * e**2 * s1 / g
    J = 0.5 * ((4 / T) ** 2 + e**4 * s1**2)
    k = int(J.argmin())
    assert summary["objective"] == pytest.approx(J[k], rel=1e-7)
    assert summary["total_duration"] == pytest.approx(T[k], rel=1e-5)
    assert cols["vz"][0] == pytest.approx(vz0[k], abs=1e-4)


def test_legged_hop(tmp_path, monkeypatch, capsys):
    summary, cols = _solve("legged", tmp_path, monkeypatch, capsys)
    assert [p["mode"] for p in summary["phases"]] == ["stance", "flight", "stance"]
    assert summary["verification"]["found_sequence"] == ["stance", "flight", "stance"]
    assert cols["xb"][-1] == pytest.approx(0.5, abs=1e-8) and cols["xf"][-1] == pytest.approx(0.5, abs=1e-8)
    stance = np.array([m == "stance" for m in cols["mode"]])
    assert np.abs(cols["zf"][stance]).max() < 1e-8 and cols["zf"][~stance].max() > 0.05  # it does hop
    # a mechanical model: the derived contact force is in the CSV, pushing, inside the cone (mu = 1)
    assert cols["foot.normal"][stance].min() >= -1e-8
    assert np.all(np.abs(cols["foot.tangent"][stance]) <= cols["foot.normal"][stance] + 1e-8)
    assert (tmp_path / "results" / "mine" / "animation.gif").is_file()              # output.animate


def test_contact_implicit_push_with_friction(tmp_path, monkeypatch, capsys):
    summary, cols = _solve("contact-implicit", tmp_path, monkeypatch, capsys)
    # continuous optimum: rest, then slide over τ with fx = a + μmg: J(τ) = 12 d²/τ³ + (μmg)² τ
    d, f = 0.5, 0.5 * 1.0 * 9.81
    tau = (36 * d**2 / f**2) ** 0.25                 # dJ/dτ = 0
    J = 12 * d**2 / tau**3 + f**2 * tau
    assert tau < 1.0 and summary["objective"] == pytest.approx(J, rel=0.01)   # 25.09; never sliding: 27.06
    np.testing.assert_allclose(cols["ground.normal"], 9.81, atol=1e-4)         # stays on the ground
    assert cols["x"][-1] == pytest.approx(0.5, abs=1e-6)


def test_quadrotor_effort_above_the_hover_bound(tmp_path, monkeypatch, capsys):
    summary, cols = _solve("quadrotor", tmp_path, monkeypatch, capsys)
    assert (cols["x"][-1], cols["z"][-1]) == (pytest.approx(1.0, abs=1e-8), pytest.approx(1.5, abs=1e-8))
    norm = cols["qw"] ** 2 + cols["qx"] ** 2 + cols["qy"] ** 2 + cols["qz"] ** 2
    np.testing.assert_allclose(norm, 1.0, atol=1e-8)
    # rest to rest, so ∫ kT Σu cos(tilt) dt = m g T: ∫ Σu dt ≥ m g T / kT, and by Cauchy–Schwarz
    # J = ∫ Σu² dt ≥ (m g T / kT)² / (4 T) — the cost of hovering for T; a short flight costs a little more
    m, g, T, kT = 0.5, 9.81, 2.0, 1.0
    bound = (m * g * T / kT) ** 2 / (4 * T)
    assert bound <= summary["objective"] <= 1.03 * bound
    assert np.abs(cols["qy"]).max() > 1e-2                                    # it pitches to fly forward


def test_new_never_overwrites(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.yaml").write_text("my own file\n")
    assert main(["new", "legged", "mine.yaml"]) == 2
    err = capsys.readouterr().err
    assert "FILE: mine.yaml exists already" in err and "never overwrites" in err
    assert (tmp_path / "mine.yaml").read_text() == "my own file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.yaml"]       # no temporary left


@pytest.mark.parametrize("argv, needle", [
    (["new"], "TEMPLATE is missing; templates are: bouncing, contact-implicit"),
    (["new", "legged"], "FILE is missing"),
    (["new", "leged", "a.yaml"], "TEMPLATE: unknown template 'leged'; templates are: bouncing"),
    (["new", "legged", "a.txt"], "FILE: expected a .yaml or .yml file name, found 'a.txt'"),
    (["new", "legged", "no/such/dir/a.yaml"], "FILE: the directory no/such/dir does not exist"),
    (["new", "--list", "legged"], "--list takes no TEMPLATE or FILE"),
    (["new", "--lst"], "unrecognized arguments: --lst"),
])
def test_bad_new_arguments_exit_2(argv, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert needle in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
