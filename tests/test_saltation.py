"""Saltation matrices: the bouncing ball's closed form, and finite differences of the event-based flow map."""

import numpy as np
import pytest
from hybridopt.problems import ball, hopper

from hybridopt.control.saltation import SaltationError, plan_switches, saltation_matrix
from hybridopt.simulation.events import ConstantInput, SimOptions, simulate_hybrid

E, G = 0.8, 9.81
# ball states (x, z, vx, vz); (z, vz) is the 2-state ball of the closed form
ZV = [1, 3]


@pytest.fixture(scope="module")
def bouncing():
    return ball.build().bind({"e": E, "g": G})


@pytest.mark.parametrize("vz", [-0.7, -2.5, -6.0, -13.0])
@pytest.mark.unit
def test_ball_saltation_is_the_closed_form(bouncing, vz):
    """Ξ = [[−e, 0], [−(1+e) g / vz⁻, −e]] on (z, vz); the identity on x and vx."""
    Xi = saltation_matrix(bouncing, "flight", "flight", [0.4, 0.0, 1.3, vz])
    closed = np.array([[-E, 0.0], [-(1 + E) * G / vz, -E]])
    assert np.max(np.abs(Xi[np.ix_(ZV, ZV)] - closed)) < 1e-10
    assert np.max(np.abs(Xi[np.ix_([0, 2], [0, 2])] - np.eye(2))) < 1e-10
    assert np.max(np.abs(Xi[np.ix_([0, 2], ZV)])) < 1e-12 and np.max(np.abs(Xi[np.ix_(ZV, [0, 2])])) < 1e-12
    naive = saltation_matrix(bouncing, "flight", "flight", [0.4, 0.0, 1.3, vz], saltation=False)
    assert np.allclose(naive, np.diag([1, 1, 1, -E]), atol=1e-14)


def _flow(model, x0, duration, u=()):
    opts = SimOptions(rtol=1e-12, atol=1e-14, event_tol=1e-14, output_times=[])
    traj = simulate_hybrid(model, x0, "flight", duration, ConstantInput(np.array(u, float)), options=opts)
    return traj, traj.x[-1]


def _free_flight(s):
    """Flow Jacobian of ballistic flight over s seconds: [[1, s], [0, 1]] per axis."""
    M = np.eye(4)
    M[0, 2] = M[1, 3] = s
    return M


@pytest.mark.parametrize("z0, vz0", [(0.5, 0.0), (1.2, 2.0), (0.05, -4.0)])
@pytest.mark.unit
def test_ball_saltation_matches_finite_differences_of_the_flow_across_the_impact(bouncing, z0, vz0):
    """D Φ(t_a → t_b) = M(t_b − t_i) Ξ M(t_i − t_a): central differences of the event-based simulator."""
    x0 = np.array([0.0, z0, 0.7, vz0])
    t_i = (vz0 + np.sqrt(vz0**2 + 2 * G * z0)) / G  # first impact
    T = t_i + 0.1
    traj, _ = _flow(bouncing, x0, T)
    assert len(traj.events) == 1 and traj.events[0].t == pytest.approx(t_i, abs=1e-10)
    h = 1e-5
    J = np.zeros((4, 4))
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        J[:, j] = (_flow(bouncing, x0 + d, T)[1] - _flow(bouncing, x0 - d, T)[1]) / (2 * h)
    vz_minus = vz0 - G * t_i
    Xi = saltation_matrix(bouncing, "flight", "flight", [0.7 * t_i, 0.0, 0.7, vz_minus])
    predicted = _free_flight(T - t_i) @ Xi @ _free_flight(t_i)
    assert np.max(np.abs(J - predicted)) < 1e-6
    naive = _free_flight(T - t_i) @ np.diag([1, 1, 1, -E]) @ _free_flight(t_i)
    assert np.max(np.abs(J - naive)) > 0.1  # the naive jump Jacobian misses the timing term


