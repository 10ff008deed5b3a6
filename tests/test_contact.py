"""Known-answer tests of the contact-implicit transcription: brick slide and drop, hopper, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import converged

import hybridopt
from hybridopt.cli import main
from hybridopt.solve.schedule import sequence_yaml
from hybridopt.transcription.contact import contact_schedule as schedule

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted(p for p in (ROOT / "configs").glob("*.yaml")
                 if yaml.safe_load(p.read_text()).get("method") == "contact-implicit")
G, MU = 9.81, 0.5


def brick_file(tmp_path: Path, initial: str, knots: int, duration: float, extra: str = "") -> Path:
    path = tmp_path / "brick.yaml"
    path.write_text(f"model: brick\nmethod: contact-implicit\nhorizon: {{knots: {knots}, duration: "
                    f"{duration}}}\ninitial: {initial}\nbounds: {{inputs: {{fx: [0, 0]}}}}\n{extra}")
    return path


def backward_euler_stop(v0: float, h: float, decel: float) -> float:
    """Distance of v_{k+1} = max(v_k − h a, 0), x_{k+1} = x_k + h v_{k+1}, summed in closed form."""
    K = math.floor(v0 / (h * decel))
    return h * (K * v0 - h * decel * K * (K + 1) / 2)


@pytest.fixture(scope="module")
def slide(tmp_path_factory):
    path = brick_file(tmp_path_factory.mktemp("slide"), "{x: 0, y: 0, vx: 2, vy: 0}", 50, 1.0)
    return converged(hybridopt.load(path).solve())


@pytest.mark.solve
def test_slide_stopping_distance_is_the_backward_euler_closed_form(slide):
    ph, h, v0 = slide.phases[0], 0.02, 2.0
    x = ph.states["x"]
    expected = backward_euler_stop(v0, h, MU * G)
    assert x[-1] == pytest.approx(expected, abs=1e-7)  # 0.38798
    assert abs(x[-1] - v0**2 / (2 * MU * G)) <= h * v0  # within a step of the continuous 0.4077
    assert slide.summary["iterations"] < 100


@pytest.mark.solve
def test_slide_never_penetrates_friction_opposes_and_stays_in_cone(slide):
    ph = slide.phases[0]
    y, vx = ph.states["y"], ph.states["vx"]
    ln, lt = ph.extra["ground.normal"], ph.extra["ground.tangent"]
    assert np.min(y) >= -1e-9
    sliding = vx[1:] > 1e-6  # velocity at the end of each step (row n holds step n -> n+1)
    assert sliding.sum() == 20
    assert np.all(lt[:-1][sliding] < -0.99 * MU * ln[:-1][sliding])  # kinetic friction, backwards
    assert np.all(np.abs(lt) <= MU * ln + 1e-7)
    at_rest = ~sliding
    assert ln[:-1][at_rest] == pytest.approx(np.full(at_rest.sum(), 1.0 * G), abs=1e-6)
    assert slide.summary["residuals"]["max_complementarity"] < 1e-6


@pytest.mark.solve
def test_drop_touches_down_within_a_step_and_does_not_bounce(tmp_path):
    height, h = 0.5, 0.02
    sol = hybridopt.load(brick_file(tmp_path, f"{{x: 0, y: {height}, vx: 0, vy: 0}}", 50, 1.0)).solve()
    converged(sol)
    ph = sol.phases[0]
    y = ph.states["y"]
    k = int(np.argmax(y <= 1e-9))
    assert abs(ph.t[k] - math.sqrt(2 * height / G)) <= h
    assert np.all(y[k:] <= 1e-9) and np.all(np.abs(ph.states["vy"][k + 1:]) <= 1e-7)
    intervals = sol.summary["contact_schedule"]
    assert [iv["mode"] for iv in intervals] == ["free", "contact"]
    assert intervals[1]["knots"][0] == k


@pytest.mark.solve
def test_csv_has_contact_force_columns_and_labels(slide, tmp_path):
    header, rows = slide.rows()
    assert header[-2:] == ["ground.normal", "ground.tangent"]
    assert {r[1] for r in rows} == {"contact"}
    assert len(rows) == 51


@pytest.mark.solve
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_shipped_contact_configs_meet_complementarity(path):
    sol = hybridopt.load(path).solve()
    converged(sol)
    assert sol.summary["residuals"]["max_complementarity"] < 1e-6
    assert sol.summary["residuals"]["max_defect"] < 1e-6
    assert sol.summary["residuals"]["max_guard_violation"] < 1e-9


@pytest.fixture(scope="module")
def hopper():
    return converged(hybridopt.load(ROOT / "configs" / "hopper_contact_implicit.yaml").solve(verify=False))


@pytest.mark.solve
def test_hopper_discovers_flight_and_stance(hopper):
    sol = hopper
    intervals = sol.summary["contact_schedule"]
    modes = [iv["mode"] for iv in intervals]
    assert modes.count("stance") >= 1 and modes.count("flight") >= 2
    ph = sol.phases[0]
    flight = np.array([m == "flight" for m in ph.modes])
    assert np.max(ph.states["zf"][flight]) > 0.03  # a real hop, not a foot skimming the ground
    for iv in intervals:  # the foot sticks while it is on the ground
        if iv["mode"] == "stance":
            a, b = iv["knots"]
            assert np.ptp(ph.states["xf"][a:b + 1]) < 1e-6
    # the schedule written as a hybrid sequence covers the horizon
    seq = yaml.safe_load(sequence_yaml(intervals))["sequence"]
    assert [p["mode"] for p in seq] == [m for iv, m in zip(intervals, modes) if iv["t1"] > iv["t0"]]
    assert sum(0.5 * (p["duration"][0] + p["duration"][1]) for p in seq) == pytest.approx(0.8, rel=1e-3)


@pytest.mark.solve
def test_discovered_schedule_seeds_a_hybrid_hopper_solve(hopper, tmp_path):
    snippet = sequence_yaml(hopper.summary["contact_schedule"])
    path = tmp_path / "seeded.yaml"
    path.write_text("model: hopper\ntranscription: {scheme: trapezoidal}\n" + snippet +
                    "initial: {xb: 0, zb: 1.1, xf: 0, zf: 0.1}\n"
                    "periodic: {xb: 0.5, xf: 0.5, zb: 0, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}\n"
                    "cost: {running: '1e-3*(F^2 + tau^2)'}\n")
    sol = hybridopt.load(path).solve(verify=False)
    converged(sol)
    assert [p.mode for p in sol.phases] == [iv["mode"] for iv in hopper.summary["contact_schedule"]]
    assert sol.summary["objective"] <= hopper.summary["objective"]  # same gait, exact impact timing


@pytest.mark.unit
def test_schedule_runs_of_labels():
    t = np.arange(6) * 0.1
    out = schedule(t, ["a", "a", "b", "b", "b", "a"])
    assert [(i["mode"], i["knots"]) for i in out] == [("a", [0, 1]), ("b", [2, 4]), ("a", [5, 5])]
    assert out[0]["t1"] == pytest.approx(0.2) and out[1]["t1"] == pytest.approx(0.5)


BAD = {
    "sequence": ("model: brick\nmethod: contact-implicit\nhorizon: {knots: 10, duration: 1.0}\n"
                 "sequence:\n  - {mode: stance, duration: 1}\n",
                 "sequence (line 5): method 'contact-implicit' finds the contact schedule itself; "
                 "remove 'sequence'"),
    "unknown_name": ("""method: contact-implicit
