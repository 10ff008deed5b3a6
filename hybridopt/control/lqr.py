"""Discrete LQR and time-varying LQR, on reduced Jacobians when the state holds unit quaternions.

A unit quaternion has 4 numbers and 3 degrees of freedom, so the naive linearization of
x[n+1] = f(x[n], u[n]) is never stabilizable along the norm direction. With E(x) the
block-diagonal map that sends a 3-parameter attitude error φ to the quaternion tangent
c G(q) φ (identity on the other states; c from :data:`quaternion.MAP_SCALE`) and E⁺(x) its
left inverse (E(x)ᵀ for Rodrigues parameters, c = 1):

    Ã[n] = E⁺(x̄[n+1]) A[n] E(x̄[n]),      B̃[n] = E⁺(x̄[n+1]) B[n]

LQR runs on (Ã, B̃); at run time Δx̃ = [x - x̄ ; φ(L(q̄)ᵀ q) ; x - x̄] and u = ū - K Δx̃.

    DARE:   P = Q + AᵀPA - AᵀPB (R + BᵀPB)⁻¹ BᵀPA,     K = (R + BᵀPB)⁻¹ BᵀPA
    TVLQR:  P[N] = Q_f,  K[n] = (R + BᵀP[n+1]B)⁻¹ BᵀP[n+1]A,  P[n] = Q + AᵀP[n+1](A - B K[n])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hybridopt.control import quaternion as qt
from hybridopt.errors import InputError


class LQRError(InputError):
    """An LQR problem with no stabilizing solution, explained in words."""


# -- state layout ------------------------------------------------------------------------------


@dataclass
class StateLayout:
    """State names, and which of them form unit quaternions (group name -> 4 state names)."""

    names: tuple[str, ...]
    quaternions: dict[str, tuple[str, str, str, str]] = field(default_factory=dict)
    attitude_map: str = "rodrigues"

    def __post_init__(self) -> None:
        self.names = tuple(self.names)
        qt._check_map(self.attitude_map)
        seen: set[str] = set()
        for group, comps in self.quaternions.items():
            if len(comps) != 4:
                raise LQRError(f"quaternion {group!r} needs 4 state names, found {len(comps)}")
            for c in comps:
                if c not in self.names:
                    raise LQRError(f"quaternion {group!r}: unknown state {c!r}")
                if c in seen:
                    raise LQRError(f"state {c!r} belongs to two quaternions")
                seen.add(c)
        self._qidx = {g: [self.names.index(c) for c in comps] for g, comps in self.quaternions.items()}
        # reduced coordinates: each quaternion's first component is replaced by 3 attitude parameters
        cols: list[tuple[str, int | str]] = []
        for i, n in enumerate(self.names):
            group = next((g for g, idx in self._qidx.items() if i in idx), None)
            if group is None:
                cols.append((n, i))
            elif i == self._qidx[group][0]:
                cols.extend((f"{group}.{a}", group) for a in "xyz")
        self.reduced_names = tuple(c for c, _ in cols)
        self._cols = cols

    @classmethod
    def from_model(cls, model, attitude_map: str = "rodrigues") -> StateLayout:
        """Return the layout of a model; its quaternions come from ``model.quaternions`` if set."""
        return cls(tuple(model.state_names), dict(model.quaternions), attitude_map)

    @property
    def nx(self) -> int:
        return len(self.names)

    @property
    def nr(self) -> int:
        return len(self.reduced_names)

    def quaternion_indices(self, group: str) -> list[int]:
        return list(self._qidx[group])

    def _scale(self) -> float:
        return qt.MAP_SCALE[self.attitude_map]

    def E(self, x: np.ndarray) -> np.ndarray:
        """Return E(x) (nx × nr): d x / d Δx̃ at Δx̃ = 0, with c G(q) in each quaternion block."""
        x = np.asarray(x, dtype=float)
        out = np.zeros((self.nx, self.nr))
        j = 0
        while j < self.nr:
            _, ref = self._cols[j]
            if isinstance(ref, int):
                out[ref, j] = 1.0
                j += 1
            else:
                idx = self._qidx[ref]
                out[np.ix_(idx, range(j, j + 3))] = self._scale() * qt.attitude_jacobian(x[idx])
                j += 3
        return out

    def E_left(self, x: np.ndarray) -> np.ndarray:
        """Return E⁺(x) (nr × nx): d Δx̃ / d x at x̄ = x; equals E(x)ᵀ for Rodrigues parameters."""
        c = self._scale()
        return self.E(x).T / np.where(self._is_attitude(), c * c, 1.0)[:, None]

    def _is_attitude(self) -> np.ndarray:
        return np.array([not isinstance(ref, int) for _, ref in self._cols])

    def error(self, x: np.ndarray, xbar: np.ndarray) -> np.ndarray:
        """Return Δx̃: x - x̄ on ordinary states, φ(L(q̄)ᵀ q) on each quaternion."""
        x, xbar = np.asarray(x, dtype=float), np.asarray(xbar, dtype=float)
        out = np.empty(self.nr)
        j = 0
        while j < self.nr:
            _, ref = self._cols[j]
            if isinstance(ref, int):
                out[j] = x[ref] - xbar[ref]
                j += 1
            else:
                idx = self._qidx[ref]
                out[j:j + 3] = qt.attitude_error(x[idx], xbar[idx], self.attitude_map)
                j += 3
        return out

    def retract(self, xbar: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """Return x with error(x, x̄) = Δx̃: x̄ + Δx, and q̄ ∗ q(φ) on each quaternion."""
        x = np.array(xbar, dtype=float)
        dx = np.asarray(dx, dtype=float)
        j = 0
        while j < self.nr:
            _, ref = self._cols[j]
            if isinstance(ref, int):
                x[ref] += dx[j]
                j += 1
            else:
                idx = self._qidx[ref]
                x[idx] = qt.retract(x[idx], dx[j:j + 3], self.attitude_map)
                j += 3
        return x

    def reduce(self, A: np.ndarray, B: np.ndarray, x: np.ndarray, xnext: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Return Ã = E⁺(x̄[n+1]) A E(x̄[n]) and B̃ = E⁺(x̄[n+1]) B."""
        El = self.E_left(xnext)
        return El @ A @ self.E(x), El @ B

    def weights(self, spec: float | Mapping[str, float] | np.ndarray, default: float = 1.0) -> np.ndarray:
        """Return a diagonal nr × nr cost from a number, a vector, or a mapping name -> weight.

        Mapping keys are state names, or a quaternion's group name for its 3 attitude errors.
        """
        if isinstance(spec, Mapping):
            diag = np.full(self.nr, float(default))
            for key, w in spec.items():
                hits = [j for j, (n, ref) in enumerate(self._cols) if n == key or ref == key]
                if not hits:
                    known = ", ".join([n for n in self.names if not self._in_quaternion(n)]
                                      + list(self.quaternions))
                    raise LQRError(f"unknown state {key!r} for a weight; known: {known}")
                diag[hits] = float(w)
            return np.diag(diag)
        arr = np.asarray(spec, dtype=float)
        if arr.ndim == 0:
            return float(arr) * np.eye(self.nr)
        if arr.shape == (self.nr,):
            return np.diag(arr)
        if arr.shape == (self.nr, self.nr):
            return arr
        raise LQRError(f"weights have shape {arr.shape}, expected a number, ({self.nr},) or square")

    def _in_quaternion(self, name: str) -> bool:
        return any(name in comps for comps in self.quaternions.values())


