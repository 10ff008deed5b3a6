"""Mechanical models solved end to end: both methods, inline files, bad input, shipped configs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hybridopt.problems import compass_gait_mech

import hybridopt
from hybridopt.cli import main
from hybridopt.models.mechanical_modes import hybrid_model, random_states
from hybridopt.solve.schedule import sequence_yaml

pytestmark = pytest.mark.solve

ROOT = Path(__file__).resolve().parents[1]
G = 9.81

BRICK = """
name: brick_mech
method: contact-implicit
model:
  mechanics:
    coordinates: [x, y]
    velocities: [vx, vy]
    inputs: {fx: [-20, 20]}
    params: {m: 1.0, g: 9.81, mu: 0.5}
    mass: [[m, 0], [0, m]]
    potential: "m*g*y"
    forces: {vx: fx}
    contacts:
      ground: {position: [x, y], friction: mu}
  modes:
    free: {contacts: []}
    contact: {contacts: [ground]}
horizon: {knots: 50, duration: 1.0}
initial: {x: 0, y: 0, vx: 2, vy: 0}
bounds: {inputs: {fx: [0, 0]}}
"""

STAND = """
name: stand
model: hopper_mech
transcription: {scheme: hermite-simpson, knots: 10}
sequence:
  - {mode: stance, duration: 0.5}
initial: {xb: 0, zb: 1, xf: 0, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}
final: {xb: 0, zb: 1, vxb: 0, vzb: 0}
cost: {running: "F^2 + tau^2"}
solver: {tol: 1e-12}
"""

BALL = """
name: ball_mech
model:
  mechanics:
    coordinates: {x: null, z: null}
    velocities: [vx, vz]
    params: {m: 0.5, g: 9.81, e: 0.8}
    kinetic: "0.5*m*(vx^2 + vz^2)"
    potential: "m*g*z"
    contacts:
      ground: {position: [x, z], friction: 0.5}
  modes:
    flight: {contacts: []}
  transitions:
    - {from: flight, to: flight, impact: [ground], restitution: e}
transcription: {scheme: hermite-simpson, knots: 10}
sequence:
  - {mode: flight, duration: [0.1, 2]}
  - {mode: flight, duration: [0.1, 2]}
initial: {x: 0, z: 1, vx: 1, vz: 0}
constraints: ["z >= 0"]
"""


def backward_euler_stop(v0: float, h: float, decel: float) -> float:
    """As tests/test_contact.py: v_{k+1} = max(v_k − h a, 0), x_{k+1} = x_k + h v_{k+1}."""
    K = math.floor(v0 / (h * decel))
    return h * (K * v0 - h * decel * K * (K + 1) / 2)


def test_mechanical_brick_solves_contact_implicitly_with_the_backward_euler_stop(tmp_path):
    path = tmp_path / "brick.yaml"
    path.write_text(BRICK)
    s = hybridopt.load(path).solve()
    assert s.success
    ph = s.phases[0]
    assert ph.states["x"][-1] == pytest.approx(backward_euler_stop(2.0, 0.02, 0.5 * G), abs=1e-7)
    assert s.summary["residuals"]["max_complementarity"] < 1e-6
    assert set(ph.modes) <= {"free", "contact"}  # the schedule is labelled by the declared modes


def test_standing_hopper_normal_force_is_the_weight(tmp_path):
    path = tmp_path / "stand.yaml"
    path.write_text(STAND)
    s = hybridopt.load(path).solve()
    assert s.success
    ph = s.phases[0]
    lam = ph.extra["foot.normal"]
    assert np.max(np.abs(lam - 6.0 * G)) < 1e-8  # (m1 + m2) g
    assert np.max(np.abs(ph.extra["foot.tangent"])) < 1e-8
    assert s.summary["residuals"]["max_contact_drift"] < 1e-12


def test_mechanical_hopper_gives_the_hand_written_optimum(tmp_path):
    a = hybridopt.load(ROOT / "configs" / "hopper.yaml").solve(verify=False).summary
    b = hybridopt.load(ROOT / "configs" / "hopper_mech.yaml").solve(verify=False).summary
    assert a["success"] and b["success"]
    assert b["objective"] == pytest.approx(a["objective"], rel=1e-6)
    assert b["residuals"]["max_contact_drift"] < 1e-6
    assert all(i["impulse foot.normal"] > 0 for i in b["impacts"])
    assert b["residuals"]["max_impulse_violation"] == 0.0


def test_contact_force_names_work_in_constraints_and_reach_the_csv(tmp_path):
    data = yaml.safe_load((ROOT / "configs" / "hopper_mech.yaml").read_text())
    data["constraints"] = [{"expr": "foot.normal <= 90", "modes": ["stance"]}]
    data["sequence"] = data["sequence"][:3]
    data["final"] = {"xb": 0.5, "zb": 1, "xf": 0.5, "zf": 0, "vxb": 0, "vzb": 0, "vxf": 0, "vzf": 0}
    path = tmp_path / "capped.yaml"
    path.write_text(yaml.safe_dump(data))
    free = dict(data, constraints=[])
    free_path = tmp_path / "free.yaml"
    free_path.write_text(yaml.safe_dump(free))
    capped = hybridopt.load(path).solve(verify=False)
    loose = hybridopt.load(free_path).solve(verify=False)
    assert capped.success and loose.success
    peak = lambda s: max(np.max(p.extra["foot.normal"]) for p in s.phases)  # noqa: E731
    assert peak(loose) > 90 + 1  # the cap binds ...
    assert peak(capped) <= 90 + 1e-6  # ... and holds
    assert capped.summary["objective"] > loose.summary["objective"]
    capped.write(tmp_path / "out", plot=False)
    header = (tmp_path / "out" / "solution.csv").read_text().splitlines()[0].split(",")
    assert "foot.normal" in header and "foot.tangent" in header


def test_inline_ball_bounces_with_restitution(tmp_path):
    path = tmp_path / "ball.yaml"
    path.write_text(BALL)
    s = hybridopt.load(path).solve()
    assert s.success, s.summary["status"]
    a, b = s.phases
    assert b.states["vz"][0] == pytest.approx(-0.8 * a.states["vz"][-1], rel=1e-9)
    assert a.duration == pytest.approx(math.sqrt(2 / G), rel=1e-6)  # the first fall
    assert s.summary["impacts"][0]["impulse ground.normal"] > 0


BAD = {
    "nonsquare_mass": ("mass: [[m, 0], [0]]", "model.mechanics.mass[1]"),
    "nonsymmetric_mass": ('mass: [[m, "0.1*cos(x)"], ["0.2*cos(x)", m]]', "not symmetric"),
    "short_mass": ("mass: [[m, 0]]", "model.mechanics.mass"),
    "velocities_length": ("velocities: [vx]", "model.mechanics.velocities"),
    "contact_position": ("contacts: {ground: {position: [x], friction: mu}}",
                         "model.mechanics.contacts.ground.position"),
    "impact_unknown": ("transitions: [{from: flight, to: rest, impact: [hand]}]",
                       "model.transitions[0].impact[0]"),
}


def _bad_file(change: str) -> str:
    base = {
        "mass": "mass: [[m, 0], [0, m]]",
        "velocities": "velocities: [vx, vz]",
        "contacts": "contacts: {ground: {position: [x, z], friction: mu}}",
        "transitions": "transitions: [{from: flight, to: rest, impact: [ground]}]",
    }
    key = change.split(":")[0]
    base[key] = change
    return f"""model:
  mechanics:
    coordinates: [x, z]
    {base['velocities']}
    params: {{m: 1.0, g: 9.81, mu: 0.5}}
    {base['mass']}
    potential: "m*g*z"
    {base['contacts']}
  modes:
    flight: {{contacts: []}}
    rest: {{contacts: [ground]}}
  {base['transitions']}
