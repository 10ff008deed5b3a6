"""Unit-quaternion algebra for attitude: Hamilton products, rotation matrix, attitude Jacobian.

Convention: scalar first, ``q = [s, v] = [qw, qx, qy, qz]``, Hamilton product, ``Q(q)`` maps
body-frame vectors to the world frame (``ᴺx = Q(q) ᴮx``).

    L(q) = [[s, -vᵀ], [v, s I + v̂]]      q ∗ p = L(q) p
    R(q) = [[s, -vᵀ], [v, s I - v̂]]      q ∗ p = R(p) q
    H = [0; I₃] (4×3)                     embeds a vector as a pure quaternion
    T = diag(1, -1, -1, -1)               conjugate: q† = T q
    Q(q) = Hᵀ L(q) R(q)ᵀ H                rotation matrix
    G(q) = L(q) H                         attitude Jacobian: q ∗ [1; φ] ≈ q + G(q) φ

Every function accepts numpy arrays (returns numpy) or CasADi SX/MX/DM (returns the same
kind), so one definition serves the model, the NLP and the numeric controller.

Three-parameter maps φ ↔ q (each with ``*_to_quat`` and ``quat_to_*``):

    rodrigues (Gibbs vector, the course's Cayley map):  q = [1; φ]/√(1+φᵀφ),  φ = v/s
    mrp (modified Rodrigues parameters):  q = [1-φᵀφ; 2φ]/(1+φᵀφ),  φ = v/(1+s)
    axis-angle (exponential map):  q = [cos(θ/2); sin(θ/2) φ/θ], θ = |φ|,  φ = 2 atan2(|v|, s) v/|v|

For a small rotation by angle θ about axis a: rodrigues ≈ θa/2, mrp ≈ θa/4, axis-angle = θa.
``MAP_SCALE[name]`` is ``dq/dφ`` at φ = 0 in units of H (1, 2, ½): q̄ ∗ q(φ) ≈ q̄ + c G(q̄) φ.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

_CASADI = (ca.SX, ca.MX, ca.DM)

H_NP = np.vstack([np.zeros((1, 3)), np.eye(3)])
T_NP = np.diag([1.0, -1.0, -1.0, -1.0])

MAPS = ("rodrigues", "mrp", "axis-angle")
MAP_SCALE = {"rodrigues": 1.0, "mrp": 2.0, "axis-angle": 0.5}


def _is_cas(*args: Any) -> bool:
    return any(isinstance(a, _CASADI) for a in args)


def _vec(x: Any) -> Any:
    """Return ``x`` as a column (CasADi) or a flat float array (numpy)."""
    if isinstance(x, _CASADI):
        return x
    return np.asarray(x, dtype=float).reshape(-1)


def _mat(rows: list[list[Any]], cas: bool) -> Any:
    if cas:
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])
    return np.array(rows, dtype=float)


def _stack(parts: list[Any], cas: bool) -> Any:
    if cas:
        return ca.vertcat(*parts)
    return np.concatenate([np.atleast_1d(np.asarray(p, dtype=float)).reshape(-1) for p in parts])


def H(cas: bool = False) -> Any:
    """Return H = [0; I₃] (4×3), the pure-quaternion embedding."""
    return ca.DM(H_NP) if cas else H_NP.copy()


def T(cas: bool = False) -> Any:
    """Return T = diag(1, -1, -1, -1), the conjugation matrix."""
    return ca.DM(T_NP) if cas else T_NP.copy()


def L(q: Any) -> Any:
    """Return the left Hamilton product matrix: q ∗ p = L(q) p."""
    q = _vec(q)
    s, a, b, c = q[0], q[1], q[2], q[3]
    return _mat([[s, -a, -b, -c], [a, s, -c, b], [b, c, s, -a], [c, -b, a, s]], _is_cas(q))


def R(q: Any) -> Any:
    """Return the right Hamilton product matrix: p ∗ q = R(q) p."""
    q = _vec(q)
    s, a, b, c = q[0], q[1], q[2], q[3]
    return _mat([[s, -a, -b, -c], [a, s, c, -b], [b, -c, s, a], [c, b, -a, s]], _is_cas(q))


def multiply(q: Any, p: Any) -> Any:
    """Return the Hamilton product q ∗ p."""
    return L(q) @ _vec(p)


def conjugate(q: Any) -> Any:
    """Return q† = T q (the inverse of a unit quaternion)."""
    q = _vec(q)
    return T(_is_cas(q)) @ q


def rotation_matrix(q: Any) -> Any:
    """Return Q(q) = Hᵀ L(q) R(q)ᵀ H (body → world)."""
    q = _vec(q)
    h = H(_is_cas(q))
    return h.T @ L(q) @ R(q).T @ h


def attitude_jacobian(q: Any) -> Any:
    """Return G(q) = L(q) H (4×3): the tangent space of the unit sphere at q; G(q)ᵀ q = 0."""
    q = _vec(q)
    return L(q) @ H(_is_cas(q))


def kinematics(q: Any, omega: Any) -> Any:
    """Return q̇ = ½ L(q) H ω for a body-frame angular velocity ω."""
    return 0.5 * (attitude_jacobian(q) @ _vec(omega))


def canonical(q: Any) -> Any:
    """Return the sign of q with s ≥ 0 (q and -q are the same rotation); numpy only."""
    q = _vec(q)
    return -q if q[0] < 0 else q


# -- three-parameter maps ------------------------------------------------------------------------


def rodrigues_to_quat(phi: Any) -> Any:
    """Return q = [1; φ]/√(1+φᵀφ) (Cayley map / Gibbs vector)."""
    phi = _vec(phi)
    cas = _is_cas(phi)
    n2 = ca.dot(phi, phi) if cas else float(phi @ phi)
    return _stack([1.0, phi], cas) / (ca.sqrt(1 + n2) if cas else np.sqrt(1 + n2))


def quat_to_rodrigues(q: Any) -> Any:
    """Return φ = v/s (singular at 180°, where s = 0)."""
    q = _vec(q)
    return q[1:4] / q[0]


def mrp_to_quat(phi: Any) -> Any:
    """Return q = [1-φᵀφ; 2φ]/(1+φᵀφ) (modified Rodrigues parameters)."""
    phi = _vec(phi)
    cas = _is_cas(phi)
    n2 = ca.dot(phi, phi) if cas else float(phi @ phi)
    return _stack([1 - n2, 2 * phi], cas) / (1 + n2)


def quat_to_mrp(q: Any) -> Any:
    """Return φ = v/(1+s) (singular at 360°, where s = -1)."""
    q = _vec(q)
    return q[1:4] / (1 + q[0])


def axis_angle_to_quat(phi: Any) -> Any:
    """Return exp(φ/2): q = [cos(θ/2); sin(θ/2) φ/θ] with θ = |φ| (smooth at θ = 0)."""
    phi = _vec(phi)
    if _is_cas(phi):
        n2 = ca.dot(phi, phi)
        th = ca.sqrt(n2)
        small = n2 < 1e-12
        sinc = ca.if_else(small, 0.5 - n2 / 48, ca.sin(th / 2) / th)
        cos = ca.if_else(small, 1 - n2 / 8, ca.cos(th / 2))
        return ca.vertcat(cos, sinc * phi)
    th = float(np.linalg.norm(phi))
    sinc = 0.5 - th**2 / 48 if th < 1e-6 else np.sin(th / 2) / th
    return np.concatenate([[np.cos(th / 2)], sinc * phi])


def quat_to_axis_angle(q: Any) -> Any:
    """Return φ = 2 atan2(|v|, s) v/|v|, the rotation vector (angle in (-2π, 2π))."""
    q = _vec(q)
    v = q[1:4]
    if _is_cas(q):
        n2 = ca.dot(v, v)
        nv = ca.sqrt(n2)
        ratio = ca.if_else(n2 < 1e-24, 2 / q[0], 2 * ca.atan2(nv, q[0]) / nv)
        return ratio * v
    nv = float(np.linalg.norm(v))
    if nv < 1e-12:
        return 2 * v / q[0]
    return 2 * np.arctan2(nv, q[0]) / nv * v


_TO_QUAT = {"rodrigues": rodrigues_to_quat, "mrp": mrp_to_quat, "axis-angle": axis_angle_to_quat}
_FROM_QUAT = {"rodrigues": quat_to_rodrigues, "mrp": quat_to_mrp, "axis-angle": quat_to_axis_angle}


def params_to_quat(phi: Any, kind: str = "rodrigues") -> Any:
    """Return the unit quaternion of the 3-parameter vector φ in the map ``kind``."""
    return _TO_QUAT[_check_map(kind)](phi)


def quat_to_params(q: Any, kind: str = "rodrigues") -> Any:
    """Return the 3-parameter vector of q in the map ``kind``."""
    return _FROM_QUAT[_check_map(kind)](q)


def _check_map(kind: str) -> str:
    if kind not in _TO_QUAT:
        raise ValueError(f"unknown attitude map {kind!r}; known maps: {', '.join(MAPS)}")
    return kind


def attitude_error(q: Any, qbar: Any, kind: str = "rodrigues") -> Any:
    """Return φ(L(q̄)ᵀ q): the 3-parameter rotation from q̄ to q in the body frame of q̄.

    The shorter of q and -q is taken, so a controller never chases the long way round.
    """
    dq = L(_vec(qbar)).T @ _vec(q)
    if _is_cas(dq):
        dq = ca.if_else(dq[0] < 0, -dq, dq)
    else:
        dq = canonical(dq)
    return quat_to_params(dq, kind)


def retract(qbar: Any, phi: Any, kind: str = "rodrigues") -> Any:
    """Return q̄ ∗ q(φ): q̄ rotated by φ in its body frame (inverse of :func:`attitude_error`)."""
    return multiply(qbar, params_to_quat(phi, kind))


def angle(q: Any, qbar: Any | None = None) -> float:
    """Return the rotation angle (radians, in [0, π]) of q, or of q̄† ∗ q when q̄ is given."""
    q = np.asarray(q, dtype=float).reshape(-1)
    if qbar is not None:
        q = L(qbar).T @ q
    q = q / np.linalg.norm(q)
    return float(2 * np.arctan2(np.linalg.norm(q[1:4]), abs(q[0])))


def from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return q of the intrinsic Z-Y-X rotation (yaw, then pitch, then roll), angles in radians."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    qz = np.array([cy, 0, 0, sy])
    qy = np.array([cp, 0, sp, 0])
    qx = np.array([cr, sr, 0, 0])
    return multiply(multiply(qz, qy), qx)


def to_euler(q: Any) -> np.ndarray:
    """Return (roll, pitch, yaw) in radians of the Z-Y-X rotation q (numpy)."""
    s, a, b, c = np.asarray(q, dtype=float).reshape(-1) / np.linalg.norm(q)
    roll = np.arctan2(2 * (s * a + b * c), 1 - 2 * (a * a + b * b))
    pitch = np.arcsin(np.clip(2 * (s * b - c * a), -1.0, 1.0))
    yaw = np.arctan2(2 * (s * c + a * b), 1 - 2 * (b * b + c * c))
    return np.array([roll, pitch, yaw])