model:
  coordinates: [x, y]
  velocities: [vx, vy]
  params: {m: 1.0, g: 9.81}
  mass: [[m, 0], [0, m]]
  forces: {vy: "-m*g"}
  contacts:
    ground: {distance: yy, tangent: x, friction: 0.5}
horizon: {knots: 10, duration: 1.0}
""", "model.contacts.ground.distance (line 9): unknown name 'yy'; known names are: g, m, x, y"),
    "negative_friction": ("""method: contact-implicit
model:
  coordinates: [x, y]
  velocities: [vx, vy]
  params: {m: 1.0, g: 9.81}
  mass: [[m, 0], [0, m]]
  forces: {vy: "-m*g"}
  contacts:
    ground: {distance: y, tangent: x, friction: -0.5}
horizon: {knots: 10, duration: 1.0}
""", "model.contacts.ground.friction (line 9): expected a friction coefficient >= 0, found -0.5"),
    "negative_friction_param": ("model: brick\nmethod: contact-implicit\nparams: {mu: -1}\n"
                                "horizon: {knots: 10, duration: 1.0}\n",
                                "params (line 3): contact 'ground': friction coefficient must be >= 0, "
                                "found -1.0"),
}


@pytest.mark.unit
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_contact_files_exit_2_naming_the_field(case, tmp_path, capsys):
    text, message = BAD[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: {message}") and err.count("error:") == 1, err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "summary.json").exists()


@pytest.mark.solve
def test_schedule_command_writes_a_sequence(tmp_path, capsys):
    out = tmp_path / "drop"
    path = brick_file(tmp_path, "{x: 0, y: 0.5, vx: 0, vy: 0}", 50, 1.0)
    code, (_, err) = main(["solve", str(path), "--out", str(out), "--quiet"]), capsys.readouterr()
    assert code == 0, err
    assert main(["schedule", str(out / "summary.json")]) == 0
    seq = yaml.safe_load(capsys.readouterr().out)["sequence"]
    assert [p["mode"] for p in seq] == ["free", "contact"]
    assert main(["schedule", str(tmp_path / "nothing.json")]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'nothing.json'}: no such file (expected the summary.json of a solve)" in err


@pytest.mark.solve
def test_free_duration_minimum_time_push_matches_bang_bang(tmp_path):
    """Rest to rest over 1 m with |fx| <= 20: accelerate at 20 − μmg, brake at 20 + μmg."""
    path = tmp_path / "mintime.yaml"
    path.write_text("model: brick\nmethod: contact-implicit\nhorizon: {knots: 40, duration: [0.1, 2.0]}\n"
                    "initial: {x: 0, y: 0, vx: 0, vy: 0}\nfinal: {x: 1, y: 0, vx: 0, vy: 0}\n"
                    "cost: {time: 1.0}\ncomplementarity: {strategy: relaxation}\n")
    sol = hybridopt.load(path).solve(verify=False)
    a1, a2 = 20 - MU * G, 20 + MU * G
    v = math.sqrt(2 / (1 / a1 + 1 / a2))
    converged(sol)
    assert sol.summary["total_duration"] == pytest.approx(v / a1 + v / a2, abs=1e-3)  # 0.4613 s
    fx = sol.phases[0].inputs["fx"]
    assert fx[:20] == pytest.approx(np.full(20, 20.0), abs=1e-4)  # bang ...
    assert fx[-10:] == pytest.approx(np.full(10, -20.0), abs=1e-4)  # ... bang


INLINE_BRICK = """method: contact-implicit
model:
  coordinates: [x, y]
  velocities: [vx, vy]
  inputs: [fx]
  params: {m: 1.0, g: 9.81, mu: 0.5}
  mass: [[m, 0], [0, m]]
  forces: {vx: fx, vy: "-m*g"}
  contacts:
    ground: {distance: y, tangent: x, friction: mu}
