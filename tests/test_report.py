"""report.html: the page's content, `output.report`, bad input — and the page in a real browser."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from matplotlib.image import imread

import hybridopt
from hybridopt.cli import main
from hybridopt.output import templates
from hybridopt.output.results import report_directory

pytestmark = pytest.mark.solve


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    """Solved results: a one-hop hopper (hybrid), a brick push (contact-implicit), a sweep over it."""
    root = tmp_path_factory.mktemp("report")
    out = {}
    for template, key in (("legged", "hop"), ("contact-implicit", "brick")):
        path = templates.write(template, root / f"{key}.yaml")
        solution = hybridopt.load(path).solve()
        assert solution.success
        solution.write(root / key, plot=False)
        out[key] = root / key
    # a sweep directory: sweep.csv over the brick's friction, each point its own results directory
    sweep = root / "sweep"
    sweep.mkdir()
    rows = ["params.mu,status,success,objective,iterations,seconds,max_defect,verification,dir"]
    for i, mu in enumerate([0.1, 0.3, 0.5]):
        data = yaml.safe_load((root / "brick.yaml").read_text())
        data["params"] = {"mu": mu}
        (sweep / f"p{i}.yaml").write_text(yaml.safe_dump(data))
        solution = hybridopt.load(sweep / f"p{i}.yaml").solve()
        solution.write(sweep / f"point{i}", plot=False, report=(i == 0))
        s = solution.summary
        rows.append(f"{mu},{s['status']},{s['success']},{s['objective']!r},{s['iterations']},"
                    f"{s['solve_seconds']},{s['residuals']['max_defect']!r},ok,point{i}")
    (sweep / "sweep.csv").write_text("\n".join(rows) + "\n")
    out["sweep"] = sweep
    return out


def _html(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def test_summary_verification_and_phase_tables(dirs, capsys):
    assert main(["report", str(dirs["hop"])]) == 0
    assert "open it in a web browser" in capsys.readouterr().out
    page = _html(dirs["hop"] / "report.html")
    summary = json.loads((dirs["hop"] / "summary.json").read_text())
    assert f'<td class="num">{summary["objective"]:.6g}</td>' in page
    assert f'<th>iterations</th><td class="num">{summary["iterations"]}</td>' in page
    assert "<th>max defect</th>" in page and "<th>max jump violation</th>" in page
    assert '<span class="ok">passed</span>: local error' in page and 'global replay within tolerance' in page
    for p in summary["phases"]:                                  # the phase table, one row per phase
        assert f'<td class="num">{p["phase"]}</td><td>{p["mode"]}</td>' in page
    for fig in ("fig-series", "fig-xz"):
        assert f'id="{fig}"' in page
    assert 'id="fig-forces"' in page and "foot.normal" in page  # the mechanical hopper's derived force
    assert '"sliders"' in page and '"updatemenus"' in page and "Plotly.addFrames" in page
    # self-contained: plotly.js inline, nothing fetched
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=", page)
    assert "Plotly.newPlot" in page and len(page) > 3_000_000


def test_contact_forces_and_schedule(dirs):
    page = _html(report_directory(dirs["brick"]))
    assert 'id="fig-forces"' in page and "ground.normal" in page and "ground.tangent" in page
    assert "<th>max complementarity</th>" in page
    assert '<td>contact</td><td class="num">0</td><td class="num">1</td>' in page   # contact_schedule row
    assert "Further records" in page and "relaxation" in page                       # complementarity block


def test_periodic_offsets_are_shown(dirs, tmp_path):
    d = tmp_path / "periodic"
    shutil.copytree(dirs["hop"], d)
    summary = json.loads((d / "summary.json").read_text())
    summary["periodic_offsets"] = {"xb": 0.75}
    (d / "summary.json").write_text(json.dumps(summary))
    page = _html(report_directory(d))
    assert "Periodic offsets" in page and "<th>xb</th><td>0.75</td>" in page


def test_sweep_page(dirs):
    page = _html(report_directory(dirs["sweep"]))
    assert 'id="fig-sweep"' in page and "Sweep (3 points, sweep.csv)" in page
    assert '<a href="point0/report.html">open</a>' in page       # the point that has a report
    assert page.count(">open</a>") == 1
    assert 'id="fig-series"' not in page                           # no solution.csv in a sweep directory


def test_output_report_true_writes_it_with_the_solve(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["new", "point-mass", "block.yaml"]) == 0
    with open("block.yaml", "a") as fh:
        fh.write("output: {report: true, plot: false}\n")
    assert main(["solve", "block.yaml", "--quiet"]) == 0
    out = tmp_path / "results" / "block"
    assert "report.html" in json.loads((out / ".hybridopt.json").read_text())["files"]
    assert 'id="fig-series"' in _html(out / "report.html") and 'id="fig-xz"' not in _html(out / "report.html")
    with open("block.yaml", "a") as fh:
        fh.write("# again\n")
    (tmp_path / "bad.yaml").write_text(open("block.yaml").read().replace("report: true", "report: 1"))
    assert main(["check", "bad.yaml"]) == 2
    assert "output.report" in capsys.readouterr().err


@pytest.mark.parametrize("args, needle", [
    (["nope"], "DIR: nope: not a directory"),
    (["."], "DIR: .: no solution.csv or sweep.csv"),
    ([".", "--out", "r.htm"], "--out: expected a .html file name, found 'r.htm'"),
])
def test_bad_report_arguments_exit_2(args, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["report", *args]) == 2
    assert needle in capsys.readouterr().err


def test_report_never_overwrites_a_users_file(dirs, tmp_path, capsys):
    mine = tmp_path / "report.html"
    mine.write_text("my page")
    assert main(["report", str(dirs["hop"]), "--out", str(mine)]) == 2
    assert "--out: " in capsys.readouterr().err and mine.read_text() == "my page"
    d = tmp_path / "copy"
    shutil.copytree(dirs["hop"], d)
    manifest = json.loads((d / ".hybridopt.json").read_text())
    manifest["files"] = [f for f in manifest["files"] if f != "report.html"]
    (d / ".hybridopt.json").write_text(json.dumps(manifest))
    (d / "report.html").write_text("my page")                   # not in the directory's manifest
    assert main(["report", str(d)]) == 2
    assert "would overwrite report.html" in capsys.readouterr().err
    assert (d / "report.html").read_text() == "my page"


# -- in a real browser ------------------------------------------------------------------------
def _chromium(page: Path, workdir: Path) -> tuple[str, list[str], np.ndarray]:
    """Open ``page`` in headless Chromium; return the DOM after its scripts ran, the console
    messages, and a screenshot (RGB floats). The network is pointed at a closed local port."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("the browser test needs Chromium: apt-get install chromium (.ci/run installs it)")
    shot = workdir / f"{page.parent.name}-{page.stem}.png"
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
           f"--user-data-dir={workdir / 'profile'}", "--proxy-server=127.0.0.1:9",
           "--enable-logging=stderr", "--v=0", "--window-size=1280,2400",
           "--virtual-time-budget=20000", "--dump-dom", f"--screenshot={shot}", page.as_uri()]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr[-2000:]
    console = [ln for ln in run.stderr.splitlines() if ":CONSOLE" in ln]
    return run.stdout, console, imread(shot)[..., :3]


