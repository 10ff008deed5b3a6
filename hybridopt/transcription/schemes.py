"""Collocation schemes: the defects and quadrature of one interval, nothing about phases.

An interval of length h has points at fractions τ_0 = 0 < … < τ_s = 1; the states and inputs
live at every point, and ``f_j = f(x_j, u_j)``. Each scheme gives the defect equations that
must vanish and quadrature weights w_j with ∫ L dt ≈ h Σ_j w_j L_j:

- trapezoidal (τ = 0, 1; order 2):
  ``x_1 − x_0 − h/2 (f_0 + f_1) = 0``
- Hermite–Simpson, separated form (τ = 0, ½, 1; order 4), with the midpoint state and input as
  decision variables:
  ``x_c − (x_0 + x_1)/2 − h/8 (f_0 − f_1) = 0`` and ``x_1 − x_0 − h/6 (f_0 + 4 f_c + f_1) = 0``
- Legendre–Gauss–Radau of degree d (τ = 0, τ_1 … τ_d = 1; order 2d − 1):
  ``Σ_k C_kr x_k − h f_r = 0`` for r = 1 … d, with C_kr = ℓ_k'(τ_r) of the Lagrange basis on
  all d + 1 points.

The formulas use only arithmetic and slicing, so the same code evaluates them on CasADi SX
(building the NLP) and on numpy arrays (measuring defects of a returned solution). Blocks
``X[j]`` are ``nx × N`` matrices holding point j of every one of N intervals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

#: the schemes a problem file may name
SCHEMES = ("trapezoidal", "hermite-simpson", "radau")


@dataclass(frozen=True)
class Scheme:
    """One interval's collocation rule (see the module docstring for the equations)."""

    name: str
    tau: np.ndarray
    weights: np.ndarray
    order: int  # of the state error at the knots (the tests check it)
    degree: int = 0
    _coeffs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    @property
    def stride(self) -> int:
        """Points per interval beyond the first (the knot at τ = 0 is shared with the last)."""
        return len(self.tau) - 1

    @property
    def first_input_free(self) -> bool:
        """True when no defect uses the input at τ = 0 (Radau collocates at τ_1 … τ_d only).

        The transcription then ties a phase's very first input to the next point's instead of
        leaving it free.
        """
        return self.name == "radau"

    def input_points(self, k: int) -> np.ndarray:
        """Return the indices of the points of interval k whose inputs a replay interpolates.

        The interpolant is the polynomial through those inputs (linear for trapezoidal,
        quadratic for Hermite–Simpson, degree d − 1 through the collocation points for Radau).
        """
        s = self.stride
        first = 1 if self.first_input_free and s > 1 else 0
        return np.arange(k * s + first, (k + 1) * s + 1)

    def describe(self) -> str:
        return f"{self.name} (degree {self.degree})" if self.name == "radau" else self.name

    def defects(self, h, X: Sequence, F: Sequence) -> list:
        """Return the defect blocks for one interval's (or N intervals') point blocks."""
        if self.name == "trapezoidal":
            return [X[1] - X[0] - h / 2 * (F[0] + F[1])]
        if self.name == "hermite-simpson":
            return [
                X[1] - (X[0] + X[2]) / 2 - h / 8 * (F[0] - F[2]),
                X[2] - X[0] - h / 6 * (F[0] + 4 * F[1] + F[2]),
            ]
        C = self._coeffs
        out = []
        for r in range(1, self.degree + 1):
            acc = C[0, r] * X[0]
            for k in range(1, self.degree + 1):
                acc = acc + C[k, r] * X[k]
            out.append(acc - h * F[r])
        return out

    def quadrature(self, h, L: Sequence):
        """Return ``h Σ_j w_j L_j`` for point blocks ``L[j]`` (summed over intervals by caller)."""
        acc = 0
        for w, Lj in zip(self.weights, L):
            if w != 0.0:
                acc = acc + w * Lj
        return h * acc


def point_blocks(A, stride: int, intervals: int) -> list:
    """Split the columns of ``A`` (one per point) into blocks: block j = point j of each interval."""
    return [A[:, j: stride * intervals: stride] if j < stride else A[:, stride::stride]
            for j in range(stride + 1)]


def _lagrange_radau(degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tau = np.concatenate([[0.0], np.asarray(ca.collocation_points(degree, "radau"), float)])
    n = degree + 1
    C = np.zeros((n, n))
    B = np.zeros(n)
    for j in range(n):
        p = np.poly1d([1.0])
        for r in range(n):
            if r != j:
                p *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        dp = np.polyder(p)
        for r in range(n):
            C[j, r] = dp(tau[r])
        B[j] = np.polyint(p)(1.0)
    return tau, B, C


def make_scheme(name: str, degree: int = 3) -> Scheme:
    """Return the scheme called ``name`` (``radau`` takes a degree ≥ 1)."""
    if name == "trapezoidal":
        return Scheme(name, np.array([0.0, 1.0]), np.array([0.5, 0.5]), order=2)
    if name == "hermite-simpson":
        return Scheme(name, np.array([0.0, 0.5, 1.0]), np.array([1, 4, 1]) / 6.0, order=4)
    if name == "radau":
        if degree < 1:
            raise ValueError("radau degree must be >= 1")
        tau, B, C = _lagrange_radau(degree)
        return Scheme(name, tau, B, order=2 * degree - 1, degree=degree, _coeffs=C)
    raise ValueError(f"unknown scheme {name!r}; choose one of {', '.join(SCHEMES)}")


def scheme_of_points(name: str, stride: int) -> Scheme:
    """Return the scheme ``name`` that puts ``stride`` points in an interval (a stored result's).

    A plan of knots only (``name`` "knots" or a stride of 1) is read as trapezoidal.
    """
    if name not in SCHEMES or stride <= 1:
        return make_scheme("trapezoidal")
    return make_scheme(name, degree=stride)
