"""Which guard rows a mode's dynamics already imply: the contact-set rows imposed once, not per knot.

A contact guard φ(x) = c·x + b (linear in x) of mode m is held at zero by m's dynamics f_m when

- order 1: ∇φ·f_m ≡ 0 — φ is constant along m, so φ(x_0) = 0 where the phase starts suffices;
- order 2: ψ = ∇φ·f_m = d·x + e is linear in x, free of the inputs, and ∇ψ·f_m ≡ 0 — ψ is
  constant, φ grows at the constant rate ψ, so φ(x_0) = 0 and ψ(x_0) = 0 at the start suffice.

Every collocation scheme of :mod:`~hybridopt.transcription.schemes` keeps linear invariants of
its defects exactly (the defects are linear in the point values and their derivatives), so the
discrete trajectory holds φ = 0 at every knot as well; the per-knot rows would be linearly
dependent on the defects, which makes Ipopt's KKT matrix singular. A start row is itself left
out when something else gives it: after a switch, the jump (φ∘g ≡ 0, or φ∘g ≡ φ_guard of the
switch, whose row ``φ_guard(x⁻) = 0`` is imposed), in the first phase the fixed ``initial`` values.

"≡ 0" is decided structurally (the expression does not depend on the symbols) or else by
evaluation at :data:`SAMPLES` sample points, where every finite value must be within
:data:`TOLERANCE` × (1 + the largest |argument|) of zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel

#: sample points at which an expression that is not structurally constant is evaluated
SAMPLES = 12
#: an expression counts as identically zero when every finite sample is at most this (relative)
TOLERANCE = 1e-10


def identically_zero(expr: ca.SX, syms: list[ca.SX], seed: int = 0) -> bool:
    """Return whether ``expr`` vanishes for all values of ``syms`` (structurally, or at
    :data:`SAMPLES` sample points within :data:`TOLERANCE`)."""
    expr = ca.simplify(ca.SX(expr))
    if all(not ca.depends_on(expr, s) for s in syms if s.numel()):
        value = np.asarray(ca.evalf(expr), float)
        return bool(np.all(np.abs(value) <= TOLERANCE))
    fn = ca.Function("probe", syms, [ca.vec(expr)])
    points = sample_points([s.numel() for s in syms], SAMPLES, seed)
    # the mapped probe takes sample k's value of a symbol as the k-th block of its columns
    args = [np.hstack([p[:, k].reshape(s.shape, order="F") for k in range(SAMPLES)])
            for p, s in zip(points, syms)]
    values = np.asarray(fn.map(SAMPLES)(*args), float).reshape(-1, SAMPLES, order="F")
    finite = np.all(np.isfinite(values), axis=0)
    spread = np.vstack([p for p in points if p.size] or [np.zeros((1, SAMPLES))])
    scale = 1.0 + np.max(np.abs(spread), axis=0)
    if np.any(np.abs(values[:, finite]) > TOLERANCE * scale[finite]):
        return False
    return int(finite.sum()) >= SAMPLES // 2


def sample_points(sizes: list[int], count: int, seed: int = 0) -> list[np.ndarray]:
    """Return ``count`` points in [-2, 2] for symbols of ``sizes`` entries (one array of shape
    (size, count) each): a Kronecker sequence, frac(k·√p) for the j-th prime p, shifted by ``seed``.

    Deterministic and well spread in every coordinate, as random points would be, without
    loading numpy's random module at start-up."""
    n = sum(sizes)
    primes = _primes(n)
    k = np.arange(1, count + 1)[None, :] + seed * count
    u = np.mod(k * np.sqrt(np.asarray(primes, float))[:, None], 1.0)
    flat = 4.0 * u - 2.0
    return np.split(flat, np.cumsum(sizes)[:-1], axis=0)


def _primes(n: int) -> list[int]:
    out: list[int] = []
    c = 2
    while len(out) < n:
        if all(c % p for p in out if p * p <= c):
            out.append(c)
        c += 1
    return out


def is_linear(expr: ca.SX, x: ca.SX, others: list[ca.SX]) -> bool:
    """Return whether ``expr`` is affine in ``x`` and free of ``others`` (its Jacobian is constant)."""
    J = ca.jacobian(expr, x)
    return all(not ca.depends_on(J, s) for s in [x, *others] if s.numel()) and \
        all(not ca.depends_on(expr, s) for s in others if s.numel())


@dataclass
class HeldGuard:
    """A contact guard of a mode and how the mode's dynamics keep it (order 0: they do not)."""

    guard: str
    order: int
    phi: ca.Function  # φ(x)
    rate: ca.Function | None = None  # ψ(x) = ∇φ·f, for order 2


