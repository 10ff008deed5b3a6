"""Legged semantics: mode domains, gaits closed through their impact, the shipped gaits against
independent numpy physics (RK4 + Newton shooting, point-mass angular momentum)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT

import hybridopt
from hybridopt.solve.guess import initial_point

pytestmark = pytest.mark.solve

BALL = """
name: ball_cycle
model:
  states: {x: null, z: [0, null], vx: [-20, 20], vz: [-20, 20]}
  params: {g: 9.81, e: 1.0}
  guards: {ground: z}
  modes:
    flight: {dynamics: {x: vx, z: vz, vx: "0", vz: "-g"}}
  transitions:
    - {from: flight, to: flight, guard: ground, jump: {vz: "-e*vz"}}
"""


def _write(tmp_path, text: str, name: str = "p.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_ball_closed_through_its_impact_has_the_closed_form_flight_and_stride(tmp_path):
    vx0, vz0, g = 1.5, 3.0, 9.81
    path = _write(tmp_path, BALL + f"""
sequence:
  - {{mode: flight, knots: 10, duration: [0.1, 2.0]}}
initial: {{x: 0, vx: {vx0}, vz: {vz0}}}
periodic: {{states: [x, vz], offset: {{x: free}}, jump: true}}
cost: {{terminal: "(offset.x - 1)^2"}}
""")
    sol = hybridopt.load(path).solve()
    s = sol.summary
    assert s["success"], s["status"]
    T = 2 * vz0 / g
    assert abs(s["total_duration"] - T) < 1e-8
    assert abs(s["periodic_offsets"]["x"] - vx0 * T) < 1e-8
    # the cycle closes through the jump: vz(0) = -e vz(T), and the ball starts on the ground
    ph = sol.phases[0]
    assert abs(ph.states["vz"][-1] + vz0) < 1e-8 and abs(ph.states["z"][0]) < 1e-8
    # the terminal cost saw the offset: (vx T - 1)^2
    assert abs(s["objective"] - (vx0 * T - 1) ** 2) < 1e-8
    assert s["residuals"]["max_boundary_violation"] < 1e-9
    assert s["verification"]["ok"], s["verification"]["message"]


def test_a_frozen_dummy_mode_still_closes_the_old_way(tmp_path):
    vx0, vz0, g = 1.5, 3.0, 9.81
    frozen = """    frozen: {dynamics: {x: "0", z: "0", vx: "0", vz: "0"}}
  transitions:
    - {from: flight, to: frozen, guard: ground, jump: {vz: "-e*vz"}}"""
    path = _write(tmp_path, BALL.replace("  transitions:", frozen) + f"""
sequence:
  - {{mode: flight, knots: 10, duration: [0.1, 2.0]}}
  - {{mode: frozen, knots: 1, duration: 0.01}}
initial: {{x: 0, z: 0, vx: {vx0}, vz: {vz0}}}
periodic: [vz]
""")
    s = hybridopt.load(path).solve(verify=False).summary
    assert s["success"], s["status"]
    assert abs(s["phases"][0]["duration"] - 2 * vz0 / g) < 1e-8


def test_short_forms_of_periodic_keep_their_meaning(tmp_path):
    block = """
model:
  states: [x, v]
  inputs: [u]
  modes: {move: {dynamics: {x: v, v: u}}}
sequence: [{mode: move, knots: 10, duration: 1.0}]
initial: {x: 0, v: 0.2}
cost: {running: "u^2 + (v - 1)^2"}
"""
    # x advances by 1 in 1 s and v returns: min ∫u² + (v-1)² — the three spellings agree
    objectives = []
    for form in ("periodic: {x: 1.0, v: 0}", "periodic: {states: [x, v], offset: {x: 1.0}}"):
        s = hybridopt.load(_write(tmp_path, block + form + "\n", "b.yaml")).solve(verify=False).summary
        assert s["success"], s["status"]
        objectives.append(s["objective"])
    s = hybridopt.load(_write(tmp_path, block + "final: {x: 1.0}\nperiodic: [v]\n", "c.yaml")).solve(
        verify=False).summary
    objectives.append(s["objective"])
    assert objectives[0] > 1e-3
    assert objectives[1] == pytest.approx(objectives[0], rel=1e-10)
    assert objectives[2] == pytest.approx(objectives[0], rel=1e-8)


def test_redundant_periodic_equalities_are_dropped_or_refused(tmp_path, capsys):
    from hybridopt.cli import main

    base = """