# -- discretization ----------------------------------------------------------------------------


def rk4_step(f: ca.Function, dt: float, substeps: int = 1) -> ca.Function:
    """Return F(x, u) -> x⁺: ``substeps`` classical RK4 steps of x' = f(x, u) over ``dt`` (ZOH u)."""
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    h = dt / substeps
    xn = x
    for _ in range(substeps):
        k1 = f(xn, u)
        k2 = f(xn + h / 2 * k1, u)
        k3 = f(xn + h / 2 * k2, u)
        k4 = f(xn + h * k3, u)
        xn = xn + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4", [x, u], [xn], ["x", "u"], ["xnext"])


def jacobians(step: ca.Function) -> ca.Function:
    """Return J(x, u) -> (A, B) = (∂F/∂x, ∂F/∂u) of a discrete step F."""
    x = ca.SX.sym("x", step.size1_in(0))
    u = ca.SX.sym("u", step.size1_in(1))
    xn = step(x, u)
    return ca.Function("AB", [x, u], [ca.jacobian(xn, x), ca.jacobian(xn, u)], ["x", "u"], ["A", "B"])


def equilibrium_input(f: ca.Function, x: np.ndarray, u0: np.ndarray, iters: int = 20) -> np.ndarray:
    """Return u minimizing |f(x, u)| (Gauss-Newton from u0); exact when f is affine in u."""
    u_s = ca.SX.sym("u", f.size1_in(1))
    fx = f(ca.DM(x), u_s)
    fj = ca.Function("fj", [u_s], [fx, ca.jacobian(fx, u_s)])
    u = np.asarray(u0, dtype=float).copy()
    for _ in range(iters):
        r, J = (np.array(a) for a in fj(u))
        du = np.linalg.lstsq(J, -r.reshape(-1), rcond=None)[0]
        u += du
        if np.linalg.norm(du) < 1e-13 * (1 + np.linalg.norm(u)):
            break
    return u


