"""A five-link planar biped (torso, two femurs, two tibias; point feet) as a mechanical model.

Link numbers: RABBIT as tabulated by Westervelt, Grizzle & Koditschek, "Hybrid zero dynamics
of planar biped walkers", IEEE Trans. Automatic Control 48(1), 2003 (the robot of Chevallereau
et al., "RABBIT: a testbed for advanced control theory", IEEE Control Systems Magazine 23(5),
2003), in the form used by M. Kelly's five-link-biped example ("An introduction to trajectory
optimization", SIAM Review 59(4), 2017): masses torso 20 kg, femur 6.8 kg, tibia 3.2 kg;
moments of inertia about each link's centre of mass 2.22, 1.08, 0.93 kg m²; lengths torso
0.625 m, femur 0.4 m, tibia 0.4 m; centre of mass from the proximal joint (hip for torso and
femurs, knee for tibias) 0.2, 0.163, 0.128 m; g = 9.81 m/s². Torque limits (±``U_MAX``) and
the friction coefficient are this model's choices, not RABBIT's.

Floating-base coordinates q = (x, z, aT, af1, at1, af2, at2): hip position; torso angle from
the upward vertical; femur and tibia angles from the downward vertical (positive: the distal
end ahead, in +x). With e(a) = (sin a, −cos a): knee_i = hip + l_f e(af_i),
foot_i = knee_i + l_t e(at_i). Inputs: hip torques uh1, uh2 (torso on femur i) and knee
torques uk1, uk2 (femur i on tibia i), entering as generalized forces on the absolute angles.

Mode ``single``: foot1 stands (friction ``mu``), foot2 swings above the ground (its distance
is the mode's domain). The step ``single -> single`` is foot2's heel strike with foot1
released, then the leg swap (af1 ↔ af2, at1 ↔ at2 and their rates).
"""

from __future__ import annotations

import casadi as ca

from hybridopt.models.mechanical import MechanicalModel

U_MAX = 150.0  # N m, every joint (a choice of this model, not RABBIT's specification)
LEG = ("af1", "at1", "af2", "at2")


def _e(a: ca.SX) -> tuple[ca.SX, ca.SX]:
    return ca.sin(a), -ca.cos(a)


def build() -> MechanicalModel:
    """Return the five-link biped with mode ``single`` and the heel-strike step with a leg swap."""
    b = MechanicalModel("biped5_mech")
    mT, mf, mt = b.param("mT", 20.0), b.param("mf", 6.8), b.param("mt", 3.2)
    IT, If, It = b.param("IT", 2.22), b.param("If", 1.08), b.param("It", 0.93)
    lT, lf, lt = b.param("lT", 0.625), b.param("lf", 0.4), b.param("lt", 0.4)
    cT, cf, ct = b.param("cT", 0.2), b.param("cf", 0.163), b.param("ct", 0.128)
    g, mu = b.param("g", 9.81), b.param("mu", 0.8)
    x, z = b.coordinate("x"), b.coordinate("z")
    aT = b.coordinate("aT", (-0.8, 0.8))
    af1, at1, af2, at2 = (b.coordinate(n, (-1.5, 1.5)) for n in LEG)
    for n in ("vx", "vz", "wT", "wf1", "wt1", "wf2", "wt2"):
        b.velocity(n)
    uh1, uk1, uh2, uk2 = (b.input(n, (-U_MAX, U_MAX)) for n in ("uh1", "uk1", "uh2", "uk2"))
    hip = (x, z)
    torso_top = (x + lT * ca.sin(aT), z + lT * ca.cos(aT))
    knee1 = (x + lf * _e(af1)[0], z + lf * _e(af1)[1])
    knee2 = (x + lf * _e(af2)[0], z + lf * _e(af2)[1])
    foot1 = (knee1[0] + lt * _e(at1)[0], knee1[1] + lt * _e(at1)[1])
    foot2 = (knee2[0] + lt * _e(at2)[0], knee2[1] + lt * _e(at2)[1])
    b.add_body(mT, (x + cT * ca.sin(aT), z + cT * ca.cos(aT)), IT, aT, gravity=g)
    for af, at, knee in ((af1, at1, knee1), (af2, at2, knee2)):
        b.add_body(mf, (x + cf * _e(af)[0], z + cf * _e(af)[1]), If, af, gravity=g)
        b.add_body(mt, (knee[0] + ct * _e(at)[0], knee[1] + ct * _e(at)[1]), It, at, gravity=g)
    b.set_forces({"wT": -uh1 - uh2, "wf1": uh1 - uk1, "wt1": uk1, "wf2": uh2 - uk2, "wt2": uk2})
    b.add_contact("foot1", position=foot1, friction=mu)
    b.add_contact("foot2", position=foot2, friction=mu)
    b.stabilization = 10.0  # Baumgarte rate of the stance foot [1/s]: drift 2e-7 m, not 2e-5
    b.add_mode("single", ["foot1"])
    v = {n: b.v[i] for i, n in enumerate(b.velocity_names)}
    b.add_transition("single", "single", impact=["foot2"], release=["foot1"],
                     relabel={"af1": af2, "af2": af1, "at1": at2, "at2": at1,
                              "wf1": v["wf2"], "wf2": v["wf1"], "wt1": v["wt2"], "wt2": v["wt1"]})
    for name, p in (("hip", hip), ("head", torso_top), ("knee1", knee1), ("knee2", knee2),
                    ("foot1", foot1), ("foot2", foot2)):
        b.add_point(name, p)
    for link in (("hip", "head"), ("hip", "knee1"), ("knee1", "foot1"), ("hip", "knee2"),
                 ("knee2", "foot2")):
        b.add_link(*link)
    return b