model:
  states: [x, v]
  inputs: [u]
  modes: {move: {dynamics: {x: v, v: u}}}
sequence: [{mode: move, knots: 10, duration: 1.0}]
initial: {x: 0, v: 0}
cost: {running: "u^2"}
"""
    p = hybridopt.load(_write(tmp_path, base + "final: {x: 1, v: 0}\nperiodic: [v]\n"))
    assert p.periodic == {} and any("periodic v" in n and "dropped" in n for n in p.notes)
    s = p.solve(verify=False).summary
    assert s["success"] and abs(s["objective"] - 12.0) < 1e-8
    bad = _write(tmp_path, base + "final: {x: 1, v: 0}\nperiodic: {states: [x, v], offset: {x: 2}}\n",
                 "bad.yaml")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "periodic.states" in err and "line" in err and "offset 1" in err


# -- SLIP ------------------------------------------------------------------------------------

def test_slip_with_natural_guards_conserves_energy_and_is_symmetric(tmp_path):
    problem = hybridopt.load(ROOT / "configs" / "slip_run.yaml", out=str(tmp_path))
    sol = problem.solve()
    assert sol.success, sol.summary["status"]
    prm = problem.model.param_values
    m, k, l0, g = prm["m"], prm["k"], prm["l0"], prm["g"]

    def energy(ph, stance):
        st = ph.states
        e = 0.5 * m * (st["vx"] ** 2 + st["vz"] ** 2) + m * g * st["z"]
        if stance:
            length = np.hypot(st["x"] - st["xf"], st["z"])
            e = e + 0.5 * k * (l0 - length) ** 2
        return e

    f1, stance, f2 = sol.phases
    E0 = energy(f1, False)[0]
    for ph, is_stance in ((f1, False), (stance, True), (f2, False)):
        assert np.max(np.abs(energy(ph, is_stance) - E0)) / E0 < 1e-6
    assert abs(energy(f2, False)[-1] - E0) / E0 < 1e-7
    st = stance.states
    # the foot lands and leaves where the leg is at its rest length
    length = np.hypot(st["x"] - st["xf"], st["z"])
    assert abs(length[0] - l0) < 1e-9 and abs(length[-1] - l0) < 1e-8
    # symmetric stance: height and horizontal speed return, vertical speed and lean reverse
    assert abs(st["z"][0] - st["z"][-1]) < 1e-6
    assert abs(st["vx"][0] - st["vx"][-1]) < 1e-6
    assert abs(st["vz"][0] + st["vz"][-1]) < 1e-6
    assert abs((st["x"][0] - st["xf"][0]) + (st["x"][-1] - st["xf"][-1])) < 1e-6
    # the natural touchdown guard is negative all through stance: kept >= 0 there (the old
    # semantics) the problem would be infeasible; the lift-off guard likewise in flight
    assert np.max(st["z"][1:-1] - l0 * np.cos(st["th"][1:-1])) < -0.01
    fl = f2.states
    assert np.max(l0 - np.hypot(fl["x"][1:] - fl["xf"][1:], fl["z"][1:])) < 0


def test_slip_with_every_guard_in_every_mode_is_infeasible(tmp_path):
    # the semantics before mode domains, written out: both guards kept >= 0 in both modes
    text = (ROOT / "configs" / "slip_run.yaml").read_text()
    both = "\n      domain: [touchdown, liftoff]"
    for dyn in ('xf: "0"}\n    stance:', 'th: "0", xf: "0"}\n  transitions:'):
        assert dyn in text
        head, tail = dyn.split("}", 1)
        text = text.replace(dyn, head + "}" + both + tail)
    s = hybridopt.load(_write(tmp_path, text)).solve(verify=False).summary
    assert not s["success"] and "Infeasible" in s["status"]


# -- compass gait: an independent numpy model ------------------------------------------------

A = B = 0.5
L, MH, M, G = 1.0, 10.0, 5.0, 9.81


def _points(q1, q2):
    """Hip, stance-leg mass, swing-leg mass, swing foot; the stance foot at the origin."""
    hip = L * np.array([np.sin(q1), np.cos(q1)])
    ms = A * np.array([np.sin(q1), np.cos(q1)])
    down = np.array([np.sin(q2), -np.cos(q2)])
    return hip, ms, hip + B * down, hip + L * down


def _velocities(q1, q2, w1, w2):
    e1 = np.array([np.cos(q1), -np.sin(q1)])
    vh = L * w1 * e1
    return vh, A * w1 * e1, vh + B * w2 * np.array([np.cos(q2), np.sin(q2)])


def _cross(r, v):
    return r[0] * v[1] - r[1] * v[0]


def _momentum_about(x, point):
    """Angular momentum of the three point masses about ``point`` (stance foot at the origin)."""
    hip, ms, msw, _ = _points(x[0], x[1])
    vh, vms, vsw = _velocities(*x)
    return (MH * _cross(hip - point, vh) + M * _cross(ms - point, vms) + M * _cross(msw - point, vsw))


def _rhs(x, u=0.0):
    q1, q2, w1, w2 = x
    c, s = np.cos(q1 + q2), np.sin(q1 + q2)
    Mq = np.array([[MH * L**2 + M * A**2 + M * L**2, M * L * B * c], [M * L * B * c, M * B**2]])
    r = np.array([M * L * B * s * w2**2 + G * (MH * L + M * A + M * L) * np.sin(q1) + u,
                  M * L * B * s * w1**2 - G * M * B * np.sin(q2) + u])
    return np.concatenate([[w1, w2], np.linalg.solve(Mq, r)])


def _impact(x):
    """Heel strike: momentum about the new stance foot and, for the trailing leg, about the hip."""
    _, ms, _, foot = _points(x[0], x[1])
    hip = _points(x[0], x[1])[0]
    _, vms, _ = _velocities(*x)
    HF = _momentum_about(x, foot)
    Hh = M * _cross(ms - hip, vms)
    p1, p2 = -x[1], -x[0]
    cols = []
    for z in ((1.0, 0.0), (0.0, 1.0)):
        post = np.array([p1, p2, *z])
        h2, _, msw2, _ = _points(p1, p2)
        _, _, vsw2 = _velocities(*post)
        cols.append([_momentum_about(post, np.zeros(2)), M * _cross(msw2 - h2, vsw2)])
    z1, z2 = np.linalg.solve(np.array(cols).T, [HF, Hh])
    return np.array([p1, p2, z1, z2])


def _rk4(x, h):
    k1 = _rhs(x)
    k2 = _rhs(x + h / 2 * k1)
    k3 = _rhs(x + h / 2 * k2)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + _rhs(x + h * k3))


def _step(x0, gam, h=2e-3):
    """Integrate to heel strike (q2 − q1 + 2γ: + → 0, swing foot ahead); return x⁻ and time."""
    def phi(x):
        return x[1] - x[0] + 2 * gam

    x, t = np.array(x0, float), 0.0
    while t < 3.0:
        xn = _rk4(x, h)
        if t > 0.1 and phi(x) > 0 >= phi(xn) and x[0] + x[1] > 0:
            lo, hi = 0.0, h
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if phi(_rk4(x, mid)) > 0 else (lo, mid)
            return _rk4(x, hi), t + hi
        x, t = xn, t + h
    raise AssertionError("no heel strike within 3 s")


def test_passive_compass_gait_is_the_independent_fixed_point(tmp_path):
    gam = 3 * np.pi / 180
    x = np.array([-0.25, -0.35, 1.2, 0.0])  # Newton shooting on the step map, from a rough start
    for _ in range(20):
        xm, T = _step(x, gam)
        F = _impact(xm) - x
        if np.max(np.abs(F)) < 1e-11:
            break
        J = np.zeros((4, 4))
        for j in range(4):
            dx = np.zeros(4)
            dx[j] = 1e-7
            J[:, j] = (_impact(_step(x + dx, gam)[0]) - (F + x)) / 1e-7
        x = x - np.linalg.solve(J - np.eye(4), F)
    assert np.max(np.abs(F)) < 1e-10
    sol = hybridopt.load(ROOT / "configs" / "compass_gait_passive.yaml", out=str(tmp_path)).solve()
    assert sol.success, sol.summary["status"]
    ph = sol.phases[0]
    x0 = np.array([ph.states[n][0] for n in ("th1", "th2", "w1", "w2")])
    assert np.max(np.abs(x0 - x)) < 1e-4, (x0, x)
    assert abs(ph.duration - T) < 1e-4
    # Goswami et al.'s 3° gait: stance leg at −0.2187 rad after the strike, swing leg −0.3234
    assert abs(x[0] + 0.2187) < 1e-3 and abs(x[1] + 0.3234) < 1e-3


def test_compass_gait_heel_strike_conserves_angular_momentum_about_the_new_foot(tmp_path):
    sol = hybridopt.load(ROOT / "configs" / "compass_gait.yaml", out=str(tmp_path)).solve()
    assert sol.success, sol.summary["status"]
    ph = sol.phases[0]
    names = ("th1", "th2", "w1", "w2")
    pre = np.array([ph.states[n][-1] for n in names])
    post = np.array([ph.states[n][0] for n in names])  # the cycle: x(0) = g(x(T)) − offset
    foot = _points(pre[0], pre[1])[3]
    H_pre = _momentum_about(pre, foot)
    H_post = _momentum_about(post, np.zeros(2))
    assert abs(H_pre) > 0.5
    assert abs(H_pre - H_post) < 1e-8
    # the stride is the stance foot's periodic offset: the swing foot's position at the strike
    stride = sol.summary["periodic_offsets"]["xs"]
    assert abs(stride - foot[0]) < 1e-8 and abs(foot[1]) < 1e-8
    # level ground: the strike is symmetric (th1 = th2)
    assert abs(pre[0] - pre[1]) < 1e-8


# -- definitions, derived params, expressions as values ---------------------------------------

PENDULUM = """
name: pendulum
model:
  states: [th, w]
  inputs: {u: [-20, 20]}
  params: {m: 1.0, l: 0.5, I: "m*l^2/3", g: 9.81}
  defs: {acc: "(u - m*g*l/2*sin(th))/I", tip: "l*sin(th)"}
  modes:
    swing: {dynamics: {th: w, w: acc}}
