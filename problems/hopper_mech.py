"""The one-legged hopper of problems/hopper.py, written once as a mechanical model.

Coordinates q = (xb, zb, xf, zf) (body and foot positions, z up), velocities
(vxb, vzb, vxf, vzf); M = diag(m1, m1, m2, m2); V = g (m1 zb + m2 zf). With ℓ the unit vector
from foot to body and ℓ⊥ = (ℓ_z, −ℓ_x), the leg pushes the body with f = F ℓ + τ ℓ⊥ and the
foot with −f (the generalized forces). The foot is a planar point contact ``foot`` at
(xf, zf) with friction μ. Modes are contact sets: ``flight`` (none) and ``stance`` (foot);
flight → stance is the plastic impact of the foot, stance → flight its release. hybridopt
derives what problems/hopper.py writes by hand: the stance dynamics, the ground's push λ
(``foot.normal`` = m2 g + f_z, ``foot.tangent`` = f_x) inside the friction cone, the guard zf
and the jump v_f⁺ = 0. Defaults as problems/hopper.py: m1 = 5, m2 = 1, g = 9.81, μ = 1,
lmin = 0.5, lmax = 1.5, F in [−100, 200], τ in [−50, 50].
"""

from __future__ import annotations

import casadi as ca

from hybridopt.models import Drawing, DrawingBody
from hybridopt.models.mechanical import MechanicalModel

F_BOUNDS = (-100.0, 200.0)  # as problems/hopper.py
TAU_BOUNDS = (-50.0, 50.0)


def build() -> MechanicalModel:
    """Return the hopper as a mechanical model with modes ``flight`` and ``stance``."""
    h = MechanicalModel("hopper_mech")
    m1 = h.param("m1", 5.0)
    m2 = h.param("m2", 1.0)
    g = h.param("g", 9.81)
    lmin = h.param("lmin", 0.5)
    lmax = h.param("lmax", 1.5)
    mu = h.param("mu", 1.0)
    xb, zb, xf, zf = (h.coordinate(n) for n in ("xb", "zb", "xf", "zf"))
    for n in ("vxb", "vzb", "vxf", "vzf"):
        h.velocity(n)
    F = h.input("F", F_BOUNDS)
    tau = h.input("tau", TAU_BOUNDS)
    dx, dz = xb - xf, zb - zf
    length = ca.sqrt(dx**2 + dz**2)
    lx, lz = dx / length, dz / length
    fx, fz = F * lx + tau * lz, F * lz - tau * lx
    h.set_mass([[m1, 0, 0, 0], [0, m1, 0, 0], [0, 0, m2, 0], [0, 0, 0, m2]])
    h.set_potential(g * (m1 * zb + m2 * zf))
    h.set_forces({"vxb": fx, "vzb": fz, "vxf": -fx, "vzf": -fz})
    h.add_contact("foot", position=(xf, zf), friction=mu)
    h.add_mode("flight", [])
    h.add_mode("stance", ["foot"])
    h.add_transition("flight", "stance", impact=["foot"])
    h.add_transition("stance", "flight", release=["foot"])
    h.add_constraint((length - lmin) / (lmax - lmin), lo=0, hi=1, label="lmin <= leg length <= lmax")
    h.drawing = Drawing(bodies=[DrawingBody("body", "xb", "zb", radius=0.10, color="C0"),
                                DrawingBody("foot", "xf", "zf", radius=0.04, color="C3")],
                        links=[("body", "foot")], ground=0.0)
    return h
