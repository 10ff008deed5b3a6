"""The course's 3D quadrotor: world-frame position, attitude quaternion, body-frame velocities.

State x = (r, q, v, ω): r = ᴺr (3), q = [qw, qx, qy, qz] (body → world), v = ᴮv, ω = ᴮω.
Four rotors, thrust k_T uᵢ along body z and yaw moment k_m uᵢ, arms of length ℓ:

    ṙ = Q(q) v
    q̇ = ½ L(q) H ω
    v̇ = Q(q)ᵀ [0, 0, -g] + F/m - ω × v,          F = [0, 0, k_T Σuᵢ]
    J ω̇ = τ - ω × J ω,    τ = (ℓ k_T (u₂ - u₄), ℓ k_T (u₃ - u₁), k_m (u₁ - u₂ + u₃ - u₄))

Defaults: a 0.5 kg vehicle (the course's parameters); hover input m g / (4 k_T) ≈ 1.23 per rotor.
"""

from __future__ import annotations

import casadi as ca

from hybridopt.control import quaternion as qt
from hybridopt.models import HybridModel

STATES = ("x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz")
INPUTS = ("u1", "u2", "u3", "u4")
U_MAX = 3.0


def build() -> HybridModel:
    """Return the quadrotor as a one-mode (``flight``) hybrid model."""
    m = HybridModel("quadrotor")
    mass = m.param("m", 0.5)
    g = m.param("g", 9.81)
    arm = m.param("l", 0.1750)
    kt = m.param("kT", 1.0)
    km = m.param("km", 0.0245)
    jxx = m.param("Jxx", 0.0023)
    jyy = m.param("Jyy", 0.0023)
    jzz = m.param("Jzz", 0.0040)

    # quaternion components stay unbounded: a bound active at |q| = 1 beside a unit-norm
    # constraint makes the two constraints' gradients parallel (LICQ fails for Ipopt)
    x = ca.vertcat(*[m.state(n) for n in STATES])
    u = ca.vertcat(*[m.input(n, (0.0, U_MAX)) for n in INPUTS])

    q, v, w = x[3:7], x[7:10], x[10:13]
    Q = qt.rotation_matrix(q)
    jdiag = ca.vertcat(jxx, jyy, jzz)
    force = ca.vertcat(0, 0, kt * ca.sum1(u))
    torque = ca.vertcat(arm * kt * (u[1] - u[3]), arm * kt * (u[2] - u[0]),
                        km * (u[0] - u[1] + u[2] - u[3]))
    rdot = Q @ v
    qdot = qt.kinematics(q, w)
    vdot = Q.T @ ca.vertcat(0, 0, -g) + force / mass - ca.cross(w, v)
    wdot = (torque - ca.cross(w, jdiag * w)) / jdiag
    m.add_mode("flight", ca.vertcat(rdot, qdot, vdot, wdot))

    # which states form a unit quaternion, for LQR on reduced Jacobians and for tracking errors
    m.add_quaternion("attitude", ("qw", "qx", "qy", "qz"))
    m.set_position(("x", "y", "z"))
    m.set_plot_groups({"position [m]": STATES[0:3], "attitude quaternion": STATES[3:7],
                       "body velocity [m/s]": STATES[7:10], "body rates [rad/s]": STATES[10:13],
                       "rotor inputs": INPUTS})
    return m
