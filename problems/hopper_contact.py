"""The course's one-legged hopper as a contact model: a body and a foot joined by a leg.

Coordinates q = (xb, zb, xf, zf) (body and foot positions), velocities (vxb, vzb, vxf, vzf).
With ℓ = (r_b − r_f)/|r_b − r_f| the leg's unit vector from foot to body and ℓ⊥ = (ℓ_z, −ℓ_x),
the inputs act as the hybrid hopper's: F along the leg (positive pushes the body away from
the foot) and tau across it; the body feels F ℓ + tau ℓ⊥, the foot the opposite:

    m1 v̇_b = F ℓ + tau ℓ⊥ − m1 g ẑ,    m2 v̇_f = −(F ℓ + tau ℓ⊥) − m2 g ẑ + J_footᵀ λ

The foot touches the ground z = 0 (contact ``foot``: distance zf, tangent xf, friction mu);
the leg length stays in [lmin, lmax]. Defaults as problems/hopper.py: m1 = 5, m2 = 1,
g = 9.81, mu = 1, lmin = 0.5, lmax = 1.5, F in [−100, 200], tau in [−50, 50].
"""

from __future__ import annotations

import casadi as ca

from hybridopt.models import ContactModel, Drawing, DrawingBody

F_BOUNDS = (-100.0, 200.0)  # as problems/hopper.py
TAU_BOUNDS = (-50.0, 50.0)


def build() -> ContactModel:
    """Return the hopper with one contact, ``foot``, labelled stance/flight in the schedule."""
    h = ContactModel("hopper_contact")
    m1 = h.param("m1", 5.0)
    m2 = h.param("m2", 1.0)
    g = h.param("g", 9.81)
    mu = h.param("mu", 1.0)
    lmin = h.param("lmin", 0.5)
    lmax = h.param("lmax", 1.5)
    xb = h.coordinate("xb")
    zb = h.coordinate("zb", (0.0, None))
    xf = h.coordinate("xf")
    zf = h.coordinate("zf")
    for n in ("vxb", "vzb", "vxf", "vzf"):
        h.velocity(n)
    F = h.input("F", F_BOUNDS)
    tau = h.input("tau", TAU_BOUNDS)
    dx, dz = xb - xf, zb - zf
    length = ca.sqrt(dx**2 + dz**2)
    lx, lz = dx / length, dz / length
    fx = F * lx + tau * lz
    fz = F * lz - tau * lx
    h.set_mass([[m1, 0, 0, 0], [0, m1, 0, 0], [0, 0, m2, 0], [0, 0, 0, m2]])
    h.set_forces({"vxb": fx, "vzb": fz - m1 * g, "vxf": -fx, "vzf": -fz - m2 * g})
    h.add_contact("foot", distance=zf, tangent=xf, friction=mu)
    h.add_constraint(length - lmin, 0.0, label="leg length >= lmin")
    h.add_constraint(lmax - length, 0.0, label="leg length <= lmax")
    h.drawing = Drawing(bodies=[DrawingBody("body", "xb", "zb", 0.1, "C0"),
                                DrawingBody("foot", "xf", "zf", 0.05, "C3")],
                        links=[("body", "foot")], ground=0.0)
    h.label_contact_set(["foot"], "stance")
    h.label_contact_set([], "flight")
    return h