sequence:
  - {{mode: flight, duration: 1}}
"""


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_mechanical_files_exit_2_naming_field_and_line(case, tmp_path, capsys):
    change, field = BAD[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(_bad_file(change))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert field in err and "(line " in err and "Traceback" not in err


def test_singular_mass_matrix_at_the_guess_is_an_input_error(tmp_path, capsys):
    text = _bad_file("mass: [[m, 0], [0, \"m*x^2\"]]")  # singular where x = 0: the linear guess
    path = tmp_path / "singular.yaml"
    path.write_text(text + "initial: {x: 0, z: 1, vx: 0, vz: 0}\n")
    assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "mass matrix is singular" in err and "Traceback" not in err


MECH_CONFIGS = sorted(p for p in (ROOT / "configs").glob("*.yaml")
                      if "mech" in p.stem)


@pytest.mark.parametrize("path", MECH_CONFIGS, ids=[p.stem for p in MECH_CONFIGS])
def test_friction_cone_holds_at_every_knot_of_shipped_mechanical_configs(path, tmp_path):
    problem = hybridopt.load(path)
    s = problem.solve(verify=False)
    assert s.success
    mech = problem.model.mechanics  # the bound mechanical model it was derived from
    for ph in s.phases:
        for c in mech.modes[ph.mode].contacts:
            ln = ph.extra[f"{c}.normal"]
            lt = ph.extra.get(f"{c}.tangent", np.zeros_like(ln))
            mu = mech.contacts[c].friction
            assert np.min(ln) >= -1e-7
            if mu is not None:
                assert np.max(np.abs(lt) - mu * ln) <= 1e-7
    assert s.summary["residuals"]["max_contact_drift"] < 1e-6
    assert s.summary["residuals"]["max_impulse_violation"] == 0.0  # every impact pushes


COMPASS_INLINE = """
model:
  mechanics:
    coordinates: {xh: null, zh: null, th1: [-1.2, 1.2], th2: [-1.2, 1.2]}
    velocities: [vxh, vzh, w1, w2]
    inputs: {u: [-20, 20]}
    params: {mH: 10.0, m: 5.0, a: 0.5, b: 0.5, g: 9.81, gamma: 0.05, mu: 0.8}
    defs:
      l: "a + b"
      v1x: "vxh + b*cos(th1)*w1"
      v1z: "vzh + b*sin(th1)*w1"
      v2x: "vxh + b*cos(th2)*w2"
      v2z: "vzh + b*sin(th2)*w2"
    kinetic: "0.5*mH*(vxh^2 + vzh^2) + 0.5*m*(v1x^2 + v1z^2 + v2x^2 + v2z^2)"
    potential: "g*cos(gamma)*(mH*zh + m*(2*zh - b*cos(th1) - b*cos(th2)))
                - g*sin(gamma)*(mH*xh + m*(2*xh + b*sin(th1) + b*sin(th2)))"
    forces: {w1: "-u", w2: u}
    contacts:
      foot1: {position: ["xh + l*sin(th1)", "zh - l*cos(th1)"], friction: mu}
      foot2: {position: ["xh + l*sin(th2)", "zh - l*cos(th2)"], friction: mu}
    guards: {heel: "th1 + abs(th2)"}
    points: {hip: [xh, zh], f1: ["xh + l*sin(th1)", "zh - l*cos(th1)"]}
    links: [[hip, f1]]
    stabilization: 10
  modes:
    single: {contacts: [foot1], domain: [heel]}
  transitions:
    - {from: single, to: single, impact: [foot2], release: [foot1], guard: heel,
       relabel: {th1: th2, th2: th1, w1: w2, w2: w1}}