def _figure(dom: str, fig_id: str) -> str:
    """Return the rendered DOM of one figure: from its div to the next figure's."""
    start = dom.index(f'id="{fig_id}"')
    nxt = dom.find('id="fig-', start + 1)
    return dom[start:nxt if nxt > 0 else len(dom)]


def _lines(fragment: str) -> int:
    """Count plotted line paths with data (Plotly draws each as <path class="js-line" d="M...">)."""
    return len(re.findall(r'<path class="js-line" d="M[0-9.\-]+,[0-9.\-]+[LHV]', fragment))


def _blank_and_broken(workdir: Path) -> Path:
    page = workdir / "control" / "broken.html"
    page.parent.mkdir()
    page.write_text("<html><body><script>console.error('x'); undefinedCall();</script></body></html>")
    return page


# once the page has drawn, step the x–z view to its last frame as the slider and play button do
_PROBE = """<script>
function probe() {
  var gd = document.getElementById('fig-xz');
  var frames = gd._transitionData && gd._transitionData._frames;
  if (!frames || !frames.length) { setTimeout(probe, 50); return; }  // newPlot adds them when done
  var names = frames.map(function (f) { return f.name; });
  var n = gd.data.length;  // the last two traces move: bodies, then the clock
  var before = gd.data[n - 2].x.slice();
  Plotly.animate(gd, [names[names.length - 1]], {frame: {duration: 0, redraw: false},
                                                 transition: {duration: 0}, mode: 'immediate'});
  (function moved() {  // poll rather than wait on the promise: headless virtual time skips ahead
    if (gd.data[n - 2].x[0] === before[0]) { setTimeout(moved, 20); return; }
    document.body.setAttribute('data-probe', JSON.stringify(
      {frames: names.length, before: before, after: gd.data[n - 2].x, clock: gd.data[n - 1].text[0]}));
  })();
}
window.addEventListener('load', probe);
</script></body>"""


