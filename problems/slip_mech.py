"""A spring-loaded inverted pendulum (SLIP) runner as a mechanical model.

A body of mass m at (xb, zb) and a foot of mass mf at (xf, zf) joined by a leg that is a
linear spring with a damper: with length l = |r_b − r_f|, unit vector ℓ from foot to body and
ℓ⊥ = (ℓ_z, −ℓ_x), the leg pushes the body with f = (k (l0 − l) − c l̇ + Fa) ℓ + τ ℓ⊥ and the
foot with −f. The spring and damper are generalized forces of the model, not inputs; the
inputs are a leg thrust Fa (in series with the spring) and a leg-swing torque-like force τ.
The foot is a planar point contact ``foot`` at (xf, zf) with friction μ; modes ``flight``
(no contact) and ``stance`` (foot); flight → stance is the foot's plastic impact, stance →
flight its release.

Numbers (this model's choices, in the range of human running SLIP fits such as Blickhan,
"The spring-mass model for running and hopping", J. Biomech. 22, 1989: m = 80 kg,
l0 = 1 m, k of order 20 kN/m): m = 80 kg, mf = 8 kg (a lumped leg), k = 16 kN/m,
c = 200 N s/m, l0 = 1 m, g = 9.81 m/s², μ = 1; |Fa| ≤ 1000 N, |τ| ≤ 300 N.
"""

from __future__ import annotations

import casadi as ca

from hybridopt.models import Drawing, DrawingBody
from hybridopt.models.mechanical import MechanicalModel


def build() -> MechanicalModel:
    """Return the SLIP runner with modes ``flight`` and ``stance``."""
    s = MechanicalModel("slip_mech")
    m, mf = s.param("m", 80.0), s.param("mf", 8.0)
    k, c, l0 = s.param("k", 16000.0), s.param("c", 200.0), s.param("l0", 1.0)
    g, mu = s.param("g", 9.81), s.param("mu", 1.0)
    xb, zb, xf, zf = (s.coordinate(n) for n in ("xb", "zb", "xf", "zf"))
    vxb, vzb, vxf, vzf = (s.velocity(n) for n in ("vxb", "vzb", "vxf", "vzf"))
    Fa = s.input("Fa", (-1000.0, 1000.0))
    tau = s.input("tau", (-300.0, 300.0))
    dx, dz = xb - xf, zb - zf
    length = ca.sqrt(dx**2 + dz**2)
    lx, lz = dx / length, dz / length
    ldot = lx * (vxb - vxf) + lz * (vzb - vzf)
    F = k * (l0 - length) - c * ldot + Fa
    fx, fz = F * lx + tau * lz, F * lz - tau * lx
    s.set_mass([[m, 0, 0, 0], [0, m, 0, 0], [0, 0, mf, 0], [0, 0, 0, mf]])
    s.set_potential(g * (m * zb + mf * zf))
    s.set_forces({"vxb": fx, "vzb": fz, "vxf": -fx, "vzf": -fz})
    s.add_contact("foot", position=(xf, zf), friction=mu)
    s.add_mode("flight", [])
    s.add_mode("stance", ["foot"])
    s.add_transition("flight", "stance", impact=["foot"])
    s.add_transition("stance", "flight", release=["foot"])
    s.add_constraint(length, lo=0.5, hi=1.2, label="0.5 <= leg length <= 1.2")
    s.drawing = Drawing(bodies=[DrawingBody("body", "xb", "zb", radius=0.12, color="C0"),
                                DrawingBody("foot", "xf", "zf", radius=0.05, color="C3")],
                        links=[("body", "foot")], ground=0.0)
    return s
