"""Contact-implicit trajectory optimization: a time-stepping NLP with complementarity.

N steps of length h = T/N (T fixed, or a decision variable in bounds). Step n takes knot n to
knot n+1 with input u_n, normal forces λ_n and, for contacts with friction, β⁺_n, β⁻_n ≥ 0
(λ_t = β⁺ − β⁻) and a slack γ_n ≥ 0. Backward Euler on the velocities:

    M(q₁)(v₁ − v₀) = h [forces(q₁, v₁, u) + J_n(q₁)ᵀ λ_n + J_t(q₁)ᵀ λ_t],   q₁ = q₀ + h v₁

and for every contact, with J_n = ∂φ/∂q and J_t = ∂(tangent)/∂q from CasADi,

    φ(q₁) ≥ 0 ⊥ λ_n ≥ 0,   μ λ_n − β⁺ − β⁻ ≥ 0 ⊥ γ ≥ 0,   γ ± J_t v₁ ≥ 0 ⊥ β^± ≥ 0

(maximum dissipation). Each left-hand side c gets a slack variable s ≥ 0 tied to it by an
equality (its sign becomes a bound); the strategy (``hybridopt.complementarity``) penalizes the
products c·λ in the cost or bounds them by σ. Cost: h Σ_n L(x_{n+1}, u_n, t_{n+1}) + Φ(x_N, T) + c_T T.

Per-knot columns: row n holds the input and contact forces applied over the step from t_n to
t_{n+1}; the last row repeats the last step's. A knot is in contact when φ(q_n) ≤
``hybridopt.models.contact.CONTACT_GAP``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models import ContactModel, PathConstraint
from hybridopt.output.files import TableCSV
from hybridopt.transcription.base import NLP, PhaseArrays, boundary_value, label_runs, midpoint
from hybridopt.transcription.table_guess import check_columns


@dataclass
class ContactLayout:
    """Where each block of variables sits in the NLP vector (all blocks column-major)."""

    x: slice  # nx × (N+1) states
    u: slice  # nu × N inputs
    ln: slice  # nc × N normal forces
    bp: slice  # nf × N friction in +tangent
    bm: slice  # nf × N friction in −tangent
    gam: slice  # nf × N friction slack γ
    s: slice  # (nc + 3 nf) × N slacks of the complementarity functions
    T: int | None


@dataclass
class ContactTrajectory:
    """Unpacked numbers: knots, states, and per-step inputs and forces."""

    t: np.ndarray  # (N+1,)
    X: np.ndarray  # (nx, N+1)
    U: np.ndarray  # (nu, N)
    LN: np.ndarray  # (nc, N)
    BP: np.ndarray  # (nf, N)
    BM: np.ndarray  # (nf, N)
    G: np.ndarray  # (nf, N)
    S: np.ndarray  # (nc + 3 nf, N)
    duration: float

    @property
    def LT(self) -> np.ndarray:
        return self.BP - self.BM


class ContactTranscription:
    """The time-stepping NLP of a contact model (variables, bounds, constraints, cost) and its inverse."""

    scheme_name = "backward-euler"

    def __init__(
        self,
        model: ContactModel,
        horizon: dict[str, Any],
        *,
        initial: dict[str, tuple[float, float]],
        final: dict[str, tuple[float, float]],
        periodic: dict[str, float],
        state_bounds: dict[str, tuple[float, float]],
        input_bounds: dict[str, tuple[float, float]],
        constraints: list[PathConstraint],
        running: ca.SX | None,
        terminal: ca.SX | None,
        T_symbol: ca.SX,
        time_weight: float,
    ):
        self.model = model
        self.horizon = dict(horizon)
        self.N = int(horizon["knots"])
        self.duration = horizon["duration"]
        self.initial, self.final, self.periodic = initial, final, periodic
        self.state_bounds, self.input_bounds = state_bounds, input_bounds
        self.constraints = constraints
        self.running, self.terminal, self.T_symbol = running, terminal, T_symbol
        self.time_weight = time_weight
        self.contacts = list(model.contacts)
        self.friction = [c for c, k in model.contacts.items()
                         if k.tangent is not None and k.friction is not None]
        self.nq, self.nu = model.nq, model.nu
        self.nx = 2 * self.nq
        self.nc, self.nf = len(self.contacts), len(self.friction)
        self.ns = self.nc + 3 * self.nf
        self._functions()
        self._layout()
        self._build()

    # -- model functions ---------------------------------------------------------------------
    def _functions(self) -> None:
        m = self.model
        q, v, u = m.q, m.v, m.u
        phi = ca.vertcat(*[m.contacts[c].distance for c in self.contacts])
        tan = ca.vertcat(*[m.contacts[c].tangent for c in self.friction]) if self.nf else ca.SX(0, 1)
        mu = ca.DM([float(m.contacts[c].friction) for c in self.friction]) if self.nf else ca.DM(0, 1)
        Jn = ca.jacobian(phi, q)
        Jt = ca.jacobian(tan, q) if self.nf else ca.SX(0, self.nq)
        self.phi_fn = ca.Function("phi", [q], [phi], ["q"], ["phi"])
        # one step: residuals of the velocity and position updates
        q0, v0 = ca.SX.sym("q0", self.nq), ca.SX.sym("v0", self.nq)
        ln, lt, h = ca.SX.sym("ln", self.nc), ca.SX.sym("lt", self.nf), ca.SX.sym("h")
        dyn = m.mass @ (v - v0) - h * (m.forces + Jn.T @ ln + (Jt.T @ lt if self.nf else 0))
        kin = q - q0 - h * v
        self.step_fn = ca.Function("step", [q0, v0, q, v, u, ln, lt, h], [dyn, kin],
                                   ["q0", "v0", "q1", "v1", "u", "ln", "lt", "h"], ["dyn", "kin"])
        # complementarity functions (the left-hand sides, each ≥ 0)
        bp, bm, gam = (ca.SX.sym(n, self.nf) for n in ("bp", "bm", "gam"))
        idx = [self.contacts.index(c) for c in self.friction]
        vt = Jt @ v
        comp = ca.vertcat(phi, mu * ln[idx] - bp - bm, gam + vt, gam - vt) if self.nf else phi
        self.comp_fn = ca.Function("comp", [q, v, ln, bp, bm, gam], [comp],
                                   ["q1", "v1", "ln", "bp", "bm", "gam"], ["c"])

    # -- layout ------------------------------------------------------------------------------
    def _layout(self) -> None:
        N, off = self.N, 0
        blocks = {}
        for name, rows, cols in (("x", self.nx, N + 1), ("u", self.nu, N), ("ln", self.nc, N),
                                 ("bp", self.nf, N), ("bm", self.nf, N), ("gam", self.nf, N),
                                 ("s", self.ns, N)):
            blocks[name] = slice(off, off + rows * cols)
            off += rows * cols
        T = None
        if isinstance(self.duration, tuple):
            T, off = off, off + 1
        self.layout = ContactLayout(T=T, **blocks)
        self.n_variables = off

    def _block(self, w, name: str, rows: int):
        return ca.reshape(w[getattr(self.layout, name)], rows, -1) if rows else ca.SX(0, self.N)

    # -- building ----------------------------------------------------------------------------
    def _build(self) -> None:
        m, N, lay, nq = self.model, self.N, self.layout, self.nq
        w = ca.SX.sym("w", self.n_variables)
        lbw = np.full(self.n_variables, -np.inf)
        ubw = np.full(self.n_variables, np.inf)
        X, U = self._block(w, "x", self.nx), self._block(w, "u", self.nu)
        LN, BP, BM, G = (self._block(w, k, r) for k, r in
                         (("ln", self.nc), ("bp", self.nf), ("bm", self.nf), ("gam", self.nf)))
        S = self._block(w, "s", self.ns)

        xlo = np.array([self.state_bounds[n][0] for n in m.state_names])
        xhi = np.array([self.state_bounds[n][1] for n in m.state_names])
        lbw[lay.x], ubw[lay.x] = np.tile(xlo, N + 1), np.tile(xhi, N + 1)
        if self.nu:
            lbw[lay.u] = np.tile([self.input_bounds[n][0] for n in m.input_names], N)
            ubw[lay.u] = np.tile([self.input_bounds[n][1] for n in m.input_names], N)
        for name in ("ln", "bp", "bm", "gam", "s"):
            lbw[getattr(lay, name)] = 0.0
        if lay.T is not None:
            T = w[lay.T]
            lbw[lay.T], ubw[lay.T] = self.duration
        else:
            T = ca.SX(float(self.duration))
        h = T / N
        for i, name in enumerate(m.state_names):
            for cond, k in ((self.initial, 0), (self.final, N)):
                if name in cond:
                    j = lay.x.start + self.nx * k + i
                    lbw[j], ubw[j] = max(lbw[j], cond[name][0]), min(ubw[j], cond[name][1])

        g, lbg, ubg = [], [], []

        def add(expr, lo, hi) -> None:
            expr = ca.vec(expr)
            if expr.numel():
                g.append(expr)
                lbg.append(np.broadcast_to(np.asarray(lo, float).ravel(), (expr.numel(),)))
                ubg.append(np.broadcast_to(np.asarray(hi, float).ravel(), (expr.numel(),)))

        Q0, V0, Q1, V1 = X[:nq, :-1], X[nq:, :-1], X[:nq, 1:], X[nq:, 1:]
        LT = BP - BM
        # forces stay in newtons: storing impulses λh instead (variables of order one at a
        # landing) was tried and made the penalty fail on the brick slide and push
        dyn, kin = self.step_fn.map(N)(Q0, V0, Q1, V1, U, LN, LT, h)
        add(dyn, 0.0, 0.0)
        add(kin, 0.0, 0.0)
        add(self.comp_fn.map(N)(Q1, V1, LN, BP, BM, G) - S, 0.0, 0.0)

        tk = h * ca.DM(np.arange(N + 1)).T
        cons = list(m.constraints) + list(self.constraints)
        if cons:
            cf, lo, hi = m.path_function(cons)
            Uk = ca.horzcat(U, U[:, -1]) if self.nu else ca.SX(0, N + 1)
            add(cf.map(N + 1)(X, Uk, tk), np.tile(lo, N + 1), np.tile(hi, N + 1))
        if self.periodic:
            idx = [m.state_names.index(n) for n in self.periodic]
            off = np.array(list(self.periodic.values()))
            add(X[idx, -1] - X[idx, 0], off, off)

        cost = ca.SX(0)
        if self.running is not None:
            L = ca.Function("L", [m.x, m.u, m.t], [self.running])
            cost = cost + h * ca.sum2(L.map(N)(X[:, 1:], U, tk[:, 1:]))
        if self.terminal is not None:
            cost = cost + ca.Function("Phi", [m.x, self.T_symbol], [self.terminal])(X[:, -1], T)
        if self.time_weight:
            cost = cost + self.time_weight * T

        # complementarity pairs: each slack against its force (all ≥ 0 by their bounds)
        partners = ca.vertcat(LN, G, BP, BM) if self.nf else LN
        self.w, self.f = w, cost
        self.g_base = ca.vertcat(*g) if g else ca.SX(0, 1)
        self.lbg_base = np.concatenate(lbg) if lbg else np.zeros(0)
        self.ubg_base = np.concatenate(ubg) if ubg else np.zeros(0)
        # the products use the functions themselves (not their slacks): on the brick drop this
        # converges where slack products stall at a point with a large residual
        self.products = ca.vec(self.comp_fn.map(N)(Q1, V1, LN, BP, BM, G) * partners)
        self.lbw, self.ubw = lbw, ubw
        self.n_constraints = self.g_base.numel()

    def nlp(self) -> NLP:
        """Return the NLP without complementarity; a strategy adds ``products`` (c·λ) to it."""
        return NLP(self.w, self.f, self.g_base, self.lbg_base, self.ubg_base)

    # -- guesses -----------------------------------------------------------------------------
    def linear_guess(self) -> np.ndarray:
        """Return the spec's linear guess; forces zero, slacks at the guess's function values."""
        m, N = self.model, self.N
        T = self.duration_guess()
        frac = np.arange(N + 1) / N
        X = np.zeros((self.nx, N + 1))
        for i, n in enumerate(m.state_names):
            a, b = boundary_value(self.initial.get(n)), boundary_value(self.final.get(n))
            if a is None and b is None:
                a = b = midpoint(self.state_bounds[n])
            a = b if a is None else a
            b = a if b is None else b
            X[i] = a + (b - a) * frac
        u_mid = np.array([midpoint(self.input_bounds[n]) for n in m.input_names])
        U = np.tile(u_mid[:, None], (1, N))
        return self.guess_from(X, U, T)

    def guess_from(self, X: np.ndarray, U: np.ndarray, T: float, LN: np.ndarray | None = None,
                   LT: np.ndarray | None = None) -> np.ndarray:
        """Return the NLP vector for knots X, inputs U and (optional) forces; slacks consistent."""
        N, nf = self.N, self.nf
        LN = np.zeros((self.nc, N)) if LN is None else np.maximum(LN, 0.0)
        LT = np.zeros((nf, N)) if LT is None else LT
        BP, BM = np.maximum(LT, 0.0), np.maximum(-LT, 0.0)
        q1, v1 = X[:self.nq, 1:], X[self.nq:, 1:]
        idx = [self.contacts.index(c) for c in self.friction]
        if nf:
            rows = np.asarray(self.comp_fn.map(N)(q1, v1, LN, BP, BM, np.zeros((nf, N))))
            mu = np.array([float(self.model.contacts[c].friction) for c in self.friction])[:, None]
            G = np.abs(rows[self.nc + 2 * nf:])  # γ = |J_t v|, the least slack that fits
            BP = np.minimum(BP, mu * LN[idx])
            BM = np.minimum(BM, mu * LN[idx])
        else:
            G = np.zeros((0, N))
        S = np.asarray(self.comp_fn.map(N)(q1, v1, LN, BP, BM, G)).reshape(self.ns, N)
        w = np.zeros(self.n_variables)
        lay = self.layout
        for name, arr in (("x", X), ("u", U), ("ln", LN), ("bp", BP), ("bm", BM), ("gam", G),
                          ("s", np.maximum(S, 0.0))):
            w[getattr(lay, name)] = np.asarray(arr, float).ravel(order="F")
        if lay.T is not None:
            w[lay.T] = T
        return np.clip(w, self.lbw, self.ubw)

    def with_knots(self, knots: int) -> ContactTranscription:
        """Return the same problem's NLP on ``knots`` steps (a coarser or finer horizon)."""
        return ContactTranscription(
            self.model, {**self.horizon, "knots": knots}, initial=self.initial, final=self.final,
            periodic=self.periodic, state_bounds=self.state_bounds, input_bounds=self.input_bounds,
            constraints=self.constraints, running=self.running, terminal=self.terminal,
            T_symbol=self.T_symbol, time_weight=self.time_weight)

    def guess_from_trajectory(self, traj: ContactTrajectory) -> np.ndarray:
        """Return the start point interpolated (on normalized time) from another horizon's answer.

        States at the knots, and the per-step inputs and forces at the step midpoints.
        """
        src_k = np.linspace(0.0, 1.0, traj.X.shape[1])
        n_src = traj.U.shape[1] if traj.U.size else traj.LN.shape[1]
        src_s = (np.arange(n_src) + 0.5) / n_src
        knots = np.linspace(0.0, 1.0, self.N + 1)
        steps = (np.arange(self.N) + 0.5) / self.N

        def interp(A: np.ndarray, at: np.ndarray, src: np.ndarray) -> np.ndarray:
            return np.array([np.interp(at, src, row) for row in A]).reshape(A.shape[0], len(at))

        return self.guess_from(interp(traj.X, knots, src_k), interp(traj.U, steps, src_s),
                               traj.duration, interp(traj.LN, steps, src_s),
                               interp(traj.LT, steps, src_s))

    def duration_guess(self) -> float:
        d = self.duration
        return 0.5 * (d[0] + d[1]) if isinstance(d, tuple) else float(d)

    def guess_from_table(self, table: TableCSV, path: Path) -> np.ndarray:
        """Return the start point interpolated (on normalized time) from a solution table."""
        m = self.model
        check_columns(table, path, ["t", *m.state_names, *m.input_names], min_rows=2)
        t = table.columns["t"]
        src = (t - t[0]) / (t[-1] - t[0])
        T = float(t[-1] - t[0])
        if isinstance(self.duration, tuple):
            T = min(max(T, self.duration[0]), self.duration[1])
        else:
            T = float(self.duration)
        knots = np.arange(self.N + 1) / self.N
        col = lambda n, at: np.interp(at, src, table.columns[n])  # noqa: E731
        X = np.array([col(n, knots) for n in m.state_names])
        U = np.array([col(n, knots[:-1]) for n in m.input_names]).reshape(self.nu, self.N)
        LN = LT = None
        if all(f"{c}.normal" in table.columns for c in self.contacts):
            LN = np.array([col(f"{c}.normal", knots[:-1]) for c in self.contacts])
        if self.nf and all(f"{c}.tangent" in table.columns for c in self.friction):
            LT = np.array([col(f"{c}.tangent", knots[:-1]) for c in self.friction])
        return self.guess_from(X, U, T, LN, LT)

    # -- unpacking ---------------------------------------------------------------------------
    def unpack(self, w: np.ndarray) -> ContactTrajectory:
        """Return the trajectory held in an NLP vector (the inverse of :meth:`guess_from`)."""
        w = np.asarray(w, float).ravel()
        lay, N = self.layout, self.N

        def block(name: str, rows: int) -> np.ndarray:
            return w[getattr(lay, name)].reshape((rows, -1), order="F") if rows else np.zeros((0, N))

        T = float(w[lay.T]) if lay.T is not None else float(self.duration)
        return ContactTrajectory(
            t=T * np.arange(N + 1) / N, X=block("x", self.nx), U=block("u", self.nu),
            LN=block("ln", self.nc), BP=block("bp", self.nf), BM=block("bm", self.nf),
            G=block("gam", self.nf), S=block("s", self.ns), duration=T)

    # -- measuring ---------------------------------------------------------------------------
    def residuals(self, tr: ContactTrajectory) -> dict[str, float]:
        """Return the largest violations, recomputed from the unpacked arrays (not the slacks)."""
        m, N, nq = self.model, self.N, self.nq
        X, h = tr.X, tr.duration / N
        Q0, V0, Q1, V1 = X[:nq, :-1], X[nq:, :-1], X[:nq, 1:], X[nq:, 1:]
        dyn, kin = self.step_fn.map(N)(Q0, V0, Q1, V1, tr.U, tr.LN, tr.LT, h)
        defect = max(float(np.max(np.abs(np.asarray(dyn)), initial=0.0)),
                     float(np.max(np.abs(np.asarray(kin)), initial=0.0)))
        phi_knots = np.asarray(self.phi_fn.map(N + 1)(X[:nq, :])).reshape(self.nc, N + 1)
        guard = max(0.0, -float(np.min(phi_knots)))
        comp = np.asarray(self.comp_fn.map(N)(Q1, V1, tr.LN, tr.BP, tr.BM, tr.G)).reshape(self.ns, N)
        partners = np.vstack([tr.LN, tr.G, tr.BP, tr.BM]) if self.nf else tr.LN
        complementarity = max(float(np.max(np.abs(comp * partners), initial=0.0)),
                              -float(np.min(comp[self.nc:], initial=0.0)),
                              -float(np.min(partners, initial=0.0)))
        path = 0.0
        cons = list(m.constraints) + list(self.constraints)
        Uk = np.hstack([tr.U, tr.U[:, -1:]]) if self.nu else np.zeros((0, N + 1))
        if cons:
            cf, lo, hi = m.path_function(cons)
            vals = np.asarray(cf.map(N + 1)(X, Uk, tr.t[None, :])).reshape(len(cons), N + 1)
            path = max(path, float(np.max(np.maximum(lo[:, None] - vals, vals - hi[:, None]),
                                          initial=0.0)))
        xlo = np.array([self.state_bounds[n][0] for n in m.state_names])[:, None]
        xhi = np.array([self.state_bounds[n][1] for n in m.state_names])[:, None]
        path = max(path, float(np.max(np.maximum(xlo - X, X - xhi), initial=0.0)))
        boundary = 0.0
        for i, name in enumerate(m.state_names):
            for cond, k in ((self.initial, 0), (self.final, N)):
                if name in cond:
                    lo, hi = cond[name]
                    boundary = max(boundary, lo - X[i, k], X[i, k] - hi)
            if name in self.periodic:
                boundary = max(boundary, abs(X[i, -1] - X[i, 0] - self.periodic[name]))
        return {"max_defect": defect, "max_guard_violation": guard, "max_path_violation": path,
                "max_jump_violation": 0.0, "max_boundary_violation": float(boundary),
                "max_complementarity": complementarity}

    def labels(self, tr: ContactTrajectory) -> list[str]:
        """Return each knot's contact label: the model's name for its active contact set."""
        phi = np.asarray(self.phi_fn.map(self.N + 1)(tr.X[:self.nq, :])).reshape(self.nc, -1)
        return self.model.contact_labels(phi)

    # -- the pipeline's view ---------------------------------------------------------------
    @classmethod
    def from_problem(cls, problem) -> ContactTranscription:
        """Return the time-stepping NLP of a contact-implicit ``problem``."""
        return cls(problem.model, problem.horizon, initial=problem.initial, final=problem.final,
                   periodic=problem.periodic, state_bounds=problem.state_bounds,
                   input_bounds=problem.input_bounds, constraints=problem.constraints,
                   running=problem.running, terminal=problem.terminal, T_symbol=problem.T_symbol,
                   time_weight=problem.time_weight)

    def size_lines(self) -> list[str]:
        return [f"NLP       {self.n_variables} variables, {self.n_constraints} constraints, "
                f"{self.products.numel()} complementarity pairs"]

    def summary_fields(self, traj: ContactTrajectory) -> dict[str, Any]:
        return {"phases": [{"phase": 0, "mode": "contact-implicit", "t0": 0.0,
                            "duration": traj.duration, "knots": self.N}],
                "total_duration": traj.duration,
                "contact_schedule": contact_schedule(traj.t, self.labels(traj))}

    def phase_arrays(self, traj: ContactTrajectory) -> list[PhaseArrays]:
        """Return the one phase, with per-knot labels and contact-force columns."""
        m = self.model
        hold = lambda A: np.hstack([A, A[:, -1:]])  # noqa: E731 - last knot repeats the last step
        U = hold(traj.U) if self.nu else np.zeros((0, self.N + 1))
        extra = {}
        for i, c in enumerate(self.contacts):
            extra[f"{c}.normal"] = hold(traj.LN)[i]
            if c in self.friction:
                extra[f"{c}.tangent"] = hold(traj.LT)[self.friction.index(c)]
        return [PhaseArrays(
            index=0, mode="contact-implicit", t=traj.t,
            states={n: traj.X[i] for i, n in enumerate(m.state_names)},
            inputs={n: U[i] for i, n in enumerate(m.input_names)},
            duration=traj.duration, points_t=traj.t, points_X=traj.X, points_U=U,
            modes=self.labels(traj), extra=extra)]


def contact_schedule(t: np.ndarray, labels: list[str]) -> list[dict[str, Any]]:
    """Return runs of equal labels as intervals {mode, t0, t1, knots: [first, last]}.

    A run spans from its first knot's time to the next run's first knot (the last run to t_N).
    """
    return [{"mode": label, "t0": float(t[a]), "t1": float(t[b + 1] if b + 1 < len(labels) else t[-1]),
             "knots": [a, b]} for label, a, b in label_runs(labels)]