def test_report_renders_in_chromium(dirs, tmp_path):
    # the checks can fail: a blank page that logs an error is caught by both
    _, console, shot = _chromium(_blank_and_broken(tmp_path), tmp_path)
    assert len(console) == 2 and "undefinedCall is not defined" in console[1]
    assert shot.std() < 0.01

    page = report_directory(dirs["hop"])
    probed = page.with_name("probed.html")
    probed.write_text(_html(page).replace("</body>", _PROBE), encoding="utf-8")
    dom, console, shot = _chromium(probed, tmp_path)
    assert console == []                                           # no errors, warnings or logs
    series = _figure(dom, "fig-series")
    assert 'class="plotly-graph-div js-plotly-plot"' in series
    # 10 traces (8 states, 2 inputs), each drawn as one path per phase (3 phases)
    assert _lines(series) == 30
    assert series.count('class="shape-group"') == 3 * 3 + 3 * 2   # per panel: 3 mode bands, 2 switches
    xz = _figure(dom, "fig-xz")
    assert _lines(xz) >= 3                                         # ground, body and foot paths, the leg
    assert 'class="slider-container"' in xz and xz.count('class="updatemenu-button"') == 2  # play, pause
    found = re.search(r'<body[^>]* data-probe="([^"]*)"', dom)
    assert found, "the x–z view did not move to its last frame"
    probe = json.loads(html.unescape(found.group(1)))
    total = json.loads((dirs["hop"] / "summary.json").read_text())["total_duration"]
    assert probe["frames"] == int(total * 25) + 2                  # 25 frames a second, and the end
    assert probe["before"] == [0, 0] and probe["after"] == pytest.approx([0.5, 0.5], abs=1e-9)  # xb, xf
    assert probe["clock"] == f"t = {total:.2f} s  mode: stance"
    # the screenshot is not blank: varied pixels, and Plotly's first trace colour (31, 119, 180)
    assert shot.std() > 0.1 and (shot.mean(axis=2) < 0.9).mean() > 0.05
    blue = np.abs(shot - np.array([31, 119, 180]) / 255).max(axis=2) < 0.05
    assert blue.sum() > 500


def test_contact_and_sweep_report_renders_in_chromium(dirs, tmp_path):
    d = tmp_path / "both"
    shutil.copytree(dirs["sweep"], d)                              # a sweep directory that also holds
    for name in ("solution.csv", "collocation.csv", "summary.json"):  # one solution: every figure kind
        shutil.copy(dirs["brick"] / name, d / name)
    dom, console, shot = _chromium(report_directory(d), tmp_path)
    assert console == []
    assert _lines(_figure(dom, "fig-forces")) == 2                 # ground.normal, ground.tangent
    assert _lines(_figure(dom, "fig-series")) == 5                 # x, y, vx, vy, fx
    sweep = _figure(dom, "fig-sweep")
    assert _lines(sweep) == 1 and len(re.findall(r'<path class="point"', sweep)) == 3
    assert shot.std() > 0.1
