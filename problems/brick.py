"""The course's falling brick: a planar point mass on the ground y = 0 with Coulomb friction.

Coordinates q = (x, y), velocities v = (vx, vy), a horizontal force input fx:

    m v̇ = (fx, −m g) + J_nᵀ λ_n + J_tᵀ λ_t,    φ(q) = y ≥ 0,  tangent x,  |λ_t| ≤ μ λ_n

Defaults: m = 1 kg, g = 9.81 m/s², μ = 0.5, |fx| ≤ 20 N.
"""

from __future__ import annotations

from hybridopt.models import ContactModel, Drawing, DrawingBody

FX_MAX = 20.0


def build() -> ContactModel:
    """Return the brick as a contact model with one contact, ``ground``."""
    b = ContactModel("brick")
    m = b.param("m", 1.0)
    g = b.param("g", 9.81)
    mu = b.param("mu", 0.5)
    x = b.coordinate("x")
    y = b.coordinate("y")
    b.velocity("vx")
    b.velocity("vy")
    fx = b.input("fx", (-FX_MAX, FX_MAX))
    b.set_mass([[m, 0], [0, m]])
    b.set_forces({"vx": fx, "vy": -m * g})
    b.add_contact("ground", distance=y, tangent=x, friction=mu)
    b.drawing = Drawing(bodies=[DrawingBody("brick", "x", "y", 0.05, "C1")], ground=0.0)
    b.label_contact_set(["ground"], "contact")
    b.label_contact_set([], "free")
    return b