# -- controllability ---------------------------------------------------------------------------


def controllability_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Return [B, AB, ..., Aⁿ⁻¹B]."""
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def controllable_subspace(A: np.ndarray, B: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Return an orthonormal basis of the reachable subspace (Krylov staircase, two-pass Gram-Schmidt)."""
    n = A.shape[0]
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2), 1.0)
    basis = np.zeros((n, 0))
    new = B.astype(float)
    for _ in range(n):
        for _ in range(2):
            new = new - basis @ (basis.T @ new)
        if new.size == 0:
            break
        U, s, _ = np.linalg.svd(new, full_matrices=False)
        keep = U[:, s > rtol * scale]
        if keep.shape[1] == 0:
            break
        basis = np.hstack([basis, keep])
        new = A @ keep
    return basis


def controllability_rank(A: np.ndarray, B: np.ndarray, rtol: float = 1e-9) -> int:
    """Return the dimension of the reachable subspace of (A, B)."""
    return controllable_subspace(A, B, rtol).shape[1]


def _uncontrollable_modes(A: np.ndarray, B: np.ndarray, rtol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Return (eigenvalues, basis) of the uncontrollable part: Vᵤᵀ A Vᵤ, Vᵤ ⟂ reachable subspace."""
    V = controllable_subspace(A, B, rtol)
    n = A.shape[0]
    if V.shape[1] == n:
        return np.zeros(0), np.zeros((n, 0))
    full, _ = np.linalg.qr(np.hstack([V, np.eye(n)]))
    Vu = full[:, V.shape[1]:n]
    Vu = Vu - V @ (V.T @ Vu)
    Vu, _ = np.linalg.qr(Vu)
    return np.linalg.eigvals(Vu.T @ A @ Vu), Vu


def check_stabilizable(A: np.ndarray, B: np.ndarray, names: Sequence[str] | None = None) -> None:
    """Raise LQRError when (A, B) has an uncontrollable mode with |λ| ≥ 1, naming its states."""
    lam, Vu = _uncontrollable_modes(A, B)
    bad = np.abs(lam) >= 1 - 1e-9
    if not bad.any():
        return
    rank = A.shape[0] - Vu.shape[1]
    direction = ""
    if names is not None and Vu.shape[1]:
        weight = np.abs(Vu).max(axis=1)
        involved = [n for n, w in zip(names, weight) if w > 0.1]
        direction = f" The uncontrollable directions involve {', '.join(involved)}."
    raise LQRError(
        f"no stabilizing LQR gain: the linearization (A, B) reaches only {rank} of its "
        f"{A.shape[0]} state directions, and {int(bad.sum())} unreachable mode(s) are not stable "
        f"(|λ| = {', '.join(f'{abs(v):.6g}' for v in lam[bad])}).{direction} If the state holds a "
        "unit quaternion this is expected: its 4 components have only 3 degrees of freedom, and "
        "the norm direction qᵀδq never moves. Linearize with a StateLayout that marks the "
        "quaternion (reduced Jacobians Ã = E(x̄⁺)ᵀ A E(x̄), B̃ = E(x̄⁺)ᵀ B on a 3-parameter attitude "
        "error) instead of the raw quaternion components."
    )


def _check_detectable(A: np.ndarray, Q: np.ndarray) -> None:
    w, V = np.linalg.eigh((Q + Q.T) / 2)
    if w.min() < -1e-10 * max(1.0, abs(w).max()):
        raise LQRError(f"state cost Q is not positive semidefinite (smallest eigenvalue {w.min():.3g})")
    C = (V * np.sqrt(np.clip(w, 0, None))).T
    lam, _ = _uncontrollable_modes(A.T, C.T)
    bad = np.abs(lam) >= 1 - 1e-9
    if bad.any():
        raise LQRError(
            f"no stabilizing LQR gain: {int(bad.sum())} mode(s) with |λ| ≥ 1 are not penalized by Q "
            "(the pair (A, Q) is not detectable); give those states a positive weight")


# -- Riccati solutions -------------------------------------------------------------------------


def _check_R(R: np.ndarray, nu: int) -> np.ndarray:
    R = np.atleast_2d(np.asarray(R, dtype=float))
    if R.shape == (1, 1) and nu > 1:
        R = float(R[0, 0]) * np.eye(nu)
    if R.shape != (nu, nu):
        raise LQRError(f"input cost R has shape {R.shape}, expected ({nu}, {nu})")
    if np.linalg.eigvalsh((R + R.T) / 2).min() <= 0:
        raise LQRError("input cost R must be positive definite")
    return R


def dare(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
         names: Sequence[str] | None = None, tol: float = 1e-13, max_iter: int = 200) -> np.ndarray:
    """Return the stabilizing solution P of the discrete algebraic Riccati equation.

    Structure-preserving doubling: A₊ = A W⁻¹ A, G₊ = G + A W⁻¹ G Aᵀ, H₊ = H + Aᵀ H W⁻¹ A with
    W = I + G H, G₀ = B R⁻¹ Bᵀ, H₀ = Q; H → P quadratically.
    """
    A, B, Q = (np.asarray(a, dtype=float) for a in (A, B, Q))
    n = A.shape[0]
    if Q.shape != (n, n):
        raise LQRError(f"state cost Q has shape {Q.shape}, expected ({n}, {n})")
    R = _check_R(R, B.shape[1])
    check_stabilizable(A, B, names)
    _check_detectable(A, Q)
    Ak, G, Hk = A.copy(), B @ np.linalg.solve(R, B.T), Q.copy()
    I = np.eye(n)
    for _ in range(max_iter):
        W = I + G @ Hk
        V1 = np.linalg.solve(W, Ak)
        V2 = np.linalg.solve(W, G)
        H_next = Hk + Ak.T @ Hk @ V1
        G = G + Ak @ V2 @ Ak.T
        Ak = Ak @ V1
        H_next = (H_next + H_next.T) / 2
        done = np.linalg.norm(H_next - Hk) <= tol * max(1.0, np.linalg.norm(H_next))
        Hk = H_next
        if done:
            break
    else:
        raise LQRError(f"the Riccati doubling iteration did not converge in {max_iter} steps")
    return Hk


def gain(A: np.ndarray, B: np.ndarray, P: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Return K = (R + BᵀPB)⁻¹ BᵀPA."""
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


def dlqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
         names: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Return (K, P) of infinite-horizon discrete LQR; u = -K x. Refuses non-stabilizable pairs."""
    R = _check_R(R, np.shape(B)[1])
    P = dare(A, B, Q, R, names)
    return gain(A, B, P, R), P


def tvlqr(As: Sequence[np.ndarray], Bs: Sequence[np.ndarray], Q: np.ndarray, R: np.ndarray,
          Qf: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Return gains K[0..N-1] and cost-to-go P[0..N] of the backward Riccati recursion."""
    R = _check_R(R, np.shape(Bs[0])[1])
    P = [np.zeros_like(Qf)] * (len(As) + 1)
    K = [np.zeros((R.shape[0], Qf.shape[0]))] * len(As)
    P[-1] = np.asarray(Qf, dtype=float)
    for n in range(len(As) - 1, -1, -1):
        A, B, Pn = As[n], Bs[n], P[n + 1]
        K[n] = gain(A, B, Pn, R)
        Pc = Q + A.T @ Pn @ (A - B @ K[n])
        P[n] = (Pc + Pc.T) / 2
    return K, P


# -- controllers on a layout -------------------------------------------------------------------


@dataclass
class Linearization:
    """The discrete model of a bound mode with its reduced Jacobians on a layout."""

    layout: StateLayout
    step: ca.Function
    jac: ca.Function
    dt: float

    @classmethod
    def of(cls, f: ca.Function, layout: StateLayout, dt: float, substeps: int = 1) -> Linearization:
        """Return the RK4 discretization of x' = f(x, u) and its Jacobian function."""
        step = rk4_step(f, dt, substeps)
        return cls(layout, step, jacobians(step), dt)

    def naive(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, B) of the raw state (quaternion components as 4 numbers)."""
        A, B = self.jac(x, u)
        return np.array(A), np.array(B)

    def reduced(self, x: np.ndarray, u: np.ndarray, xnext: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Return (Ã, B̃) about (x̄, ū), with x̄[n+1] = F(x̄, ū) unless given."""
        A, B = self.naive(x, u)
        if xnext is None:
            xnext = np.array(self.step(x, u)).reshape(-1)
        return self.layout.reduce(A, B, x, xnext)

    def along(self, X: np.ndarray, U: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Return the reduced (Ã_n, B̃_n) about each step (X[n], U[n]) -> X[n+1] of a trajectory
        (rows are time steps; X has one more than U)."""
        pairs = [self.reduced(X[n], U[n], xnext=X[n + 1]) for n in range(len(U))]
        return [A for A, _ in pairs], [B for _, B in pairs]


@dataclass
class LQRController:
    """u = ū - K Δx̃ about a fixed point (x̄, ū)."""

    layout: StateLayout
    xbar: np.ndarray
    ubar: np.ndarray
    K: np.ndarray
    P: np.ndarray

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.ubar - self.K @ self.layout.error(x, self.xbar)


def lqr_about(lin: Linearization, xbar: np.ndarray, ubar: np.ndarray, Q, R) -> LQRController:
    """Return the infinite-horizon LQR controller about a fixed point, on reduced Jacobians.

    With a layout that marks no quaternion the raw Jacobians are used (and a quaternion state
    then fails the stabilizability check with an explanation).
    """
    layout = lin.layout
    A, B = lin.reduced(xbar, ubar, xnext=xbar)
    K, P = dlqr(A, B, layout.weights(Q), R, layout.reduced_names)
    return LQRController(layout, np.asarray(xbar, float), np.asarray(ubar, float), K, P)


@dataclass
class TVLQRController:
    """u = ū[n] - K[n] Δx̃ on a reference sampled every dt from t0; the last gain holds after."""

    layout: StateLayout
    t0: float
    dt: float
    xbar: np.ndarray  # (N+1, nx)
    ubar: np.ndarray  # (N+1, nu); the last row holds after the reference ends
    K: list[np.ndarray]  # N+1 gains, the last one the infinite-horizon gain at the end
    P: list[np.ndarray]

    def index(self, t: float) -> int:
        return int(np.clip(np.floor((t - self.t0) / self.dt + 1e-9), 0, len(self.K) - 1))

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        n = self.index(t)
        return self.ubar[n] - self.K[n] @ self.layout.error(x, self.xbar[n])


def tvlqr_about(lin: Linearization, xbar: np.ndarray, ubar: np.ndarray, Q, R, Qf=None,
                t0: float = 0.0, uend: np.ndarray | None = None) -> TVLQRController:
    """Return TVLQR along a reference x̄[0..N], ū[0..N-1] sampled every ``lin.dt``.

    The terminal cost is the DARE solution about (x̄[N], u_end) when ``Qf`` is None, and that
    infinite-horizon gain holds after the reference ends (``uend`` defaults to ū[N-1]).
    """
    layout = lin.layout
    xbar, ubar = np.asarray(xbar, float), np.asarray(ubar, float)
    N = ubar.shape[0]
    if xbar.shape[0] != N + 1:
        raise ValueError(f"reference has {xbar.shape[0]} states for {N} inputs, expected {N + 1}")
    Qm = layout.weights(Q)
    uend = ubar[-1] if uend is None else np.asarray(uend, float)
    Rm = _check_R(R, ubar.shape[1])
    Aend, Bend = lin.reduced(xbar[-1], uend, xnext=xbar[-1])
    if Qf is None:
        Pend = dare(Aend, Bend, Qm, Rm, layout.reduced_names)
    else:
        Pend = layout.weights(Qf)
    As, Bs = lin.along(xbar, ubar)
    K, P = tvlqr(As, Bs, Qm, Rm, Pend)
    K.append(gain(Aend, Bend, Pend, Rm))
    return TVLQRController(layout, t0, lin.dt, xbar, np.vstack([ubar, uend]), K, P)
