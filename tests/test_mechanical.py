"""Mechanical models: derived M, Coriolis, gravity, KKT dynamics and impact maps against closed forms."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hybridopt.problems import compass_gait_mech, hopper_mech

from hybridopt.models import ModelError
from hybridopt.models.mechanical import MechanicalModel
from hybridopt.models.mechanical_modes import contact_model, hybrid_model

pytestmark = pytest.mark.unit

M1, M2, L1, LC1, LC2, I1, I2, G = 1.3, 0.7, 1.1, 0.45, 0.6, 0.08, 0.05, 9.81


def double_pendulum() -> MechanicalModel:
    """Two links hanging from a pin: relative angle q2; bodies given by mass, position, angle."""
    d = MechanicalModel("double_pendulum")
    q1, q2 = d.coordinate("q1"), d.coordinate("q2")
    d.velocity("w1")
    d.velocity("w2")
    c1 = (LC1 * ca.sin(q1), -LC1 * ca.cos(q1))
    c2 = (L1 * ca.sin(q1) + LC2 * ca.sin(q1 + q2), -L1 * ca.cos(q1) - LC2 * ca.cos(q1 + q2))
    d.add_body(M1, c1, inertia=I1, angle=q1, gravity=G)
    d.add_body(M2, c2, inertia=I2, angle=q1 + q2, gravity=G)
    return d


def textbook(q, w):
    """Spong, Hutchinson & Vidyasagar, Robot Modeling and Control (2006), §7.3 two-link arm,
    with angles from the downward vertical (so gravity terms carry sin instead of cos)."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    d11 = M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I1 + I2
    d12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    d22 = M2 * LC2**2 + I2
    h = -M2 * L1 * LC2 * s2
    C = np.array([[h * w[1], h * (w[0] + w[1])], [-h * w[0], 0.0]])
    g1 = (M1 * LC1 + M2 * L1) * G * math.sin(q[0]) + M2 * LC2 * G * math.sin(q[0] + q[1])
    g2 = M2 * LC2 * G * math.sin(q[0] + q[1])
    return np.array([[d11, d12], [d12, d22]]), C, np.array([g1, g2])


def test_double_pendulum_mass_coriolis_gravity_match_the_textbook():
    d = double_pendulum()
    fn = ca.Function("f", [d.q, d.v], [d.mass_matrix(), d.coriolis_matrix(), d.gravity(),
                                       d.coriolis_vector()])
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, w = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
        M, C, g, Cv = (np.asarray(a, float) for a in fn(q, w))
        Mt, Ct, gt = textbook(q, w)
        assert np.max(np.abs(M - Mt)) < 1e-10
        assert np.max(np.abs(C - Ct)) < 1e-10
        assert np.max(np.abs(g.ravel() - gt)) < 1e-10
        assert np.max(np.abs(Cv.ravel() - Ct @ w)) < 1e-10  # the dynamics' C q̇ is the same
        Mdot = np.asarray(ca.Function("md", [d.q, d.v], [ca.jtimes(d.mass_matrix(), d.q, d.v)])(q, w))
        N = Mdot - 2 * C  # the Christoffel form makes Ṁ − 2C skew-symmetric
        assert np.max(np.abs(N + N.T)) < 1e-10


def test_free_double_pendulum_conserves_energy():
    d = double_pendulum()
    d.add_mode("free", [])
    hm = hybrid_model(d)
    f = hm.dynamics_function("free")
    x = ca.SX.sym("x", 4)
    sim = ca.integrator("sim", "cvodes", {"x": x, "ode": f(x, ca.SX(0, 1))}, 0.0, 3.0,
                        {"abstol": 1e-12, "reltol": 1e-12})
    E = ca.Function("E", [d.x], [d.energy()])
    x0 = np.array([2.0, -1.0, 0.5, 3.0])
    xT = np.asarray(sim(x0=x0)["xf"], float).ravel()
    assert abs(float(E(xT)) - float(E(x0))) < 1e-8 * abs(float(E(x0)))
    assert np.max(np.abs(xT - x0)) > 0.1  # it moved


def test_kinetic_energy_must_be_quadratic_and_mass_symmetric():
    d = MechanicalModel()
    q = d.coordinate("q")
    v = d.velocity("v")
    with pytest.raises(ModelError, match="not quadratic"):
        d.set_kinetic(v**4 + q)
    e = MechanicalModel()
    a, b = e.coordinate("a"), e.coordinate("b")
    e.velocity("va")
    e.velocity("vb")
    with pytest.raises(ModelError, match="not symmetric"):
        e.set_mass([[1, ca.cos(a)], [ca.sin(b), 1]])


