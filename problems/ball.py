"""A planar bouncing ball: free flight, impacts with restitution ``e`` on the ground z = 0.

    flight:  ẋ = vx, ż = vz, v̇x = 0, v̇z = −g;  guard ``ground`` φ = z
    flight → flight on ``ground``: vz⁺ = −e vz⁻ (the other states carry over)

The same model as the inline one of ``configs/ball.yaml``; ``model: ball`` selects this one.
"""

from __future__ import annotations

from hybridopt.models import Drawing, DrawingBody, HybridModel


def build() -> HybridModel:
    """Return the ball: one mode ``flight``, guard ``ground``, impact with restitution."""
    m = HybridModel("ball")
    m.state("x")
    z = m.state("z", (0, None))
    vx = m.state("vx", (-20, 20))
    vz = m.state("vz", (-20, 20))
    g = m.param("g", 9.81)
    e = m.param("e", 0.8)
    m.add_guard("ground", z)
    m.add_mode("flight", {"x": vx, "z": vz, "vx": 0, "vz": -g})
    m.add_transition("flight", "flight", guard="ground", jump={"vz": -e * vz})
    m.drawing = Drawing(bodies=[DrawingBody("ball", "x", "z", radius=0.08, color="C3")], ground=0.0)
    return m