sequence:
  - {mode: swing, knots: 20, duration: 2.0}
initial: {th: 0, w: 0}
final: {th: pi, w: 0}
bounds: {states: {th: ["-2*pi", "2*pi"]}}
constraints: ["tip <= l"]
cost: {running: "u^2", terminal: "0*tip"}
"""


def test_derived_params_follow_the_files_overrides_and_defs_are_usable_everywhere(tmp_path):
    p = hybridopt.load(_write(tmp_path, PENDULUM + "params: {l: 1.0}\n"))
    assert p.model.param_values["I"] == pytest.approx(1.0 / 3)  # m l²/3 with the override
    assert p.final["th"] == (np.pi, np.pi) and p.state_bounds["th"] == (-2 * np.pi, 2 * np.pi)
    q = hybridopt.load(_write(tmp_path, PENDULUM.replace("states: [th, w]",
                                                         'states: {th: ["-pi", "pi"], w: null}'), "q.yaml"))
    assert q.model.state_bounds["th"] == (-np.pi, np.pi)
    s = p.solve(verify=False).summary
    assert s["success"], s["status"]
    # the same problem with the defs written out by hand has the same optimum
    plain = PENDULUM.replace('I: "m*l^2/3"', "I: 0.3333333333333333").replace(
        '  defs: {acc: "(u - m*g*l/2*sin(th))/I", tip: "l*sin(th)"}\n', "").replace(
        "w: acc", 'w: "(u - m*g*l/2*sin(th))/I"').replace('"tip <= l"', '"l*sin(th) <= l"').replace(
        "0*tip", "0*th")
    s2 = hybridopt.load(_write(tmp_path, plain + "params: {l: 1.0}\n", "plain.yaml")).solve(
        verify=False).summary
    assert s["objective"] == pytest.approx(s2["objective"], rel=1e-10)


@pytest.mark.parametrize("edit, field, words", [
    (('tip: "l*sin(th)"', 'tip: "l*sin(qq)"'), "model.defs.tip", "unknown name 'qq'"),
    (('tip: "l*sin(th)"', 'tip: "l*sin(th) + zz", zz: "2*tip"'), "model.defs.tip", "depends on itself"),
    (('I: "m*l^2/3"', 'I: "m*l^2/3 + J", J: "I"'), "model.params.I", "depends on itself"),
    (("cost: {", "periodic: {states: [th], jump: true}\ncost: {"), "periodic.jump",
     "transition swing->swing"),
    (("cost: {", "periodic: {states: [th], offset: {w: free}}\ncost: {"), "periodic.offset.w",
     "does not list"),
    (("swing: {dynamics: {th: w, w: acc}}", "swing: {dynamics: {th: w, w: acc}, domain: [floor]}"),
     "model.modes.swing.domain[0]", "unknown guard 'floor'"),
])
def test_bad_defs_cycles_jumps_offsets_and_domains_exit_2_with_field_and_line(tmp_path, capsys, edit,
                                                                             field, words):
    from hybridopt.cli import main

    text = PENDULUM.replace(*edit)
    assert text != PENDULUM
    assert main(["check", str(_write(tmp_path, text))]) == 2
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if field in ln)
    assert "(line " in line and words in line, err
    assert "Traceback" not in err


def test_an_explicit_domain_replaces_the_default(tmp_path):
    # a block pushed over a bump: the guard `over` (x - 0.5) is left by nothing, so by default
    # it is not imposed; `domain: [over]` keeps x >= 0.5 at every knot
    text = """