def _rk4(f, x, u, s, steps=200):
    """x after s seconds of x' = f(x, u) (s < 0: backward), classical RK4."""
    h = s / steps
    for _ in range(steps):
        k1 = np.array(f(x, u)).ravel()
        k2 = np.array(f(x + h / 2 * k1, u)).ravel()
        k3 = np.array(f(x + h / 2 * k2, u)).ravel()
        k4 = np.array(f(x + h * k3, u)).ravel()
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _jacobian(fn, x, eps=1e-6):
    cols = []
    for j in range(len(x)):
        d = np.zeros(len(x))
        d[j] = eps
        cols.append((fn(x + d) - fn(x - d)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.unit
def test_hopper_landing_saltation_matches_finite_differences():
    """A landing with inputs: DΦ = Φ_stance Ξ Φ_flight, Ξ from CasADi, the rest central differences."""
    m = hopper.build().bind()
    u = np.array([40.0, 3.0])
    x_minus = np.array([0.1, 0.9, 0.12, 0.0, 0.8, -1.0, 0.9, -1.5])  # foot reaching the ground
    Xi = saltation_matrix(m, "flight", "stance", x_minus, u, u)
    flight, stance = m.dynamics_function("flight"), m.dynamics_function("stance")
    x_a = _rk4(flight, x_minus, u, -0.02)  # 0.02 s before the landing
    opts = SimOptions(rtol=1e-12, atol=1e-14, event_tol=1e-14, output_times=[])
    traj = simulate_hybrid(m, x_a, "flight", 0.03, ConstantInput(u), options=opts)
    assert [e.target for e in traj.events] == ["stance"]
    assert traj.events[0].t == pytest.approx(0.02, abs=1e-9)
    full = _jacobian(lambda x: simulate_hybrid(m, x, "flight", 0.03, ConstantInput(u),
                                               options=opts).x[-1], x_a)
    pre = _jacobian(lambda x: _rk4(flight, x, u, 0.02), x_a)
    x_plus = np.array(m.jump_function("flight", "stance")(x_minus)).ravel()
    post = _jacobian(lambda x: _rk4(stance, x, u, 0.01), x_plus)
    assert np.max(np.abs(full - post @ Xi @ pre)) < 1e-5
    naive = saltation_matrix(m, "flight", "stance", x_minus, u, u, saltation=False)
    assert np.max(np.abs(full - post @ naive @ pre)) > 1e-2


@pytest.mark.unit
def test_guardless_switch_has_no_timing_correction():
    """Lift-off (unguarded, identity jump) is scheduled: Ξ = D_xg = I."""
    m = hopper.build().bind()
    x = np.array([0.0, 1.0, 0.0, 0.0, 0.3, 0.5, 0.0, 0.0])
    Xi = saltation_matrix(m, "stance", "flight", x, [80.0, 1.0], [-50.0, 0.0])
    assert np.array_equal(Xi, np.eye(8))


@pytest.mark.unit
def test_grazing_impact_is_refused_in_words(bouncing):
    with pytest.raises(SaltationError, match="grazes"):
        saltation_matrix(bouncing, "flight", "flight", [0.0, 0.0, 1.0, 0.0])


@pytest.mark.solve
def test_plan_switches_of_a_solved_ball(bouncing):
    """Every switch of configs/ball.yaml's solution: Ξ at the planned pre-impact state."""
    import hybridopt
    from hybridopt.simulation.plans import Plan

    problem = hybridopt.load("configs/ball.yaml")
    plan = Plan.from_solution(problem.solve(verify=False))
    switches = plan_switches(problem.model, plan.phases)
    assert len(switches) == 2
    e, g = 0.8, 9.81
    for sw in switches:
        vz = sw.x_minus[3]
        assert vz < 0 and sw.guard_rate == pytest.approx(vz)
        assert sw.saltation[3, 1] == pytest.approx(-(1 + e) * g / vz, rel=1e-10)
        assert sw.x_plus[3] == pytest.approx(-e * vz)
