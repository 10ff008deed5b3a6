"""Known-answer tests of the two simulators: bouncing ball (events) and brick (QP time stepping)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from hybridopt.models import ContactModel, HybridModel
from hybridopt.simulation.events import ConstantInput, ScheduledSwitch, SimOptions, simulate_hybrid
from hybridopt.simulation.time_stepping import QPOptions, TimeStepper, simulate_time_stepping

G, E, H0 = 9.81, 0.8, 1.0


def ball() -> HybridModel:
    """One mode, one guard z, flight -> flight with vz -> -e vz."""
    m = HybridModel("ball")
    z, vz = m.state("z"), m.state("vz")
    g, e = m.param("g", G), m.param("e", E)
    m.add_guard("ground", z)
    m.add_mode("flight", {"z": vz, "vz": -g})
    m.add_transition("flight", "flight", guard="ground", jump={"vz": -e * vz})
    return m


def ball_two_modes() -> HybridModel:
    """Rising/falling with an apex guard vz, so the apex states are events."""
    m = HybridModel("ball2")
    z, vz = m.state("z"), m.state("vz")
    g, e = m.param("g", G), m.param("e", E)
    m.add_guard("ground", z)
    m.add_guard("apex", vz)
    m.add_mode("rising", {"z": vz, "vz": -g})
    m.add_mode("falling", {"z": vz, "vz": -g})
    m.add_transition("rising", "falling", guard="apex")
    m.add_transition("falling", "rising", guard="ground", jump={"vz": -e * vz})
    return m


def impact_times(n: int) -> list[float]:
    """t_k = t1 + sum_{j=1}^{k-1} 2 e^j v1 / g for a drop from H0."""
    t1, v1 = math.sqrt(2 * H0 / G), math.sqrt(2 * G * H0)
    return [t1 + sum(2 * E**j * v1 / G for j in range(1, k)) for k in range(1, n + 1)]


def settle_time() -> float:
    """t_inf = t1 + 2 v1 e / (g (1 - e)): the sum of the infinite bounce sequence."""
    t1, v1 = math.sqrt(2 * H0 / G), math.sqrt(2 * G * H0)
    return t1 + 2 * v1 * E / (G * (1 - E))


@pytest.mark.unit
@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_ball_impact_times(method):
    tr = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 3.0,
                         options=SimOptions(method=method, step=1e-2))
    found = [ev.t for ev in tr.events if ev.kind == "guard"][:5]
    assert len(found) == 5
    assert np.max(np.abs(np.array(found) - impact_times(5))) < 1e-8
    # post-impact velocities: vz+ = e^k v1
    v1 = math.sqrt(2 * G * H0)
    post = [tr.x[i + 1, 1] for i in range(len(tr.t) - 1) if tr.t[i] == tr.t[i + 1]][:5]
    assert np.allclose(post, [E**k * v1 for k in range(1, 6)], atol=1e-8)


@pytest.mark.unit
@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_stop_at_event_ends_the_run_at_the_first_switch(method):
    """A phase replay's run (``stop_at_event``) ends at its first impact, at the same time and
    state as the full run's first impact."""
    opts = dict(method=method, step=1e-2, output_times=(3.0,))
    full = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 3.0, options=SimOptions(**opts))
    first = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 3.0,
                            options=SimOptions(**opts, stop_at_event=True))
    assert [e.kind for e in first.events] == ["guard"] and len(full.events) >= 5
    assert first.events[0].t == full.events[0].t == pytest.approx(impact_times(1)[0], abs=1e-8)
    assert first.stopped is None and first.t[-1] == full.events[0].t
    np.testing.assert_array_equal(first.x[-1], full.x[list(full.t).index(full.events[0].t) + 1])


@pytest.mark.unit
def test_ball_apex_heights():
    tr = simulate_hybrid(ball_two_modes().bind(), [H0, 0.0], "falling", 3.0)
    apex = [tr.x[i, 0] for i in range(len(tr.t) - 1)
            if tr.t[i] == tr.t[i + 1] and tr.modes[i] == "rising" and tr.modes[i + 1] == "falling"][:5]
    assert len(apex) == 5
    assert np.max(np.abs(np.array(apex) - [H0 * E ** (2 * k) for k in range(1, 6)])) < 1e-8
    assert tr.mode_sequence[:4] == ["falling", "rising", "falling", "rising"]


@pytest.mark.unit
def test_ball_settles_in_finite_time():
    zeno = 1e-3
    tr = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 6.0, options=SimOptions(zeno_interval=zeno))
    assert tr.stopped is None
    assert tr.settled is not None
    assert tr.events[-1].kind == "settle"
    # settling ends the bounce whose interval fell below zeno; the rest of the infinite sequence
    # lasts less than zeno * e / (1 - e), so t_settle ∈ [t_inf - 4 zeno, t_inf]
    t_inf = settle_time()
    assert t_inf - zeno * E / (1 - E) <= tr.settled <= t_inf
    # at rest on the guard afterwards
    assert np.allclose(tr.x[-1], [0.0, 0.0], atol=1e-12)
    assert tr.t[-1] == pytest.approx(6.0)
    # a finer threshold settles closer to t_inf
    fine = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 6.0, options=SimOptions(zeno_interval=1e-4))
    assert t_inf - 1e-4 * E / (1 - E) <= fine.settled <= t_inf
    assert abs(fine.settled - t_inf) < abs(tr.settled - t_inf)