sequence:
  - {mode: single, duration: 0.5}
"""


@pytest.mark.parametrize("gamma", [0.0, 0.05])
def test_inline_compass_gait_derives_what_the_python_builder_derives(tmp_path, gamma):
    path = tmp_path / "compass.yaml"
    path.write_text(COMPASS_INLINE + f"params: {{gamma: {gamma}}}\n")
    inline = hybridopt.load(path).model
    mech = compass_gait_mech.build().bind({"gamma": gamma})
    python = hybrid_model(mech)
    X = random_states(mech, 10, seed=5)
    U = np.linspace(-5, 5, 10)[None, :]
    for fa, fb in ((inline.dynamics_function("single"), python.dynamics_function("single")),):
        assert np.max(np.abs(np.asarray(fa.map(10)(X, U)) - np.asarray(fb.map(10)(X, U)))) < 1e-10
    ja, jb = inline.jump_function("single", "single"), python.jump_function("single", "single")
    assert np.max(np.abs(np.asarray(ja.map(10)(X)) - np.asarray(jb.map(10)(X)))) < 1e-10
    ya, yb = inline.output_function("single"), python.output_function("single")
    assert np.max(np.abs(np.asarray(ya.map(10)(X, U)) - np.asarray(yb.map(10)(X, U)))) < 1e-9
    assert inline.domain_of("single") == ("heel",)
    assert inline.drawing is not None and len(inline.drawing.bodies) == 2


def test_contact_force_in_the_running_cost_integrates_the_weight(tmp_path):
    """Standing still, ∫ foot.normal dt = (m1 + m2) g T: the named force enters the cost with
    its stance value (a flight phase would give 0)."""
    plain, with_force = tmp_path / "plain.yaml", tmp_path / "force.yaml"
    plain.write_text(STAND)
    with_force.write_text(STAND.replace('"F^2 + tau^2"', '"F^2 + tau^2 + foot.normal"'))
    a = hybridopt.load(plain).solve(verify=False).summary
    b = hybridopt.load(with_force).solve(verify=False).summary
    assert a["success"] and b["success"]
    assert b["objective"] - a["objective"] == pytest.approx(6.0 * G * 0.5, rel=1e-9)


def test_one_mechanical_model_solves_contact_implicitly_then_on_its_schedule(tmp_path):
    """The hopper's mechanical model, unchanged: contact-implicit finds a schedule, and the same
    model solves it as a hybrid sequence (flight/stance from the declared contact sets)."""
    ci = tmp_path / "ci.yaml"
    ci.write_text((ROOT / "configs" / "hopper_contact_implicit.yaml").read_text()
                  .replace("model: hopper_contact\n", "model: hopper_mech\n"))
    first = hybridopt.load(ci).solve(verify=False)
    assert first.success
    schedule = first.summary["contact_schedule"]
    assert {iv["mode"] for iv in schedule} == {"flight", "stance"}
    seeded = tmp_path / "seeded.yaml"
    seeded.write_text("model: hopper_mech\ntranscription: {scheme: trapezoidal}\n"
                      + sequence_yaml(schedule)
                      + "initial: {xb: 0, zb: 1.1, xf: 0, zf: 0.1}\n"
                        "periodic: {xb: 0.5, xf: 0.5, zb: 0, zf: 0, vxb: 0, vzb: 0, vxf: 0, vzf: 0}\n"
                        "cost: {running: '1e-3*(F^2 + tau^2)'}\n")
    second = hybridopt.load(seeded).solve(verify=False)
    assert second.success, second.summary["status"]
    assert [p.mode for p in second.phases] == [iv["mode"] for iv in schedule]
    assert second.summary["residuals"]["max_contact_drift"] < 1e-6
