"""Time stepping of a bound :class:`~hybridopt.model.ContactModel` with a QP per step.

Backward Euler with the contact impulses Λ solved for jointly with the new velocity:

    M (v⁺ − vₙ) = h F(qₙ, vₙ, uₙ) + J_nᵀ Λ_n + J_tᵀ β,   q⁺ = qₙ + h v⁺,
    φ(qₙ) + h J_n v⁺ ≥ 0  ⊥  Λ_n ≥ 0,

is the KKT system of the QP (``casadi.conic``: qpOASES by default, or OSQP, ...)

    min_v ½ vᵀ M v − vᵀ (M vₙ + h F + J_tᵀ β)   s.t.   φ(qₙ)/h + J_n v ≥ 0,

whose multipliers are the normal impulses Λ_n (force × h). With friction (contacts that name a
tangent and a coefficient μ), the friction impulse β follows maximum dissipation: for a given
Λ_n it minimises the kinetic energy after the step over the box |β| ≤ μ Λ_n — the QP
``min_β ½ βᵀ (J_t M⁻¹ J_tᵀ) β + βᵀ J_t v*`` with ``v*`` the velocity without friction. The two
QPs alternate (staggered projections) until the impulses stop changing.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hybridopt.models import ContactModel
from hybridopt.simulation.buffered import Buffered
from hybridopt.simulation.records import Event, InputSignal, Trajectory, ZeroInput

#: staggered-projection rounds fused with a step's first stage into one call
FUSED_ROUNDS = 3
#: re-linearizations of an implicit step in one call; sequential implicit steps in one call
IMPLICIT_BLOCK = 8
STEPS_PER_CALL = 25


@dataclass
class QPOptions:
    """Step length, QP solver plugin and friction iteration controls."""

    h: float = 0.01
    #: any casadi conic plugin: qrqp, qpoases, osqp, daqp, proxqp, ...; qrqp (CasADi's own dense
    #: active-set QP) solves these small strictly convex QPs to the same impulses as qpOASES
    #: in a third of the time (docs/benchmarks.md)
    solver: str = "qrqp"
    friction: bool = True
    friction_iters: int = 100
    friction_tol: float = 1e-12
    contact_tol: float = 1e-12  # an impulse above this counts as an active contact
    implicit: bool = False  # M, forces, Jacobians at the step's end (fixed-point QPs)
    implicit_iters: int = 50
    implicit_tol: float = 1e-12


@dataclass
class StepResult:
    """One step: new q, v, normal and tangential impulses (per contact), friction iterations."""

    q: np.ndarray
    v: np.ndarray
    impulse_normal: np.ndarray
    impulse_tangent: np.ndarray
    iterations: int


def _libc_fflush() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout (qpOASES prints a banner when it is constructed)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            try:
                yield
            finally:
                _libc_fflush()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _solver_options(name: str) -> dict:
    if name == "qpoases":
        return {"printLevel": "none", "error_on_fail": True}
    if name == "osqp":
        return {"osqp": {"verbose": False, "eps_abs": 1e-12, "eps_rel": 1e-12, "polish": False,
                         "max_iter": 200000}, "error_on_fail": True}
    if name == "qrqp":
        return {"print_iter": False, "print_header": False, "error_on_fail": True}
    if name == "proxqp":
        return {"proxqp": {"eps_abs": 1e-12}, "error_on_fail": True}
    return {"error_on_fail": True}


class TimeStepper:
    """The QP time-stepping scheme for one bound contact model."""

    def __init__(self, model: ContactModel, options: QPOptions | None = None):
        if model.param_values is None and model.param_names:
            raise ValueError("bind() the contact model before simulating it")
        if model.mass is None or model.forces is None:
            raise ValueError("the contact model needs a mass matrix and forces")
        self.model = model
        self.opt = options or QPOptions()
        q, v, u = model.q, model.v, model.u
        self.contact_names = list(model.contacts)
        phi = ca.vertcat(*[c.distance for c in model.contacts.values()])
        self.friction_names = [
            n for n, c in model.contacts.items()
            if self.opt.friction and c.tangent is not None and c.friction is not None
        ]
        tang = ca.vertcat(*[model.contacts[n].tangent for n in self.friction_names]) \
            if self.friction_names else ca.SX(0, 1)
        self.mu = np.array([float(model.contacts[n].friction) for n in self.friction_names])
        self.nq, self.nc, self.nf = model.nq, len(self.contact_names), len(self.friction_names)
        self.fun = ca.Function(
            "contact_terms", [q, v, u],
            [model.mass, model.forces, phi, ca.jacobian(phi, q), ca.jacobian(tang, q)],
            ["q", "v", "u"], ["M", "F", "phi", "Jn", "Jt"])
        self.phi = ca.Function("phi", [q], [phi])
        with _quiet_stdout():
            self._build_solvers()

    def _build_solvers(self) -> None:
        sp_h = ca.Sparsity.dense(self.nq, self.nq)
        self.normal_qp = ca.conic("normal_step", self.opt.solver,
                                  {"h": sp_h, "a": ca.Sparsity.dense(self.nc, self.nq)},
                                  _solver_options(self.opt.solver))
        self.friction_qp = None
        if self.nf:
            self.friction_qp = ca.conic("friction_step", self.opt.solver,
                                        {"h": ca.Sparsity.dense(self.nf, self.nf),
                                         "a": ca.Sparsity(0, self.nf)},
                                        _solver_options(self.opt.solver))
        self._build_fused()
        # solver memory is created on the first call: make that call here, silenced
        self.normal_qp(h=np.eye(self.nq), g=np.zeros(self.nq), a=np.zeros((self.nc, self.nq)),
                       lba=np.full(self.nc, -np.inf), uba=np.full(self.nc, np.inf))
        if self.friction_qp is not None:
            self.friction_qp(h=np.eye(self.nf), g=np.zeros(self.nf), lbx=-np.ones(self.nf),
                             ubx=np.ones(self.nf))

    def _build_fused(self) -> None:
        """One Function per stage of a step, packed arguments (a CasADi call from Python costs
        ~10× the small QP): ``first`` = the terms at the linearization point and the normal QP,
        ``friction`` = one staggered-projection round (the friction QP, then the normal QP)."""
        nq, nc, nf, h = self.nq, self.nc, self.nf, self.opt.h
        q, v, ql, vl = (ca.MX.sym(n, nq) for n in ("q", "v", "q_lin", "v_lin"))
        u = ca.MX.sym("u", self.model.nu)
        M, F, phi_lin, Jn, Jt = self.fun(ql, vl, u)
        phi = phi_lin + ca.mtimes(Jn, q - ql)
        p0 = ca.mtimes(M, v) + h * F
        v_new, lam = self._normal_mx(M, p0, phi, Jn)
        data = ca.vertcat(ca.vec(M), p0, phi, ca.vec(Jn), ca.vec(Jt))
        self._buffered: dict = {}  # by Function name (or key): the buffered calls
        self._maps: dict[tuple[str, int], ca.Function] = {}
        self._first = ca.Function("first_step", [ca.vertcat(q, v, ql, vl, u)], [ca.vertcat(v_new, lam, data)])
        self._friction = None
        if nf:
            d, lam_in = ca.MX.sym("data", data.numel()), ca.MX.sym("lam", nc)
            i = 0
            M = ca.reshape(d[i:i + nq * nq], nq, nq)
            i += nq * nq
            p0, i = d[i:i + nq], i + nq
            phi, i = d[i:i + nc], i + nc
            Jn = ca.reshape(d[i:i + nc * nq], nc, nq)
            i += nc * nq
            Jt = ca.reshape(d[i:i + nf * nq], nf, nq)
            v_star = ca.solve(M, p0 + ca.mtimes(Jn.T, lam_in))
            idx = [self.contact_names.index(n) for n in self.friction_names]
            bound = ca.DM(self.mu) * lam_in[idx]
            H = ca.mtimes(Jt, ca.solve(M, Jt.T))
            beta = self.friction_qp(h=H, g=ca.mtimes(Jt, v_star), a=ca.DM(0, nf), lba=ca.DM(0, 1),
                                    uba=ca.DM(0, 1), lbx=-bound, ubx=bound)["x"]
            v_new, lam = self._normal_mx(M, p0 + ca.mtimes(Jt.T, beta), phi, Jn)
            self._friction = ca.Function("friction_round", [ca.vertcat(d, lam_in)],
                                         [ca.vertcat(beta, v_new, lam)])
            # the first stage and the first rounds in one call (a step mostly needs two rounds);
            # a round after the impulses settled is skipped (a Switch) and leaves them as they were
            st = ca.MX.sym("state", nq + nc + nf + 2)  # [v; lam; beta; iters; done]
            d_in, k_in = ca.MX.sym("data", data.numel()), ca.MX.sym("k")
            lam_s, beta_s = st[nq:nq + nc], st[nq + nc:nq + nc + nf]
            r = self._friction(ca.vertcat(d_in, lam_s))
            beta_new, v_r, lam_new = r[:nf], r[nf:nf + nq], r[nf + nq:]
            change = ca.mmax(ca.fabs(beta_new - beta_s)) + ca.mmax(ca.fabs(lam_new - lam_s))
            settled = change <= self.opt.friction_tol * ca.fmax(1.0, ca.mmax(ca.fabs(lam_new)))
            one = ca.Function("friction_round_step", [st, d_in, k_in],
                              [ca.vertcat(v_r, lam_new, beta_new, k_in, settled)])
            rest = ca.Function("friction_settled", [st, d_in, k_in], [st])
            maybe = ca.Function.if_else("maybe_friction_round", one, rest)
            a = ca.MX.sym("a", self._first.size1_in(0))
            out = self._first(a)
            data = out[nq + nc:]
            state = ca.vertcat(out[:nq + nc], ca.MX.zeros(nf), 0, 0)
            for k in range(1, min(FUSED_ROUNDS, self.opt.friction_iters) + 1):
                state = maybe(state[-1] == 0, state, data, k)
            self._outer = ca.Function("step_rounds", [a], [ca.vertcat(state, data)])
            if self.opt.implicit:
                self._build_implicit()

    def _build_implicit(self) -> None:
        """``IMPLICIT_BLOCK`` re-linearizations of the implicit step in one call: each is a
        ``step_rounds`` call and the convergence test of :meth:`step`; the rest of the block is
        skipped (a Switch) once v⁺ converged, the budget ``left`` is spent, or the friction
        rounds did not settle (that iteration is then :meth:`step`'s own, more rounds a call).

        State ``[q_lin; v_lin; v; lam; beta; iters; converged; unsettled; count]``."""
        nq, nc, nf, h, tol = self.nq, self.nc, self.nf, self.opt.h, self.opt.implicit_tol
        n_s = 3 * nq + nc + nf + 4
        s, q, v = ca.MX.sym("s", n_s), ca.MX.sym("q", nq), ca.MX.sym("v", nq)
        u, left = ca.MX.sym("u", self.model.nu), ca.MX.sym("left")
        q_lin, v_lin, count = s[:nq], s[nq:2 * nq], s[-1]
        out = self._outer(ca.vertcat(q, v, q_lin, v_lin, u))
        v_new, lam = out[:nq], out[nq:nq + nc]
        beta, iters, done = out[nq + nc:nq + nc + nf], out[nq + nc + nf], out[nq + nc + nf + 1]
        change = ca.mmax(ca.fabs(v_new - v_lin))
        conv = change <= tol * ca.fmax(1.0, ca.mmax(ca.fabs(v_new)))
        stepped = ca.vertcat(q + h * v_new, v_new, v_new, lam, beta, iters, conv, 0, count + 1)
        unsettled = ca.vertcat(s[:-3], 0, 1, count)
        one = ca.Function("implicit_iteration", [s, q, v, u, left],
                          [ca.if_else(done, stepped, unsettled)])
        rest = ca.Function("implicit_rest", [s, q, v, u, left], [s])
        maybe = ca.Function.if_else("maybe_implicit_iteration", one, rest)
        state = s
        for _ in range(IMPLICIT_BLOCK):
            go = ca.logic_and(ca.logic_and(state[-3] == 0, state[-2] == 0), state[-1] < left)
            state = maybe(go, state, q, v, u, left)
        self._implicit = ca.Function("implicit_block", [s, q, v, u, left], [state])
        # a sequence of steps, each the first implicit block from (qₙ, vₙ), in one call; a step
        # that did not converge in it is left to step() (x = [q; v; stopped])
        x, us, valid = ca.MX.sym("x", 2 * nq + 1), ca.MX.sym("u", self.model.nu), ca.MX.sym("valid")
        qx, vx = x[:nq], x[nq:2 * nq]
        sb = self._implicit(ca.vertcat(qx, vx, ca.MX.zeros(n_s - 2 * nq)), qx, vx, us,
                            float(self.opt.implicit_iters))
        conv, v_new, lam = sb[-3], sb[2 * nq:3 * nq], sb[3 * nq:3 * nq + nc]
        run = ca.Function("qp_step_run", [x, us], [
            ca.if_else(conv, ca.vertcat(qx + h * v_new, v_new, 0), ca.vertcat(qx, vx, 1)),
            ca.vertcat(lam, conv)])
        skip = ca.Function("qp_step_skip", [x, us], [x, ca.MX.zeros(nc + 1)])
        maybe = ca.Function.if_else("maybe_qp_step", run, skip)
        xo, oo = maybe(ca.logic_and(x[-1] == 0, valid > 0), x, us)
        self._sequence = ca.Function("qp_step", [x, us, valid], [xo, oo]).mapaccum("qp_steps", STEPS_PER_CALL)

    def _normal_mx(self, M: ca.MX, b: ca.MX, phi: ca.MX, Jn: ca.MX) -> tuple[ca.MX, ca.MX]:
        """The normal QP of :meth:`_normal` in a CasADi graph."""
        nq, nc = self.nq, self.nc
        sol = self.normal_qp(h=M, g=-b, a=Jn, lba=-phi / self.opt.h, uba=ca.DM.inf(nc),
                             lbx=-ca.DM.inf(nq), ubx=ca.DM.inf(nq))
        return sol["x"], ca.fmax(-sol["lam_a"], 0.0)

    def terms(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """Return M, F, φ, J_n, J_t at (q, v, u) as numpy arrays."""
        out = self.fun(q, v, u)
        M, F, phi, Jn, Jt = (np.array(o, dtype=float) for o in out)
        return M, F.ravel(), phi.ravel(), Jn.reshape(self.nc, self.nq), Jt.reshape(self.nf, self.nq)

    def _normal(self, M, b, phi, Jn, h) -> tuple[np.ndarray, np.ndarray]:
        """min ½vᵀMv − vᵀb s.t. φ/h + J_n v ≥ 0; return v and the normal impulses (multipliers)."""
        sol = self.normal_qp(h=M, g=-b, a=Jn, lba=-phi / h, uba=np.full(self.nc, np.inf),
                             lbx=np.full(self.nq, -np.inf), ubx=np.full(self.nq, np.inf))
        v = np.array(sol["x"]).ravel()
        lam = -np.array(sol["lam_a"]).ravel()  # casadi: L = f + lam_aᵀ(A v); impulse = −lam_a
        return v, np.maximum(lam, 0.0)

    def _tangent(self, M, v_star, Jt, bound) -> np.ndarray:
        """min over |β| ≤ bound of the kinetic energy after adding J_tᵀβ to the momentum."""
        Minv_JtT = np.linalg.solve(M, Jt.T)
        H = Jt @ Minv_JtT
        sol = self.friction_qp(h=H, g=Jt @ v_star, a=ca.DM(0, self.nf), lba=ca.DM(0, 1),
                               uba=ca.DM(0, 1), lbx=-bound, ubx=bound)
        return np.array(sol["x"]).ravel()

    def step(self, q: np.ndarray, v: np.ndarray, u: np.ndarray,
             guess: tuple[np.ndarray, np.ndarray] | None = None) -> StepResult:
        """Advance one backward-Euler step of length h from (q, v) with input u.

        Explicit (default): M, forces and Jacobians at (qₙ, vₙ), as the QP above. Implicit
        (``implicit=True``): at the step's end (q⁺, v⁺), as the contact-implicit NLP does — the
        QP is re-linearized at the last iterate, with φ(q⁺) ≈ φ(q̂) + J(q̂)(qₙ + h v − q̂), until
        v⁺ stops changing; the first iterate is (qₙ, vₙ), or ``guess`` (a plan's next knot).
        """
        h = self.opt.h
        q_lin, v_lin = (q, v) if guess is None or not self.opt.implicit else guess
        outer = self.opt.implicit_iters if self.opt.implicit else 1
        u = np.asarray(u, dtype=float).ravel()
        if self.opt.implicit and self.nf and getattr(self, "_implicit", None) is not None:
            return self._step_blocks(q, v, u, q_lin, v_lin, outer)
        for _ in range(outer):
            v_new, lam, beta, iters = self._solve_fused(np.concatenate([q, v, q_lin, v_lin, u]))
            change = float(np.max(np.abs(v_new - v_lin), initial=0.0))
            q_lin, v_lin = q + h * v_new, v_new
            if change <= self.opt.implicit_tol * max(1.0, float(np.max(np.abs(v_new), initial=0.0))):
                break
        tangent = np.zeros(self.nc)
        for k, n in enumerate(self.friction_names):
            tangent[self.contact_names.index(n)] = beta[k]
        return StepResult(q + h * v_new, v_new, lam, tangent, iters)

    def _step_blocks(self, q: np.ndarray, v: np.ndarray, u: np.ndarray, q_lin: np.ndarray,
                     v_lin: np.ndarray, outer: int) -> StepResult:
        """:meth:`step`'s implicit iterations, ``IMPLICIT_BLOCK`` a call (:meth:`_build_implicit`);
        an iteration whose friction rounds did not settle in the fused ones runs as in :meth:`step`."""
        nq, nc, nf, h = self.nq, self.nc, self.nf, self.opt.h
        s = np.zeros(3 * nq + nc + nf + 4)
        s[:nq], s[nq:2 * nq] = q_lin, v_lin
        done = 0
        while True:
            b = self._buffered.get("implicit_block")
            if b is None:
                b = self._buffered["implicit_block"] = Buffered(self._implicit)
                with _quiet_stdout():
                    b.evaluate(s, q, v, u, float(outer - done))
            else:
                b.evaluate(s, q, v, u, float(outer - done))
            s = b.res[0].copy()
            done += int(s[-1])
            s[-1] = 0.0
            if s[-3] or done >= outer:  # converged, or the iterations spent
                break
            if s[-2]:  # an iteration whose friction needs more rounds: as step() takes it
                q_lin, v_lin = s[:nq], s[nq:2 * nq]
                v_new, lam, beta, iters = self._solve_fused(np.concatenate([q, v, q_lin, v_lin, u]))
                change = float(np.max(np.abs(v_new - v_lin), initial=0.0))
                done += 1
                s[:nq], s[nq:2 * nq], s[2 * nq:3 * nq] = q + h * v_new, v_new, v_new
                s[3 * nq:3 * nq + nc], s[3 * nq + nc:3 * nq + nc + nf], s[-4] = lam, beta, iters
                s[-2] = 0.0
                if change <= self.opt.implicit_tol * max(1.0, float(np.max(np.abs(v_new), initial=0.0))) \
                        or done >= outer:
                    break
        v_new, lam = s[2 * nq:3 * nq], s[3 * nq:3 * nq + nc]
        beta, iters = s[3 * nq + nc:3 * nq + nc + nf], int(s[-4])
        tangent = np.zeros(self.nc)
        for k, n in enumerate(self.friction_names):
            tangent[self.contact_names.index(n)] = beta[k]
        return StepResult(q + h * v_new, v_new.copy(), lam.copy(), tangent, iters)

    def run_steps(self, q0: np.ndarray, v0: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Take :meth:`step` from (q0, v0) with the inputs U[:, n] one after the other: return the
        states after each step (2nq × (N + 1), the first column the start) and the normal
        impulses (nc × N). Implicit steps run ``STEPS_PER_CALL`` a call (each the first implicit
        block of :meth:`step`); a step that needs more is :meth:`step`'s own."""
        nq, nc, nu = self.nq, self.nc, self.model.nu
        N = U.shape[1]
        X = np.empty((2 * nq, N + 1))
        X[:nq, 0], X[nq:, 0] = q0, v0
        imp = np.empty((nc, N))
        n = 0
        seq = getattr(self, "_sequence", None)
        while n < N:
            if seq is not None:
                k = min(STEPS_PER_CALL, N - n)
                Uc = np.zeros((nu, STEPS_PER_CALL))
                Uc[:, :k] = U[:, n:n + k]
                valid = np.zeros(STEPS_PER_CALL)
                valid[:k] = 1.0
                b = self._buffered.get("qp_steps")
                if b is None:
                    b = self._buffered["qp_steps"] = Buffered(seq)
                    with _quiet_stdout():
                        Xc, Oc = b(np.r_[X[:, n], 0.0], Uc, valid)
                else:
                    Xc, Oc = b(np.r_[X[:, n], 0.0], Uc, valid)
                ok = Oc[nc, :k] > 0
                m = k if ok.all() else int(np.argmin(ok))  # steps taken before the first left over
                X[:, n + 1:n + 1 + m], imp[:, n:n + m] = Xc[:2 * nq, :m], Oc[:nc, :m]
                n += m
                if n >= N or m == k:
                    continue
            res = self.step(X[:nq, n], X[nq:, n], U[:, n])
            X[:nq, n + 1], X[nq:, n + 1], imp[:, n] = res.q, res.v, res.impulse_normal
            n += 1
        return X, imp

    def step_many(self, Q: np.ndarray, V: np.ndarray, U: np.ndarray,
                  guess: tuple[np.ndarray, np.ndarray] | None = None) -> list[StepResult]:
        """:meth:`step` from every column of (Q, V, U) at once (independent steps, e.g. each
        from a plan's knot): each stage of all steps in one mapped call, every column iterated
        exactly as :meth:`step` iterates it (converged columns keep their values)."""
        nq, nc, nf, h, opt = self.nq, self.nc, self.nf, self.opt.h, self.opt
        N = Q.shape[1]
        U = np.asarray(U, float).reshape(self.model.nu, N)
        QL, VL = (Q, V) if guess is None or not opt.implicit else guess
        QL, VL = np.array(QL, float), np.array(VL, float)
        first = self._mapped(self._skippable(self._first), N)  # a column not iterating is skipped
        friction = self._mapped(self._skippable(self._friction), N) if nf else None
        v_out, lam_out = np.zeros((nq, N)), np.zeros((nc, N))
        beta_out, it_out = np.zeros((nf, N)), np.zeros(N, dtype=int)
        todo = np.ones(N, dtype=bool)
        for _ in range(opt.implicit_iters if opt.implicit else 1):
            out = self._call(first, todo.astype(float), np.vstack([Q, V, QL, VL, U]))
            v_new, lam, data = out[:nq], out[nq:nq + nc], out[nq + nc:]
            beta = np.zeros((nf, N))
            iters = np.zeros(N, dtype=int)
            rounds = todo.copy() if nf else np.zeros(N, dtype=bool)
            for k in range(1, opt.friction_iters + 1):
                if not rounds.any():
                    break
                r = self._call(friction, rounds.astype(float), np.vstack([data, lam]))
                beta_new, v_r, lam_new = r[:nf], r[nf:nf + nq], r[nf + nq:]
                change = (np.max(np.abs(beta_new - beta), axis=0, initial=0.0)
                          + np.max(np.abs(lam_new - lam), axis=0, initial=0.0))
                c = rounds  # the columns still in their friction rounds take this round
                beta[:, c], v_new[:, c], lam[:, c], iters[c] = beta_new[:, c], v_r[:, c], lam_new[:, c], k
                rounds = rounds & ~(change <= opt.friction_tol * np.maximum(
                    1.0, np.max(np.abs(lam), axis=0, initial=0.0)))
            change = np.max(np.abs(v_new - VL), axis=0, initial=0.0)
            c = todo
            v_out[:, c], lam_out[:, c], beta_out[:, c] = v_new[:, c], lam[:, c], beta[:, c]
            it_out[c] = iters[c]
            QL[:, c], VL[:, c] = Q[:, c] + h * v_new[:, c], v_new[:, c]
            todo = todo & ~(change <= opt.implicit_tol * np.maximum(
                1.0, np.max(np.abs(v_new), axis=0, initial=0.0)))
            if not todo.any():
                break
        results = []
        for n in range(N):
            tangent = np.zeros(nc)
            for k, name in enumerate(self.friction_names):
                tangent[self.contact_names.index(name)] = beta_out[k, n]
            results.append(StepResult(Q[:, n] + h * v_out[:, n], v_out[:, n], lam_out[:, n], tangent,
                                      int(it_out[n])))
        return results

    def _mapped(self, fn: ca.Function, n: int) -> ca.Function:
        key = (fn.name(), n)
        if key not in self._maps:
            self._maps[key] = fn.map(n)
        return self._maps[key]

    def phi_at(self, Q: np.ndarray) -> np.ndarray:
        """Return the contact distances at every column of Q (nc × n), one buffered mapped call."""
        n = Q.shape[1]
        key = ("phi map", n)
        b = self._buffered.get(key)
        if b is None:
            b = self._buffered[key] = Buffered(self.phi.map(n))
        return b.first(Q).reshape(self.nc, n)

    def _skippable(self, fn: ca.Function) -> ca.Function:
        """Return (c, a) ↦ fn(a) if c else 0 (a Switch: a column of a mapped call that is not
        iterating any more costs no QP)."""
        key = ("skippable", fn.name())
        if key not in self._maps:
            a = ca.MX.sym("a", fn.size1_in(0))
            run = ca.Function(f"{fn.name()}_run", [a], [ca.densify(fn(a))])
            skip = ca.Function(f"{fn.name()}_skip", [a], [ca.densify(ca.MX.zeros(fn.size1_out(0), 1))])
            self._maps[key] = ca.Function.if_else(f"maybe_{fn.name()}", run, skip)
        return self._maps[key]

    def _call(self, fn: ca.Function, *args: np.ndarray) -> np.ndarray:
        """Call a fused Function through bound buffers (:class:`~.buffered.Buffered`, its own QP
        instances); its first call, which creates them (qpOASES prints a banner), silenced."""
        b = self._buffered.get(fn.name())
        if b is None:
            b = self._buffered[fn.name()] = Buffered(fn)
            with _quiet_stdout():
                return b.first(*args)
        return b.first(*args)

    def _solve_fused(self, args: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """:meth:`_solve` by the fused Functions: the normal QP, then friction rounds until the
        impulses settle (the same iteration and test)."""
        nq, nc, nf = self.nq, self.nc, self.nf
        if not nf:
            out = self._call(self._first, args).ravel()
            return out[:nq], out[nq:nq + nc], np.zeros(0), 0
        out = self._call(self._outer, args).ravel()
        i = nq + nc + nf
        v_new, lam, beta, iters, done, data = (out[:nq], out[nq:nq + nc], out[nq + nc:i], int(out[i]),
                                               out[i + 1], out[i + 2:])
        if not done:  # more rounds, one a call
            first_round = iters + 1
            for iters in range(first_round, self.opt.friction_iters + 1):  # noqa: B007 (reported below)
                r = self._call(self._friction, np.concatenate([data, lam])).ravel()
                beta_new, v_new, lam_new = r[:nf], r[nf:nf + nq], r[nf + nq:]
                settled = self._settled(beta, beta_new, lam, lam_new)
                beta, lam = beta_new, lam_new
                if settled:
                    break
        return v_new, lam, beta, iters

    def _solve(self, M, p0, phi, Jn, Jt) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Normal QP, then alternate friction and normal QPs until the impulses settle."""
        h = self.opt.h
        beta = np.zeros(self.nf)
        v_new, lam = self._normal(M, p0, phi, Jn, h)
        iters = 0
        if self.nf:
            for iters in range(1, self.opt.friction_iters + 1):  # noqa: B007 (reported below)
                v_star = np.linalg.solve(M, p0 + Jn.T @ lam)
                bound = self.mu * lam[[self.contact_names.index(n) for n in self.friction_names]]
                beta_new = self._tangent(M, v_star, Jt, bound)
                v_new, lam_new = self._normal(M, p0 + Jt.T @ beta_new, phi, Jn, h)
                settled = self._settled(beta, beta_new, lam, lam_new)
                beta, lam = beta_new, lam_new
                if settled:
                    break
        return v_new, lam, beta, iters

    def _settled(self, beta, beta_new, lam, lam_new) -> bool:
        """Whether a friction round left the impulses in place: the change of both within
        ``friction_tol`` relative to the new normal impulses (at least 1)."""
        change = np.max(np.abs(beta_new - beta), initial=0.0) + np.max(np.abs(lam_new - lam), initial=0.0)
        return bool(change <= self.opt.friction_tol * max(1.0, np.max(np.abs(lam_new), initial=0.0)))


def simulate_time_stepping(
    model: ContactModel,
    q0: np.ndarray,
    v0: np.ndarray,
    duration: float,
    inputs: InputSignal | None = None,
    options: QPOptions | None = None,
    t0: float = 0.0,
) -> Trajectory:
    """Simulate ``duration`` seconds by QP steps; rows per step, contact forces as extra columns."""
    stepper = TimeStepper(model, options)
    h = stepper.opt.h
    n = max(1, int(math.ceil(duration / h - 1e-9)))
    inputs = inputs or ZeroInput(model.nu)
    q = np.asarray(q0, dtype=float).ravel().copy()
    v = np.asarray(v0, dtype=float).ravel().copy()
    nc = stepper.nc
    ts, modes, xs, us = [], [], [], []
    imp_n = np.full((n + 1, nc), np.nan)  # row k: the step from t_k; the last row has none
    imp_t = np.full((n + 1, nc), np.nan)
    events: list[Event] = []
    prev = "free"
    for k in range(n + 1):
        t = t0 + k * h
        u = np.asarray(inputs(t), dtype=float).ravel()
        ts.append(t)
        xs.append(np.concatenate([q, v]))
        us.append(u)
        if k == n:
            modes.append(prev)
            break
        res = stepper.step(q, v, u)
        imp_n[k], imp_t[k] = res.impulse_normal, res.impulse_tangent
        active = [c for c, lam in zip(stepper.contact_names, res.impulse_normal)
                  if lam > stepper.opt.contact_tol]
        mode = model.contact_label(active)
        if k > 0 and mode != prev:
            events.append(Event(t, None, prev, mode, "contact"))
        modes.append(mode)
        prev = mode
        q, v = res.q, res.v
    extra: dict[str, np.ndarray] = {}
    for j, c in enumerate(stepper.contact_names):
        extra[f"{c}.normal"] = imp_n[:, j] / h
        extra[f"{c}.tangent"] = imp_t[:, j] / h
    return Trajectory(
        state_names=list(model.state_names),
        input_names=list(model.input_names),
        t=np.array(ts),
        modes=modes,
        phases=np.zeros(len(ts), dtype=int),
        x=np.array(xs),
        u=np.array(us).reshape(len(ts), model.nu),
        events=events,
        extra=extra,
    )