@pytest.mark.parametrize("e", [0.0, 0.3, 0.8, 1.0])
def test_point_mass_impact_reverses_normal_velocity_times_e(e):
    p = MechanicalModel("ball")
    x, z = p.coordinate("x"), p.coordinate("z")
    p.velocity("vx")
    p.velocity("vz")
    p.set_mass([[2.0, 0], [0, 2.0]])
    p.add_contact("ground", position=(x, z), friction=0.5)
    p.add_mode("flight", [])
    p.add_mode("rest", ["ground"])
    target = "flight" if e else "rest"  # a plastic impact ends in contact, a bounce leaves it
    p.add_transition("flight", target, impact=["ground"], restitution=e)
    g = hybrid_model(p.bind()).jump_function("flight", target)
    for vx, vz in ((1.5, -3.0), (-0.2, -7.25), (0.0, -1e-3)):
        out = np.asarray(g([0.3, 0.0, vx, vz]), float).ravel()
        assert out[3] == pytest.approx(-e * vz, rel=1e-15, abs=1e-15)
        assert out[0] == 0.3 and out[1] == 0.0
        # a bounce takes no tangential impulse; a plastic impact with friction sticks
        assert out[2] == (vx if e else 0.0)


def compass_closed_form(mH, m, b, length, xpre):
    """Post-impact (vxh, vzh, w1, w2) of the compass gait from conservation of angular momentum:
    the whole walker's about the new stance foot (foot2), and the trailing leg's (leg 1) about
    the hip. Written from the physics of point masses, not from the model."""
    xh, zh, th1, th2, vxh, vzh, w1, w2 = xpre
    rh = np.array([xh, zh])
    e = lambda th: np.array([math.sin(th), -math.cos(th)])  # noqa: E731  foot direction
    de = lambda th: np.array([math.cos(th), math.sin(th)])  # noqa: E731  d e / d th
    r1, r2 = rh + b * e(th1), rh + b * e(th2)
    P = rh + length * e(th2)
    cross = lambda r, v: r[0] * v[1] - r[1] * v[0]  # noqa: E731
    vh = np.array([vxh, vzh])
    v1, v2 = vh + b * w1 * de(th1), vh + b * w2 * de(th2)

    def momenta(vh, v1, v2):
        total = mH * cross(rh - P, vh) + m * cross(r1 - P, v1) + m * cross(r2 - P, v2)
        return np.array([total, m * cross(r1 - rh, v1)])

    pre = momenta(vh, v1, v2)

    def post(w):  # foot2 pinned: the hip turns about it
        vhp = -length * w[1] * de(th2)
        return vhp, vhp + b * w[0] * de(th1), vhp + b * w[1] * de(th2)

    A = np.column_stack([momenta(*post(col)) for col in np.eye(2)])
    w = np.linalg.solve(A, pre)
    vhp = post(w)[0]
    return np.array([vhp[0], vhp[1], w[0], w[1]])


def test_compass_gait_heel_strike_is_the_angular_momentum_map():
    mech = compass_gait_mech.build().bind()
    imp = mech.impact(["foot2"])
    fn = ca.Function("imp", [mech.x], [imp.v_plus])
    p = mech.param_values
    length = p["a"] + p["b"]
    rng = np.random.default_rng(7)
    for _ in range(25):
        alpha = rng.uniform(0.05, 0.5)
        th1, th2 = -alpha, alpha  # heel strike: stance foot behind, swing foot ahead
        w1, w2 = rng.uniform(-3, 3, 2)
        xh, zh = rng.uniform(-1, 1), length * math.cos(th1)
        vh = -length * w1 * np.array([math.cos(th1), math.sin(th1)])  # foot1 still
        xpre = np.array([xh, zh, th1, th2, vh[0], vh[1], w1, w2])
        got = np.asarray(fn(xpre), float).ravel()
        want = compass_closed_form(p["mH"], p["m"], p["b"], length, xpre)
        assert np.max(np.abs(got - want)) < 1e-10


