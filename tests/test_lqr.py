"""LQR and TVLQR, reduced Jacobians on quaternion states, hover of the 3D quadrotor."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from hybridopt.control import lqr
from hybridopt.control import quaternion as qt

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]


def load_quadrotor():
    spec = importlib.util.spec_from_file_location("quadrotor_model", ROOT / "problems" / "quadrotor.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.build().bind()


@pytest.fixture(scope="module")
def quad():
    model = load_quadrotor()
    f = model.dynamics_function("flight")
    layout = lqr.StateLayout.from_model(model)
    lin = lqr.Linearization.of(f, layout, dt=0.01)
    xh = np.zeros(13)
    xh[2], xh[3] = 1.0, 1.0
    uh = lqr.equilibrium_input(f, xh, np.ones(4))
    return model, f, lin, xh, uh


# -- Riccati solutions ---------------------------------------------------------------------------


def test_scalar_dare_closed_form():
    """a=1.2, b=1, q=1, r=1: P² - 1.44 P - 1 = 0, so P = (1.44 + √6.0736)/2."""
    P = lqr.dare(np.array([[1.2]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]))
    assert P[0, 0] == pytest.approx((1.44 + np.sqrt(6.0736)) / 2, rel=1e-12)
    K, _ = lqr.dlqr(np.array([[1.2]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]))
    assert K[0, 0] == pytest.approx(1.2 * P[0, 0] / (1 + P[0, 0]), rel=1e-12)


def test_double_integrator_dare_satisfies_riccati_and_tvlqr_converges_to_it():
    dt = 0.1
    A = np.array([[1, dt], [0, 1]])
    B = np.array([[dt**2 / 2], [dt]])
    Q, R = np.diag([1.0, 0.5]), np.array([[0.2]])
    K, P = lqr.dlqr(A, B, Q, R)
    residual = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) - P
    assert np.abs(residual).max() < 1e-10
    assert np.abs(np.linalg.eigvals(A - B @ K)).max() < 1
    Ks, Ps = lqr.tvlqr([A] * 400, [B] * 400, Q, R, np.zeros((2, 2)))
    assert np.allclose(Ks[0], K, rtol=1e-8)
    assert np.allclose(Ks[-1], 0)  # last step with zero terminal cost: no feedback


def test_stable_uncontrollable_mode_is_accepted_unstable_refused():
    B = np.array([[0.0], [1.0]])
    K, _ = lqr.dlqr(np.diag([0.5, 1.1]), B, np.eye(2), np.eye(1))
    assert K[0, 0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(lqr.LQRError, match="not stable"):
        lqr.dlqr(np.diag([1.1, 0.5]), B, np.eye(2), np.eye(1))


def test_undetectable_pair_refused():
    with pytest.raises(lqr.LQRError, match="not detectable"):
        lqr.dlqr(np.diag([1.1, 0.5]), np.eye(2), np.diag([0.0, 1.0]), np.eye(2))


# -- the quaternion state ------------------------------------------------------------------------


def test_layout_of_quadrotor(quad):
    _, _, lin, xh, _ = quad
    lay = lin.layout
    assert lay.nx == 13 and lay.nr == 12
    assert lay.reduced_names[3:6] == ("attitude.x", "attitude.y", "attitude.z")
    x = xh.copy()
    x[3:7] = qt.from_euler(0.3, -0.2, 1.0)
    assert np.allclose(lay.E_left(x) @ lay.E(x), np.eye(12))
    dx = np.linspace(-0.2, 0.3, 12)
    assert np.allclose(lay.error(lay.retract(x, dx), x), dx)
    with pytest.raises(lqr.LQRError, match="unknown state .qw."):
        lay.weights({"qw": 1.0})


def test_hover_controllability_naive_vs_reduced(quad):
    """Naive 13-state hover linearization: rank 12, not 13.

    q̇ = ½ L(q) H ω is tangent to the unit sphere, so qᵀδq is frozen (eigenvalue 1) and no input
    reaches it: at q = [1, 0, 0, 0] the unreachable direction is exactly δqw. The other 12
    directions (3 attitude, 9 of position/velocity/rate) are all reachable. The reduced system
    has 12 states and rank 12: fully controllable.
    """
    _, _, lin, xh, uh = quad
    A, B = lin.naive(xh, uh)
    assert A.shape == (13, 13)
    assert np.linalg.matrix_rank(lqr.controllability_matrix(A, B)) == 12
    assert lqr.controllability_rank(A, B) == 12
    V = lqr.controllable_subspace(A, B)
    qw_dir = np.eye(13)[3]
    assert np.linalg.norm(V.T @ qw_dir) < 1e-12  # δqw is orthogonal to everything reachable
    Ar, Br = lin.reduced(xh, uh, xnext=xh)
    assert Ar.shape == (12, 12)
    assert np.linalg.matrix_rank(lqr.controllability_matrix(Ar, Br)) == 12
    assert lqr.controllability_rank(Ar, Br) == 12


def test_naive_lqr_is_refused_with_an_explanation(quad):
    model, f, _, xh, uh = quad
    naive = lqr.Linearization.of(f, lqr.StateLayout(tuple(model.state_names)), dt=0.01)
    with pytest.raises(lqr.LQRError) as err:
        lqr.lqr_about(naive, xh, uh, 1.0, 0.1 * np.eye(4))
    msg = str(err.value)
    assert "12 of its 13" in msg and "quaternion" in msg and "qw" in msg
    A, B = naive.naive(xh, uh)
    with pytest.raises(lqr.LQRError, match="norm direction"):
        lqr.dlqr(A, B, np.eye(13), np.eye(4))


def test_reduced_jacobians_match_finite_differences_off_hover(quad):
    """Ã = d/dδ φ-error(F(x̄ ⊕ δ, ū), F(x̄, ū)) at δ = 0, by central differences."""
    _, _, lin, _, _ = quad
    lay = lin.layout
    xbar = np.concatenate([[0.3, -0.2, 1.5], qt.from_euler(0.4, -0.3, 2.0),
                           [1.0, -0.5, 0.3], [0.8, -1.2, 0.6]])
    ubar = np.array([1.0, 1.6, 0.9, 1.4])
    step = lambda x, u: np.array(lin.step(x, u)).ravel()  # noqa: E731
    xnext = step(xbar, ubar)
    Ar, Br = lin.reduced(xbar, ubar, xnext)
    h = 1e-6
    A_fd = np.zeros((12, 12))
    for j in range(12):
        d = np.zeros(12)
        d[j] = h
        A_fd[:, j] = (lay.error(step(lay.retract(xbar, d), ubar), xnext)
                      - lay.error(step(lay.retract(xbar, -d), ubar), xnext)) / (2 * h)
    B_fd = np.zeros((12, 4))
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        B_fd[:, j] = (lay.error(step(xbar, ubar + d), xnext)
                      - lay.error(step(xbar, ubar - d), xnext)) / (2 * h)
    assert np.abs(Ar - A_fd).max() < 1e-7
    assert np.abs(Br - B_fd).max() < 1e-7
    # the same holds for the axis-angle map, whose E carries ½ G and E⁺ carries 2 Gᵀ
    lay_aa = lqr.StateLayout(lay.names, lay.quaternions, "axis-angle")
    Aa, _ = lay_aa.reduce(*lin.naive(xbar, ubar), xbar, xnext)
    d = np.zeros(12)
    d[4] = h
    col = (lay_aa.error(step(lay_aa.retract(xbar, d), ubar), xnext)
           - lay_aa.error(step(lay_aa.retract(xbar, -d), ubar), xnext)) / (2 * h)
    assert np.abs(Aa[:, 4] - col).max() < 1e-7


def test_hover_lqr_recovers_from_large_tilt_and_offset(quad):
    """30° roll, 20° pitch, 0.5 m offset: within 5 s, < 1 cm and < 0.5°."""
    model, f, lin, xh, uh = quad
    ctrl = lqr.lqr_about(lin, xh, uh, {"x": 10, "y": 10, "z": 10, "attitude": 10}, 0.1 * np.eye(4))
    sim = lqr.rk4_step(f, lin.dt, substeps=10)
    x = xh.copy()
    x[0] += 0.5
    x[3:7] = qt.from_euler(np.radians(30), np.radians(20), 0.0)
    lo, hi = np.array([model.input_bounds[n] for n in model.input_names]).T
    for k in range(500):
        x = np.array(sim(x, np.clip(ctrl(k * lin.dt, x), lo, hi))).ravel()
    assert np.linalg.norm(x[:3] - xh[:3]) < 0.01
    assert np.degrees(qt.angle(x[3:7], xh[3:7])) < 0.5
    assert np.linalg.norm(x[7:]) < 0.01


def test_two_quaternion_layout_two_free_bodies():
    """Two rigid bodies with torque inputs: 14 states, 2 frozen norm directions, 12 reduced."""
    import casadi as ca

    x, u = ca.SX.sym("x", 14), ca.SX.sym("u", 6)
    q1, w1, q2, w2 = x[0:4], x[4:7], x[7:11], x[11:14]
    j = ca.DM([1.0, 2.0, 3.0])
    f = ca.Function("f", [x, u], [ca.vertcat(qt.kinematics(q1, w1), (u[0:3] - ca.cross(w1, j * w1)) / j,
                                             qt.kinematics(q2, w2), u[3:6])])
    names = ("a0", "a1", "a2", "a3", "p", "q", "r", "b0", "b1", "b2", "b3", "s", "t", "v")
    layout = lqr.StateLayout(names, {"A": names[0:4], "B": names[7:11]})
    assert layout.nr == 12
    assert layout.reduced_names[:3] == ("A.x", "A.y", "A.z")
    assert layout.reduced_names[6:9] == ("B.x", "B.y", "B.z")
    lin = lqr.Linearization.of(f, layout, dt=0.05)
    xbar = np.concatenate([qt.from_euler(0.2, 0.1, -0.4), np.zeros(3),
                           qt.from_euler(-1.0, 0.3, 2.0), np.zeros(3)])
    A, B = lin.naive(xbar, np.zeros(6))
    assert lqr.controllability_rank(A, B) == 12  # 14 - 2 norm directions
    ctrl = lqr.lqr_about(lin, xbar, np.zeros(6), {"A": 100, "B": 100}, 0.1 * np.eye(6))
    x = xbar.copy()
    x[0:4] = qt.retract(xbar[0:4], [0.3, -0.2, 0.1])
    x[7:11] = qt.retract(xbar[7:11], [-0.4, 0.1, 0.2])
    for k in range(200):
        x = np.array(lin.step(x, ctrl(k * lin.dt, x))).ravel()
    assert qt.angle(x[0:4], xbar[0:4]) < 1e-4 and qt.angle(x[7:11], xbar[7:11]) < 1e-4