@pytest.mark.unit
def test_ball_released_from_rest_on_ground_settles_at_once():
    # from the surface an impact counts once penetration exceeds guard_tol (1e-9 m): at
    # t = sqrt(2 guard_tol / g) = 1.4e-5 s, then a few micro-bounces shorter than zeno_interval
    tr = simulate_hybrid(ball().bind(), [0.0, 0.0], "flight", 1.0)
    assert tr.settled is not None and tr.settled < 1e-4
    assert tr.events[0].t == pytest.approx(math.sqrt(2e-9 / G), rel=1e-6)
    assert np.allclose(tr.x[-1], 0.0, atol=1e-12)


def scheduled_model() -> HybridModel:
    """Two modes, a guarded drop (z -> 0) and an unguarded push-off (scheduled only)."""
    m = HybridModel("sched")
    z, vz = m.state("z"), m.state("vz")
    a = m.input("a")
    m.add_guard("ground", z)
    m.add_mode("flight", {"z": vz, "vz": -9.81})
    m.add_mode("stance", {"z": 0, "vz": a}, contact=["ground"])
    m.add_transition("flight", "stance", guard="ground", jump={"vz": 0})
    m.add_transition("stance", "flight")
    return m


@pytest.mark.unit
def test_unguarded_transition_fires_only_when_scheduled():
    b = scheduled_model().bind()
    t_hit = math.sqrt(2 * 0.5 / 9.81)
    plain = simulate_hybrid(b, [0.5, 0.0], "flight", 1.0, inputs=ConstantInput(np.array([2.0])))
    assert [e.target for e in plain.events] == ["stance"]
    assert plain.events[0].t == pytest.approx(t_hit, abs=1e-10)
    # scheduled push-off at 0.5 s with vz = 2 * (0.5 - t_hit) gained in stance
    sched = simulate_hybrid(b, [0.5, 0.0], "flight", 1.0, inputs=ConstantInput(np.array([2.0])),
                            schedule=[ScheduledSwitch(0.5, "stance", "flight")])
    kinds = [(e.source, e.target, e.kind) for e in sched.events]
    assert kinds[:2] == [("flight", "stance", "guard"), ("stance", "flight", "scheduled")]
    assert sched.events[1].t == pytest.approx(0.5, abs=1e-14)
    v_off = 2.0 * (0.5 - t_hit)
    assert sched.events[2].t == pytest.approx(0.5 + 2 * v_off / 9.81, abs=1e-9)


# -- brick by QP time stepping ---------------------------------------------------------------


def brick(mu: float | None = 0.5) -> ContactModel:
    m = ContactModel("brick")
    x, y = m.coordinate("x"), m.coordinate("y")
    m.velocity("vx")
    m.velocity("vy")
    fx = m.input("fx")
    mass, g = m.param("m", 2.0), m.param("g", G)
    m.set_mass([[mass, 0], [0, mass]])
    m.set_forces({"vx": fx, "vy": -mass * g})
    m.add_contact("ground", y, tangent=x if mu is not None else None, friction=mu)
    return m


def backward_euler_stop_distance(v0: float, mu: float, h: float) -> float:
    """vx drops by mu g h per step until it is below mu g h, then stops: d = h Σ (v0 - k a)."""
    a = mu * G * h
    n = math.floor(v0 / a)
    return h * (n * v0 - a * n * (n + 1) / 2)


@pytest.mark.unit
@pytest.mark.parametrize("solver", ["qrqp", "qpoases", "osqp"])
def test_brick_sliding_stop_distance(solver):
    v0, mu, h = 3.0, 0.5, 0.01
    tr = simulate_time_stepping(brick(mu).bind(), [0.0, 0.0], [v0, 0.0], 1.0,
                                options=QPOptions(h=h, solver=solver))
    d = backward_euler_stop_distance(v0, mu, h)
    assert abs(tr.state("x")[-1] - d) < 1e-9
    assert tr.state("vx")[-1] == pytest.approx(0.0, abs=1e-9)
    # the continuous-time answer differs by O(h): the test knows which scheme it checks
    assert abs(d - v0**2 / (2 * mu * G)) > 1e-3
    # at rest or sliding, the normal impulse is m g h per step; friction impulse mu m g h while sliding
    imp_n = tr.extra["ground.normal"][:-1] * h
    assert np.allclose(imp_n, 2.0 * G * h, atol=1e-9)
    imp_t = tr.extra["ground.tangent"][:10] * h
    assert np.allclose(imp_t, -mu * 2.0 * G * h, atol=1e-9)