class Invariants:
    """The held guards of every mode of a hybrid model, and the facts a jump or fixed values imply."""

    def __init__(self, model: HybridModel):
        self.model = model
        self.x = ca.SX.sym("x", model.nx)
        self.u = ca.SX.sym("u", model.nu)
        self._held: dict[tuple[str, str], HeldGuard] = {}

    def held(self, mode: str, guard: str) -> HeldGuard:
        """Return how ``mode``'s dynamics keep its contact guard ``guard`` at zero."""
        key = (mode, guard)
        if key not in self._held:
            self._held[key] = self._classify(mode, guard)
        return self._held[key]

    def _classify(self, mode: str, guard: str) -> HeldGuard:
        x, u, model = self.x, self.u, self.model
        phi_fn = model.guard_function(guard)
        phi = phi_fn(x)
        f = model.dynamics_function(mode)(x, u)
        if not is_linear(phi, x, [u]):
            return HeldGuard(guard, 0, phi_fn)
        psi = ca.simplify(ca.mtimes(ca.jacobian(phi, x), f))
        if identically_zero(psi, [x, u]):
            return HeldGuard(guard, 1, phi_fn)
        if is_linear(psi, x, [u]) and identically_zero(ca.mtimes(ca.jacobian(psi, x), f), [x, u]):
            return HeldGuard(guard, 2, phi_fn, ca.Function(f"rate_{guard}", [x], [psi]))
        return HeldGuard(guard, 0, phi_fn)

    def given_by_switch(self, fn: ca.Function, source: str, target: str) -> bool:
        """Return whether the switch ``source → target`` already gives ``fn(x⁺) = 0``: the jump
        makes it zero, or equal to the switch guard (whose row is imposed)."""
        tr = self.model.transitions[(source, target)]
        after = fn(self.model.jump_function(source, target)(self.x))
        if identically_zero(after, [self.x]):
            return True
        if tr.guard is None:
            return False
        return identically_zero(after - self.model.guard_function(tr.guard)(self.x), [self.x])

    def given_by_values(self, fn: ca.Function, fixed: dict[int, float]) -> bool:
        """Return whether ``fn(x) = 0`` for every x whose entries ``fixed`` (index -> value) are set."""
        x = ca.vertcat(*[ca.SX(fixed[i]) if i in fixed else self.x[i] for i in range(self.model.nx)])
        return identically_zero(fn(x), [self.x])

    def constant_state(self, mode: str, i: int) -> bool:
        """Return whether state ``i`` is constant in ``mode`` (its derivative ≡ 0)."""
        return identically_zero(self.model.dynamics_function(mode)(self.x, self.u)[i], [self.x, self.u])

    def pins(self, fn: ca.Function, i: int, value: float) -> bool:
        """Return whether ``fn(x) = 0`` forces state ``i`` to ``value``: fn is affine in x_i alone,
        with a nonzero slope, and vanishes at ``value``."""
        e = fn(self.x)
        if not is_linear(e, self.x, [self.u]):
            return False
        J = np.asarray(ca.evalf(ca.jacobian(e, self.x)), float).ravel()
        others = np.delete(J, i)
        return bool(J[i] != 0 and np.all(others == 0) and self.given_by_values(fn, {i: value}))


def start_given(inv: Invariants, modes: list[str], p: int, fn: ca.Function,
                initial: dict[int, float]) -> bool:
    """Return whether ``fn(x) = 0`` where phase ``p`` (of the mode sequence ``modes``) starts
    follows from the switch into it, or for the first phase from the fixed ``initial`` values."""
    if p > 0:
        return inv.given_by_switch(fn, modes[p - 1], modes[p])
    return inv.given_by_values(fn, initial)


def final_given(inv: Invariants, modes: list[str], i: int, bounds: tuple[float, float],
                initial: dict[int, float]) -> bool:
    """Return whether the last phase already pins state ``i`` at its fixed final value: a held
    guard (a contact guard, or one the dynamics hold from a start that gives it — a mechanical
    mode's contacts), or the mode keeps the state constant at a value set where it starts."""
    lo, hi = bounds
    if lo != hi:
        return False
    last = len(modes) - 1
    mode = modes[last]
    contact = inv.model.modes[mode].contact

    def given(fn):
        return start_given(inv, modes, last, fn, initial)

    held = [h for g in inv.model.guards for h in [inv.held(mode, g)]
            if g in contact or (h.order > 0 and given(h.phi) and (h.rate is None or given(h.rate)))]
    if any(inv.pins(h.phi, i, lo) for h in held):
        return True
    if not inv.constant_state(mode, i):
        return False
    if any(h.rate is not None and inv.pins(h.rate, i, lo) for h in held):
        return True
    return given(ca.Function("state", [inv.x], [inv.x[i] - lo]))