def test_compass_gait_jump_swaps_legs_and_leaves_the_new_stance_foot_still():
    hm = hybrid_model(compass_gait_mech.build().bind())
    g = hm.jump_function("single", "single")
    xpre = np.array([0.2, math.cos(0.3), -0.3, 0.3, -1.0 * math.cos(0.3), 1.0 * math.sin(0.3), 1.0, 0.4])
    xpre[4:6] = -1.0 * np.array([math.cos(-0.3), math.sin(-0.3)]) * xpre[6]
    xp = np.asarray(g(xpre), float).ravel()
    assert xp[2] == xpre[3] and xp[3] == xpre[2]  # legs swapped
    foot1 = ca.Function("v", [hm.x], [ca.jtimes(ca.vertcat(*compass_feet(hm)), hm.x[:4], hm.x[4:])])
    assert np.max(np.abs(np.asarray(foot1(xp), float))) < 1e-12


def compass_feet(hm):
    xh, zh, th1 = hm.x[0], hm.x[1], hm.x[2]
    return [xh + ca.sin(th1), zh - ca.cos(th1)]


def test_kkt_forces_of_a_standing_hopper_carry_its_weight():
    mech = hopper_mech.build().bind()
    hm = hybrid_model(mech)
    y = hm.output_function("stance")
    f = hm.dynamics_function("stance")
    x = np.array([0.0, 1.0, 0.0, 0.0, 0, 0, 0, 0])
    u = np.array([5.0 * 9.81, 0.0])
    lam = np.asarray(y(x, u), float).ravel()
    names = list(hm.outputs)
    assert lam[names.index("foot.normal")] == pytest.approx(6.0 * 9.81, abs=1e-12)
    assert lam[names.index("foot.tangent")] == pytest.approx(0.0, abs=1e-12)
    assert np.max(np.abs(np.asarray(f(x, u), float))) < 1e-12  # it stands still


def test_transition_contact_sets_are_checked():
    mech = hopper_mech.build()
    with pytest.raises(ModelError, match="active contacts"):
        mech.add_transition("flight", "flight", release=[], impact=["foot"])
    with pytest.raises(ModelError, match="unknown contact"):
        mech.add_transition("stance", "stance", impact=["hand"])
    with pytest.raises(ModelError, match="already active"):
        mech.add_transition("stance", "stance", impact=["foot"])


def test_contact_model_export_has_the_same_dynamics_when_free():
    mech = hopper_mech.build().bind()
    cm = contact_model(mech)
    hm = hybrid_model(mech)
    rng = np.random.default_rng(3)
    fx = ca.Function("fx", [cm.x, cm.u], [ca.solve(cm.mass, cm.forces)])
    for _ in range(5):
        x, u = rng.uniform(-1, 1, 8) + np.array([0, 2, 0, 0, 0, 0, 0, 0]), rng.uniform(-9, 9, 2)
        a = np.asarray(hm.dynamics_function("flight")(x, u), float).ravel()[4:]
        assert np.max(np.abs(np.asarray(fx(x, u), float).ravel() - a)) < 1e-12


def test_a_release_needs_the_foot_to_accelerate_away_in_closed_form():
    """SLIP stance -> flight: the released foot (at rest on the ground) leaves only if the flight
    dynamics lift it, z̈f = −f_z/mf − g ≥ 0 with the leg force f = (k(l0 − l) − c l̇ + Fa) ℓ + τ ℓ⊥;
    an impact that also releases (the compass gait's strike) gives the foot its velocity instead."""
    from hybridopt.problems import slip_mech

    from hybridopt.transcription.mechanical import leaving_function

    hm = hybrid_model(slip_mech.build().bind())
    fn = leaving_function(hm, "stance", "flight")
    mf, k, c, l0, g = 8.0, 16000.0, 200.0, 1.0, 9.81  # the body mass does not enter
    for xb, zb, vxb, vzb, Fa, tau in [(0.2, 0.9, 3.0, 1.0, 0.0, 0.0), (0.3, 0.95, 2.5, 1.8, -900.0, 150.0),
                                      (-0.1, 0.97, 3.5, -0.4, 400.0, -300.0)]:
        x = np.array([xb, zb, 0.0, 0.0, vxb, vzb, 0.0, 0.0])  # foot at rest on the ground
        length = math.hypot(xb, zb)
        lx, lz = xb / length, zb / length
        ldot = lx * vxb + lz * vzb
        F = k * (l0 - length) - c * ldot + Fa
        fz = F * lz - tau * lx
        assert float(fn(x, [Fa, tau])) == pytest.approx(-fz / mf - g, rel=1e-12, abs=1e-9)
    walker = hybrid_model(compass_gait_mech.build().bind())
    assert all(t.leaving is None for t in walker.transitions.values())  # impacts that release
