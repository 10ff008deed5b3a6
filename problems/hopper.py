"""The planar one-legged hopper of the optimal-control course: a body and a foot on a massless leg.

State x = (r_b, r_f, v_b, v_f) = (xb, zb, xf, zf, vxb, vzb, vxf, vzf), z up, ground at z = 0.
Inputs u = (F, τ): with ℓ = (r_b − r_f)/l the unit vector from foot to body, l = |r_b − r_f|,
and ℓ⊥ = (ℓ_z, −ℓ_x), the leg pushes the body with f = F ℓ + τ ℓ⊥ and the foot with −f.

    flight:  v̇_b = f/m1 − g ẑ,   v̇_f = −f/m2 − g ẑ
    stance:  v̇_b = f/m1 − g ẑ,   v̇_f = 0            (the foot is planted)

Guard ``foot`` φ = zf. flight → stance on ``foot`` zeroes the foot velocity (inelastic impact);
stance → flight is the identity. In stance the ground holds the foot still, so it pushes with
R = m2 g ẑ + f; the model asks R_z ≥ 0 and |R_x| ≤ μ R_z there, and lmin ≤ l ≤ lmax always.

Nothing here repeats what the dynamics, jump map and contact set already imply (zf = 0 and
v_f = 0 through stance): redundant equalities would make Ipopt's KKT matrix singular. After a
landing the jump zeroes v_f and stance keeps it; a sequence that *starts* in stance has no jump
before it, so its problem file must fix ``vxf: 0, vzf: 0`` under ``initial`` (else the contact
set pins zf but the foot may slide at a constant vxf).
"""

from __future__ import annotations

import casadi as ca

from hybridopt.models import Drawing, DrawingBody, HybridModel

STATES = ("xb", "zb", "xf", "zf", "vxb", "vzb", "vxf", "vzf")
INPUTS = ("F", "tau")
F_BOUNDS = (-100.0, 200.0)  # midpoint 50 N ≈ the body's weight m1 g, the linear guess's input
TAU_BOUNDS = (-50.0, 50.0)


def leg(x: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Return the leg length l and the unit vector (ℓ_x, ℓ_z) from foot to body."""
    dx, dz = x[0] - x[2], x[1] - x[3]
    length = ca.sqrt(dx**2 + dz**2)
    return length, dx / length, dz / length


def leg_force(x: ca.SX, u: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Return the force f = F ℓ + τ ℓ⊥ the leg exerts on the body (the foot feels −f)."""
    _, lx, lz = leg(x)
    F, tau = u[0], u[1]
    return F * lx + tau * lz, F * lz - tau * lx


def build() -> HybridModel:
    """Return the hopper: modes ``flight`` and ``stance``, guard ``foot``, leg and cone constraints."""
    m = HybridModel("hopper")
    m1 = m.param("m1", 5.0)
    m2 = m.param("m2", 1.0)
    g = m.param("g", 9.81)
    lmin = m.param("lmin", 0.5)
    lmax = m.param("lmax", 1.5)
    mu = m.param("mu", 1.0)

    x = ca.vertcat(*[m.state(n) for n in STATES])
    u = ca.vertcat(m.input("F", F_BOUNDS), m.input("tau", TAU_BOUNDS))
    vb, vf = x[4:6], x[6:8]
    fx, fz = leg_force(x, u)

    body_acc = ca.vertcat(fx / m1, fz / m1 - g)
    m.add_mode("flight", ca.vertcat(vb, vf, body_acc, -fx / m2, -fz / m2 - g))
    m.add_guard("foot", x[3])
    m.add_mode("stance", ca.vertcat(vb, vf, body_acc, 0, 0), contact=("foot",))
    m.add_transition("flight", "stance", guard="foot", jump={"vxf": 0, "vzf": 0})
    m.add_transition("stance", "flight")

    length, _, _ = leg(x)
    # one two-sided row, lmin <= l <= lmax, normalized so its bounds are the numbers 0 and 1
    m.add_constraint((length - lmin) / (lmax - lmin), lo=0, hi=1, label="lmin <= leg length <= lmax")
    rx, rz = fx, m2 * g + fz  # the ground's push on the planted foot
    m.add_constraint(rz, lo=0, modes=("stance",), label="normal force >= 0")
    m.add_constraint(mu * rz - rx, lo=0, modes=("stance",), label="friction cone (+x)")
    m.add_constraint(mu * rz + rx, lo=0, modes=("stance",), label="friction cone (-x)")

    m.drawing = Drawing(
        bodies=[DrawingBody("body", "xb", "zb", radius=0.10, color="C0"),
                DrawingBody("foot", "xf", "zf", radius=0.04, color="C3")],
        links=[("body", "foot")],
        ground=0.0,
    )
    return m
