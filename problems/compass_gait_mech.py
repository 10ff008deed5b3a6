"""The compass-gait biped as a mechanical model: two rigid legs joined at the hip, point feet.

Parameters from Goswami, Thuilot & Espiau, "A study of the passive gait of a compass-like
biped robot", IJRR 17(12), 1998 (their Table 1 nominal walker): hip mass m_H = 10 kg, leg mass
m = 5 kg at a = 0.5 m from the foot (b = 0.5 m from the hip), leg length l = a + b = 1 m,
g = 9.81 m/s²; slope angle ``gamma`` (their passive gait: 3° = 0.0524 rad; 0 for level ground).

Floating-base coordinates in the slope's frame (x down the slope, z normal to it, ground z = 0):
hip (xh, zh) and the legs' absolute angles th1, th2 from the slope normal (positive: foot ahead,
in +x). Foot i is at (xh + l sin th_i, zh − l cos th_i), leg i's mass at (xh + b sin th_i,
zh − b cos th_i). Gravity in the slope frame is g (sin γ, −cos γ), so
V = Σ m_k g (z_k cos γ − x_k sin γ). An input u is the hip torque of leg 1 on leg 2
(generalized forces −u on th1, +u on th2).

One mode ``single`` (foot1 stands, friction ``mu``). The step ``single -> single`` is the heel
strike of foot2 with foot1 released, then the leg swap (th1 ↔ th2, w1 ↔ w2). A rigid leg must
scuff the ground mid-swing, so the mode's domain is not foot2's distance but the heel strike's own
guard ``heel`` = th1 + |th2|: it vanishes where the legs are symmetric about the slope normal
with the swing foot ahead (th1 = −th2 < 0), and stays positive through the scuff (th1 = th2)
and at the start of a step (th1 = −th2 > 0).
"""

from __future__ import annotations

import casadi as ca

from hybridopt.models.mechanical import MechanicalModel

U_MAX = 20.0  # N m, the hip torque's bound (configs may narrow it to 0 for the passive walker)


def build() -> MechanicalModel:
    """Return the compass gait with mode ``single`` and the heel-strike step with a leg swap."""
    c = MechanicalModel("compass_gait_mech")
    mH = c.param("mH", 10.0)
    m = c.param("m", 5.0)
    a = c.param("a", 0.5)
    b = c.param("b", 0.5)
    g = c.param("g", 9.81)
    gamma = c.param("gamma", 0.0)
    mu = c.param("mu", 0.8)
    length = a + b
    xh, zh = c.coordinate("xh"), c.coordinate("zh")
    th1, th2 = c.coordinate("th1", (-1.2, 1.2)), c.coordinate("th2", (-1.2, 1.2))
    for n in ("vxh", "vzh", "w1", "w2"):
        c.velocity(n)
    u = c.input("u", (-U_MAX, U_MAX))
    gx, gz = g * ca.sin(gamma), -g * ca.cos(gamma)  # gravity in the slope frame
    masses = [(mH, (xh, zh)), (m, (xh + b * ca.sin(th1), zh - b * ca.cos(th1))),
              (m, (xh + b * ca.sin(th2), zh - b * ca.cos(th2)))]
    V = 0
    for mk, pos in masses:
        c.add_body(mk, pos)
        V = V - mk * (gx * pos[0] + gz * pos[1])
    c.set_potential(V)
    c.set_forces({"w1": -u, "w2": u})
    foot1 = (xh + length * ca.sin(th1), zh - length * ca.cos(th1))
    foot2 = (xh + length * ca.sin(th2), zh - length * ca.cos(th2))
    c.add_contact("foot1", position=foot1, friction=mu)
    c.add_contact("foot2", position=foot2, friction=mu)
    c.add_guard("heel", th1 + ca.fabs(th2))
    c.stabilization = 10.0  # Baumgarte rate of the stance foot [1/s] (see mechanical_modes)
    c.add_mode("single", ["foot1"], domain=["heel"])
    c.add_transition("single", "single", impact=["foot2"], release=["foot1"], guard="heel",
                     relabel={"th1": th2, "th2": th1, "w1": c.v[3], "w2": c.v[2]})
    c.add_point("hip", (xh, zh))
    c.add_point("foot1", foot1)
    c.add_point("foot2", foot2)
    c.add_link("hip", "foot1")
    c.add_link("hip", "foot2")
    return c