horizon: {knots: 50, duration: 1.0}
initial: {x: 0, y: 0, vx: 2, vy: 0}
bounds: {inputs: {fx: [0, 0]}}
"""


@pytest.mark.solve
def test_inline_contact_model_solves_like_the_python_brick(slide, tmp_path):
    path = tmp_path / "inline.yaml"
    path.write_text(INLINE_BRICK)
    sol = hybridopt.load(path).solve(verify=False)
    converged(sol)
    for name in ("x", "vx", "y"):
        assert sol.phases[0].states[name] == pytest.approx(slide.phases[0].states[name], abs=1e-7)
    assert sol.phases[0].extra["ground.normal"] == pytest.approx(slide.phases[0].extra["ground.normal"],
                                                                 abs=1e-6)


@pytest.mark.solve
def test_frictionless_contact_slides_forever_and_a_heavier_brick_presses_harder(tmp_path):
    path = tmp_path / "ice.yaml"
    path.write_text(INLINE_BRICK.replace("ground: {distance: y, tangent: x, friction: mu}",
                                         "ground: {distance: y}") + "params: {m: 3.0}\n")
    sol = hybridopt.load(path).solve(verify=False)
    ph = sol.phases[0]
    converged(sol)
    assert "ground.tangent" not in ph.extra
    assert ph.states["x"][-1] == pytest.approx(2.0, abs=1e-7)  # no friction: x = v0 T
    assert ph.extra["ground.normal"] == pytest.approx(np.full(51, 3.0 * G), abs=1e-6)


@pytest.mark.solve
def test_two_contacts_one_without_friction(tmp_path):
    """Two point masses in one model: 'a' on ice drops from 0.5 m, 'b' slides on rough ground."""
    path = tmp_path / "two.yaml"
    path.write_text("""method: contact-implicit
model:
  coordinates: [xa, ya, xb, yb]
  velocities: [vxa, vya, vxb, vyb]
  params: {g: 9.81}
  mass: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 2, 0], [0, 0, 0, 2]]
  forces: {vya: "-g", vyb: "-2*g"}
  contacts:
    a: {distance: ya}
    b: {distance: yb, tangent: xb, friction: 0.5}
horizon: {knots: 50, duration: 1.0}
initial: {xa: 0, ya: 0.5, vxa: 1, vya: 0, xb: 0, yb: 0, vxb: 2, vyb: 0}
""")
    sol = hybridopt.load(path).solve(verify=False)
    ph = sol.phases[0]
    converged(sol)
    assert sorted(ph.extra) == ["a.normal", "b.normal", "b.tangent"]
    assert ph.states["xb"][-1] == pytest.approx(backward_euler_stop(2.0, 0.02, MU * G), abs=1e-7)
    assert ph.states["xa"][-1] == pytest.approx(1.0, abs=1e-7)  # frictionless: keeps its speed
    assert ph.modes[0] == "b" and ph.modes[-1] == "a+b"
    assert ph.extra["b.normal"][:-1] == pytest.approx(np.full(50, 2 * G), abs=1e-6)
