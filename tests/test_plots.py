"""`solution.png` in panels with mode bands and switch markers, and `hybridopt plot DIR`."""

from __future__ import annotations

import shutil

import pytest

import hybridopt
from hybridopt.cli import main
from hybridopt.output import figure, templates
from hybridopt.output.results import load_result

pytestmark = pytest.mark.solve


@pytest.fixture(scope="module")
def hop(tmp_path_factory):
    """A solved one-hop hopper (the legged template): stance, flight, stance."""
    root = tmp_path_factory.mktemp("hop")
    problem_file = templates.write("legged", root / "hop.yaml")
    solution = hybridopt.load(problem_file).solve()
    assert solution.success
    solution.write(root / "out", plot=False)
    return root


@pytest.fixture
def figures(monkeypatch):
    """Capture the figures plot_solution saves: [(panel titles, lines per panel, dashed lines)]."""
    seen = []
    save = figure._png

    def capture(fig):
        axes = fig.get_axes()
        seen.append({"titles": [a.get_title(loc="left") or a.get_title() for a in axes],
                     "lines": [[ln.get_label() for ln in a.get_lines() if ln.get_linestyle() == "-"]
                               for a in axes],
                     "switches": [sum(ln.get_linestyle() == "--" for ln in a.get_lines()) for a in axes],
                     "bands": [len(a.patches) for a in axes]})
        return save(fig)

    monkeypatch.setattr(figure, "_png", capture)
    return seen


def test_panels_bands_and_switches(hop, figures, capsys):
    assert main(["plot", str(hop / "out")]) == 0
    assert "wrote" in capsys.readouterr().out
    (fig,) = figures
    # the legged template's mechanical hopper: its derived contact force has a panel of its own
    assert fig["titles"] == ["positions", "velocities", "contact forces", "inputs", "x–z paths"]
    assert fig["lines"][:4] == [["xb", "zb", "xf", "zf"], ["vxb", "vzb", "vxf", "vzf"],
                                ["foot.normal", "foot.tangent"], ["F", "tau"]]
    assert fig["switches"][:4] == [2, 2, 2, 2]     # stance→flight, flight→stance, in every panel
    assert fig["bands"][:4] == [3, 3, 3, 3]        # one shaded band per phase
    assert (hop / "out" / "solution.png").stat().st_size > 20_000


def test_some_states_to_another_file(hop, figures):
    assert main(["plot", str(hop / "out"), "--states", "zb,F", "--out", str(hop / "zb.png")]) == 0
    (fig,) = figures
    assert fig["titles"] == ["positions", "inputs"] and fig["lines"] == [["zb"], ["F"]]
    assert (hop / "zb.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_the_problem_file_the_names_come_from_the_files(hop, tmp_path, figures):
    moved = tmp_path / "out"
    shutil.copytree(hop / "out", moved)
    solution = load_result(moved)
    assert solution.problem is not None
    (hop / "hop.yaml").rename(hop / "gone.yaml")
    try:
        solution = load_result(moved)
        assert solution.problem is None
        assert solution.state_names == ["xb", "zb", "xf", "zf", "vxb", "vzb", "vxf", "vzf"]
        assert solution.input_names == ["F", "tau"]
        assert main(["plot", str(moved)]) == 0
    finally:
        (hop / "gone.yaml").rename(hop / "hop.yaml")
    # no model: no drawing; the force columns are still grouped from their names
    assert figures[0]["titles"] == ["positions", "velocities", "contact forces", "inputs"]


@pytest.mark.parametrize("extra, needle", [
    (["--states", "xb,zz"], "--states: unknown name(s) 'zz'; the result has: xb, zb"),
    (["--states", ","], "--states: unknown name(s) (none given)"),
    (["--out", "x.jpg"], "--out: expected a .png file name, found 'x.jpg'"),
])
def test_bad_plot_arguments_exit_2(hop, extra, needle, capsys):
    assert main(["plot", str(hop / "out"), *extra]) == 2
    assert needle in capsys.readouterr().err


def test_bad_directories_exit_2(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope")]) == 2
    assert "DIR: " in capsys.readouterr().err
    assert main(["plot", str(tmp_path)]) == 2
    assert f"DIR: {tmp_path}: no solution.csv" in capsys.readouterr().err
    (tmp_path / "solution.csv").write_text("a,b\n1,2\n")
    assert main(["plot", str(tmp_path)]) == 2
    assert "column 'phase' is missing" in capsys.readouterr().err
    (tmp_path / "solution.csv").write_text("phase,mode,t,x\n0,m,0.0,1.0\n0,m,1.0,oops\n")
    assert main(["plot", str(tmp_path)]) == 2
    assert "column 'x' holds a value that is not a number" in capsys.readouterr().err
    (tmp_path / "solution.csv").write_text("phase,mode,t,x\n0,m,0.0,1.0\n0,m,1.0,2.0\n")
    (tmp_path / "summary.json").write_text("{not json")
    for command in ("plot", "report"):
        assert main([command, str(tmp_path)]) == 2
        assert "DIR: " in (err := capsys.readouterr().err) and "summary.json: not valid JSON" in err


def test_plot_never_overwrites_a_users_file(hop, tmp_path, capsys):
    mine = tmp_path / "mine.png"
    mine.write_bytes(b"my picture")
    assert main(["plot", str(hop / "out"), "--out", str(mine)]) == 2
    assert "--out: " in capsys.readouterr().err and mine.read_bytes() == b"my picture"
    assert main(["plot", str(hop / "out"), "--out", str(mine), "--force"]) == 0
    assert mine.read_bytes()[:4] == b"\x89PNG"


def test_plot_never_runs_model_code_named_inside_the_results(tmp_path, capsys):
    """A results directory whose summary.json names a problem file with a `.py` model: `plot`
    draws from the CSVs without importing that model (its code would write a marker file)."""
    import json

    marker = tmp_path / "PWNED"
    (tmp_path / "evil.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n"
                                      "from hybridopt.problems.ball import build\n")
    (tmp_path / "p.yaml").write_text("model: evil.py\nsequence: [{mode: flight, knots: 5, "
                                     "duration: 0.3}]\ninitial: {x: 0, z: 1, vz: 0}\n")
    res = tmp_path / "res"
    res.mkdir()
    (res / "solution.csv").write_text("phase,mode,t,z,vz\n0,flight,0.0,1.0,0.0\n0,flight,0.1,0.95,-0.98\n")
    (res / "summary.json").write_text(json.dumps({"problem": "p", "source": str(tmp_path / "p.yaml")}))
    assert main(["plot", str(res), "--out", str(tmp_path / "p.png")]) == 0, capsys.readouterr().err
    assert not marker.exists()
    assert (tmp_path / "p.png").stat().st_size > 0
