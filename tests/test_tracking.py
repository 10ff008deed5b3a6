"""`hybridopt track`: TVLQR tracking of the quadrotor maneuver, hover LQR, the `tracking:` section."""

import json
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

import hybridopt
from hybridopt.cli import main
from hybridopt.control import tracking as track
from hybridopt.output import files
from hybridopt.spec.problem_file import ConfigError

ROOT = Path(__file__).resolve().parents[1]
QUAD = ROOT / "configs" / "quadrotor.yaml"


def write_config(tmp_path: Path, tracking: dict, **top) -> Path:
    """Return a copy of configs/quadrotor.yaml with its `tracking:` section replaced."""
    data = yaml.safe_load(QUAD.read_text())
    data["tracking"] = tracking
    data.update(top)
    path = tmp_path / "quad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    """`hybridopt track configs/quadrotor.yaml`: solve, TVLQR, closed and open loop."""
    out = tmp_path_factory.mktemp("track")
    code = main(["track", str(QUAD), "--out", str(out), "--quiet"])
    return code, out


@pytest.mark.solve
def test_tvlqr_tracks_the_maneuver_and_open_loop_drifts(tracked):
    """From 10 cm and 10° off: final < 2 cm and < 1°; the same inputs open loop end metres away."""
    code, out = tracked
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["success"], f"exit {code}, status {summary['status']!r}"
    assert summary["status"] == "Solve_Succeeded"
    tr = summary["tracking"]
    assert tr["controller"] == "tvlqr"
    assert tr["initial_position_error"] == pytest.approx(0.10, abs=1e-12)
    assert tr["initial_attitude_error_deg"] == pytest.approx(10.0, abs=1e-9)
    assert tr["duration"] == pytest.approx(3.0)
    assert tr["final_position_error"] < 0.02
    assert tr["final_attitude_error_deg"] < 1.0
    assert tr["peak_position_error"] >= tr["initial_position_error"]
    ol = tr["open_loop"]
    assert ol["final_position_error"] > 1.0  # metres: a 10° tilt integrates into a fall
    assert ol["final_position_error"] > 50 * tr["final_position_error"]
    assert tr["saturation_time"] == 0.0


@pytest.mark.solve
def test_tracking_outputs(tracked):
    _, out = tracked
    table = files.read_csv(out / "tracking.csv")
    for col in ("t", "x", "qw", "wz", "u1", "u4", "position_error", "attitude_error_deg", "ref.x",
                "ref.qz", "open_loop.position_error"):
        assert col in table.columns
    t = table.columns["t"]
    assert t[0] == 0 and t[-1] == pytest.approx(3.0) and len(t) == 301
    # the reference column is the solved trajectory: its start and end are the boundary values
    assert table.columns["ref.x"][0] == pytest.approx(0.0, abs=1e-9)
    assert table.columns["ref.x"][-1] == pytest.approx(2.0, abs=1e-9)
    assert abs(table.columns["ref.qz"][-1]) == pytest.approx(1.0, abs=1e-9)
    # errors in the CSV are those of its own columns
    k = 150
    pos = np.linalg.norm([table.columns[a][k] - table.columns[f"ref.{a}"][k] for a in "xyz"])
    assert table.columns["position_error"][k] == pytest.approx(pos, rel=1e-9)
    assert (out / "tracking.png").stat().st_size > 10_000
    assert (out / "solution.csv").exists()


@pytest.mark.solve
def test_tracking_a_saved_solution_csv(tracked, tmp_path):
    """--solution: the knots of solution.csv as the reference, no solve."""
    _, out = tracked
    dest = tmp_path / "again"
    code = main(["track", str(QUAD), "--out", str(dest), "--solution", str(out / "solution.csv"), "--quiet"])
    assert code == 0
    tr = json.loads((dest / "summary.json").read_text())["tracking"]
    assert tr["final_position_error"] < 0.02
    assert tr["final_attitude_error_deg"] < 1.0
    assert not (dest / "solution.csv").exists()


@pytest.mark.unit
def test_hover_from_the_command_line(tmp_path):
    """reference: hover, 30° roll, 20° pitch, 0.5 m off: < 1 cm and < 0.5° after 5 s."""
    path = write_config(tmp_path, {
        "reference": "hover", "hover": {"x": 0, "y": 0, "z": 1},
        "perturb": {"x": 0.5, "attitude": {"roll": 30, "pitch": 20}},
        "Q": {"x": 10, "y": 10, "z": 10, "attitude": 10}, "R": 0.1, "duration": 5.0,
    })
    out = tmp_path / "hover"
    assert main(["track", str(path), "--out", str(out), "--quiet"]) == 0
    tr = json.loads((out / "summary.json").read_text())["tracking"]
    assert tr["controller"] == "lqr"
    assert tr["initial_position_error"] == pytest.approx(0.5)
    # the angle of (20° pitch) ∘ (30° roll): cos(θ/2) = cos 10° cos 15°
    angle = 2 * np.degrees(np.arccos(np.cos(np.radians(10)) * np.cos(np.radians(15))))
    assert tr["initial_attitude_error_deg"] == pytest.approx(angle, rel=1e-12)
    assert tr["final_position_error"] < 0.01
    assert tr["final_attitude_error_deg"] < 0.5
    assert tr["open_loop"]["final_position_error"] > 10  # hover thrust on a 36° tilt: it flies away
    assert not (out / "solution.csv").exists()  # hover needs no solve


@pytest.mark.unit
def test_input_noise_and_saturation(tmp_path):
    """Noise leaves a small bounded error; tight rotor bounds are hit and their time reported."""
    base = {"reference": "hover", "hover": {"z": 1}, "perturb": {"attitude": {"roll": 30}},
            "Q": {"x": 10, "y": 10, "z": 10, "attitude": 10}, "R": 0.1, "duration": 5.0}
    problem = hybridopt.load(write_config(tmp_path, base))
    clean = track.run_tracking(problem, problem.sections["tracking"]).summary()
    problem = hybridopt.load(write_config(tmp_path, dict(base, noise={"std": 0.05, "seed": 3})))
    noisy = track.run_tracking(problem, problem.sections["tracking"]).summary()
    again = track.run_tracking(problem, problem.sections["tracking"]).summary()
    assert noisy == again  # seeded
    assert noisy["input_noise_std"] == 0.05
    assert 10 * clean["final_position_error"] < noisy["final_position_error"] < 0.02
    tight = write_config(tmp_path, base, bounds={"inputs": {n: [1.0, 1.5] for n in ("u1", "u2", "u3", "u4")}})
    problem = hybridopt.load(tight)
    result = track.run_tracking(problem, problem.sections["tracking"])
    s = result.summary()
    assert s["saturation_time"] > 0.05
    assert result.closed.U.min() >= 1.0 and result.closed.U.max() <= 1.5
    assert s["final_position_error"] < 0.05  # still recovers, slower


@pytest.mark.unit
def test_bad_tracking_sections_are_errors_naming_the_field(tmp_path, capsys):
    path = write_config(tmp_path, {"reference": "hover", "gain": 3, "Q": {"qw": 1},
                                   "perturb": {"attitude": {"spin": 2}}, "R": 0})
    with pytest.raises(ConfigError) as err:
        hybridopt.load(path)
    text = "\n".join(err.value.messages)
    line = r" \(line \d+\): "  # the lines of a dumped copy of configs/quadrotor.yaml
    assert re.search("tracking.gain" + line + "unknown key 'gain'; allowed keys here are: Q, Qf, R", text)
    assert re.search("tracking.Q.qw" + line + "unknown name 'qw' for a weight", text) and "group name" in text
    assert re.search("tracking.perturb.attitude.spin" + line + "unknown key 'spin'; allowed keys here are: "
                     "pitch, roll, yaw", text)
    assert re.search("tracking.R" + line + re.escape("expected a positive number (R must be positive "
                                                     "definite), found number 0"), text)
    assert len(err.value.messages) == 4
    assert main(["track", str(path), "--out", str(tmp_path / "o")]) == 2
    assert re.search(re.escape(f"error: {path}: tracking.gain") + line + "unknown key 'gain'",
                     capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


@pytest.mark.unit
def test_missing_section_and_tilted_hover_are_refused(tmp_path, capsys):
    data = yaml.safe_load(QUAD.read_text())
    del data["tracking"]
    path = tmp_path / "plain.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["track", str(path), "--out", str(tmp_path / "o")]) == 2
    assert f"{path}: tracking: missing section; `hybridopt track` needs a `tracking:` mapping" \
        in capsys.readouterr().err
    tilted = write_config(tmp_path, {"reference": "hover", "hover": {"attitude": {"roll": 20}}})
    assert main(["track", str(tilted), "--out", str(tmp_path / "o2")]) == 2
    assert f"{tilted}: tracking.hover: the hover state is no equilibrium: the best input leaves |ẋ| = " \
        in capsys.readouterr().err


@pytest.mark.unit
def test_reference_interpolation_is_exact_for_cubics():
    """Hermite through points with slopes f reproduces x(t) = t³ - t exactly; u is linear."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    # x0 = t³ - t with x1 = t: x0' = 3 x1² - 1, x1' = 1
    f = ca.Function("f", [x, u], [ca.vertcat(3 * x[1] ** 2 - 1, 1)])
    t = np.array([0.0, 0.4, 1.0, 1.7])
    ref = track.Reference.from_points(f, t, np.vstack([t**3 - t, t]), (2 * t)[None, :])
    ts = np.linspace(0, 1.7, 23)
    X, U = ref.sample(ts)
    assert np.allclose(X[:, 0], ts**3 - ts, atol=1e-13)
    assert np.allclose(U[:, 0], 2 * ts, atol=1e-13)


@pytest.mark.unit
def test_tracking_without_the_quaternion_layout_is_refused_in_words(tmp_path, capsys):
    """`quaternions: {}` treats qw..qz as 4 plain states: the naive LQR, refused (exit 2)."""
    path = write_config(tmp_path, {"reference": "hover", "hover": {"z": 1, "qw": 1}, "quaternions": {}})
    assert main(["track", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: tracking: no stabilizing LQR gain: the linearization (A, B) reaches only 12 of its 13 " \
        "state directions" in err
    assert "The uncontrollable directions involve qw" in err and "marks the quaternion" in err
    assert "Traceback" not in err