@pytest.mark.unit
def test_brick_drop_impulse_at_rest_and_contact_event():
    h = 0.01
    tr = simulate_time_stepping(brick().bind(), [0.0, 0.5], [0.0, 0.0], 0.6, options=QPOptions(h=h))
    # free fall by backward Euler: y_n = y0 - g h^2 n (n + 1) / 2 until the step that would cross 0
    n_hit = next(n for n in range(1, 100) if 0.5 - G * h * h * n * (n + 1) / 2 < 0)
    assert [e.t for e in tr.events] == [pytest.approx((n_hit - 1) * h)]
    assert np.all(tr.state("y") >= -1e-12)
    rest = tr.extra["ground.normal"][n_hit + 1:-1] * h
    assert len(rest) > 5
    assert np.allclose(rest, 2.0 * G * h, rtol=0, atol=1e-10)


def kkt_residuals(model: ContactModel, stepper: TimeStepper, q, v, u, res) -> dict[str, float]:
    """The backward-Euler contact step of the contact-implicit NLP, written out as conditions."""
    h = stepper.opt.h
    M, F, _, Jn, Jt = stepper.terms(q, v, u)
    q1, v1 = res.q, res.v
    lam, beta = res.impulse_normal, res.impulse_tangent
    phi1 = np.array(stepper.phi(q1)).ravel()
    momentum = M @ (v1 - v) - h * F - Jn.T @ lam - (Jt.T @ beta if stepper.nf else 0)
    slip = Jt @ v1 if stepper.nf else np.zeros(0)
    mu = stepper.mu
    return {
        "momentum": float(np.max(np.abs(momentum))),
        "position": float(np.max(np.abs(q1 - q - h * v1))),
        "phi >= 0": float(max(0.0, -phi1.min())),
        "lambda >= 0": float(max(0.0, -lam.min())),
        "lambda phi = 0": float(np.max(np.abs(lam * phi1))),
        "|beta| <= mu lambda": float(max(0.0, np.max(np.abs(beta) - mu * lam, initial=0.0))),
        # maximum dissipation: β opposes slip, and |β| = μλ whenever it slips
        "beta . slip <= 0": float(max(0.0, np.max(beta * slip, initial=0.0))),
        "(mu lambda - |beta|) |slip| = 0":
            float(np.max((mu * lam - np.abs(beta)) * np.abs(slip), initial=0.0)),
    }


@pytest.mark.unit
@pytest.mark.parametrize("state", [
    ([0.0, 0.003], [1.5, -0.8]),   # lands within the step while sliding: contact and slip
    ([0.0, 0.0], [0.02, 0.0]),     # sticks: friction below the cone
    ([0.0, 0.2], [1.0, 0.5]),      # free flight: no impulse
])
def test_qp_step_satisfies_contact_implicit_step_conditions(state):
    model = brick(0.5).bind()
    stepper = TimeStepper(model, QPOptions(h=0.01))
    q, v = np.array(state[0]), np.array(state[1])
    u = np.array([0.3])
    res = stepper.step(q, v, u)
    r = kkt_residuals(model, stepper, q, v, u, res)
    assert max(r.values()) < 1e-10, r
    if state[0][1] == 0.003:
        assert res.impulse_normal[0] > 0.01 and abs(res.v[0]) > 0.1  # the case is not trivial
        assert abs(res.impulse_tangent[0]) == pytest.approx(0.5 * res.impulse_normal[0], rel=1e-10)


@pytest.mark.solve
def test_qp_step_matches_complementarity_nlp_step():
    """Same step by Ipopt on the contact-implicit NLP (relaxed λ φ ≤ ε): same v⁺ and λ."""
    model = brick(None).bind()
    stepper = TimeStepper(model, QPOptions(h=0.01))
    q, v, u, h = np.array([0.0, 0.004]), np.array([0.7, -1.1]), np.array([0.0]), 0.01
    res = stepper.step(q, v, u)
    M, F, _, Jn, _ = stepper.terms(q, v, u)
    w = ca.SX.sym("w", 3)  # v⁺ (2), λ
    v1, lam = w[:2], w[2]
    phi1 = stepper.phi(q + h * v1)
    g = ca.vertcat(ca.mtimes(M, v1 - v) - h * F - ca.mtimes(Jn.T, lam), phi1, lam * phi1)
    solver = ca.nlpsol("step", "ipopt", {"x": w, "g": g, "f": 0},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-12,
                        "ipopt.sb": "yes"})
    sol = solver(x0=ca.DM([0.7, 0, 1.0]), lbg=[0, 0, 0, 0], ubg=[0, 0, np.inf, 1e-12],
                 lbx=[-np.inf, -np.inf, 0], ubx=[np.inf] * 3)
    assert solver.stats()["success"], solver.stats()["return_status"]
    wv = np.array(sol["x"]).ravel()
    assert np.allclose(wv[:2], res.v, atol=1e-6)
    assert wv[2] == pytest.approx(res.impulse_normal[0], rel=1e-6)
    assert res.impulse_normal[0] > 0.01