model:
  states: [x, v]
  inputs: [u]
  guards: {over: "x - 0.5"}
  modes: {move: {dynamics: {x: v, v: u}}}
sequence: [{mode: move, knots: 20, duration: 4.0}]
initial: {x: 1, v: 0}
final: {x: 1, v: 0}
cost: {running: "u^2 + 100*x^2"}
"""
    free = hybridopt.load(_write(tmp_path, text)).solve(verify=False)
    kept = hybridopt.load(_write(tmp_path, text.replace("dynamics: {x: v, v: u}}",
                                                         "dynamics: {x: v, v: u}, domain: [over]}"),
                                 "d.yaml")).solve(verify=False)
    assert free.success and kept.success
    assert min(free.phases[0].states["x"]) < 0.45
    assert min(kept.phases[0].states["x"]) > 0.5 - 1e-8
    assert kept.summary["objective"] > free.summary["objective"]


# -- guesses ---------------------------------------------------------------------------------

def test_a_simulate_csv_seeds_a_gait_and_check_opens_the_guess(tmp_path, capsys):
    from hybridopt.cli import main

    src = ROOT / "configs" / "slip_run.yaml"
    sim = tmp_path / "sim"
    assert main(["simulate", str(src), "--out", str(sim), "--duration", "0.6",
                 "--initial", "th=0.45"]) == 0
    capsys.readouterr()
    text = src.read_text() + f"guess: {{csv: {sim / 'simulation.csv'}}}\n"
    path = _write(tmp_path, text, "slip_guess.yaml")
    assert main(["check", str(path)]) == 0
    assert "guess" in capsys.readouterr().out
    s = hybridopt.load(path).solve(verify=False).summary
    assert s["success"], s["status"]
    cold = json.loads(json.dumps(hybridopt.load(src).solve(verify=False).summary))
    assert s["periodic_offsets"]["x"] == pytest.approx(cold["periodic_offsets"]["x"], abs=1e-6)
    # a guess CSV that cannot seed the problem is refused by check, before any solve
    (tmp_path / "junk.csv").write_text("t,x\n0,1\n")
    bad = _write(tmp_path, src.read_text() + f"guess: {{csv: {tmp_path / 'junk.csv'}}}\n", "bad.yaml")
    assert main(["check", str(bad)]) == 2
    assert "lacks column(s)" in capsys.readouterr().err


def test_a_simulated_guess_runs_the_events_through_the_sequence(tmp_path):
    problem = hybridopt.load(ROOT / "configs" / "compass_gait_passive.yaml", out=str(tmp_path))
    tr = problem.transcribe()
    w0 = initial_point(problem, tr)
    trajs = tr.unpack(w0)
    # the simulated step ends at the heel strike found by the simulator
    assert 0.6 < trajs[0].duration < 0.9
    xT = trajs[0].X[:, -1]
    assert abs(float(problem.model.guard_function("strike")(xT))) < 1e-6


def test_models_in_angle_coordinates_are_drawn_by_expression(tmp_path):
    from hybridopt.output.plots import animate_solution

    sol = hybridopt.load(ROOT / "configs" / "cartpole.yaml", out=str(tmp_path)).solve(verify=False)
    assert sol.success
    drawing = sol.problem.model.drawing
    ph = sol.phases[-1]
    pos = drawing.positions(sol.state_names, ph.state_matrix(sol.state_names))
    l = sol.problem.model.param_values["l"]
    # the pole hangs down at the start and stands upright over the cart at the end
    assert abs(pos["tip"][1][0] + l) < 1e-9 and abs(pos["tip"][1][-1] - l) < 1e-6
    assert np.allclose(pos["cart"][0], ph.states["x"])
    gif = animate_solution(sol, tmp_path / "animation.gif", fps=10)
    assert gif is not None and gif.stat().st_size > 5_000
    png = sol.write(tmp_path / "out", animate=False)
    assert any(p.name == "solution.png" and p.stat().st_size > 20_000 for p in png)
