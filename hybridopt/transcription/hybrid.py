"""Multi-phase hybrid direct collocation: build the NLP of a mode sequence and invert it.

Phase p runs mode m_p for a duration T_p (fixed, or a decision variable in bounds) over N_p
intervals of length h_p = T_p / N_p, with states X_p and inputs U_p at every collocation point.

- dynamics: the scheme's defects with ``f_{m_p}`` vanish in every interval;
- guards: each guard in m_p's contact set is φ = 0 at every knot, each guard of m_p's domain
  (its ``domain``, else the guards of the transitions leaving it) φ ≥ 0; when m_p's dynamics
  keep a contact guard (∇φ·f ≡ 0, or its rate's), the rows that makes linearly dependent are
  left out (``invariants``: :mod:`~hybridopt.transcription.algebraic` by default — the defects
  the knot rows imply; or ``once``: φ only where the phase starts,
  :mod:`~hybridopt.transcription.invariants`);
- switch p → p+1 (modes a → b): φ_guard(x_p(end)) = 0 when the transition names a guard, and
  ``x_{p+1}(0) = g_ab(x_p(end))``; time is continuous, so t0_{p+1} = t0_p + T_p;
- boundary: ``initial``/``final`` bound the first/last point (the row a fixed final value the
  last phase already implies makes dependent is left out), ``periodic`` ties them (the long
  form, :class:`~hybridopt.transcription.periodic.Cycle`, may close through a jump and have
  free offsets, which are variables after all phases);
- path constraints of the model and of the file hold at every knot of the modes they name;
- cost: Σ_p h_p Σ_intervals Σ_j w_j L(x_j, u_j, t_j) + Φ(x(T), T) + c_T T.

The class that builds the NLP also unpacks Ipopt's answer into per-phase arrays, so the
reduction and its inverse cannot disagree about the layout.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel, PathConstraint
from hybridopt.output.files import TableCSV
from hybridopt.transcription.algebraic import SOLVER_DEFAULTS as ALGEBRAIC_SOLVER_DEFAULTS
from hybridopt.transcription.algebraic import PhaseRows
from hybridopt.transcription.algebraic import plan as algebraic_plan
from hybridopt.transcription.base import NLP, PhaseArrays
from hybridopt.transcription.base import boundary_value as _boundary_value
from hybridopt.transcription.base import midpoint as _midpoint
from hybridopt.transcription.invariants import HeldGuard, Invariants, final_given, start_given
from hybridopt.transcription.mechanical import entry_rows, leaving_function, switch_outputs
from hybridopt.transcription.periodic import Cycle, closing_map
from hybridopt.transcription.phase_templates import solver_form
from hybridopt.transcription.phases import Layout, Phases, PhaseSpec, PhaseTrajectory
from hybridopt.transcription.residuals import measure_hybrid
from hybridopt.transcription.rows import PhaseBlock, Rows
from hybridopt.transcription.schemes import Scheme, point_blocks
from hybridopt.transcription.table_guess import phase_samples

#: how a contact guard the mode's dynamics keep is imposed: "algebraic" (φ = 0 at every knot, the
#: defects that implies left out: :mod:`~hybridopt.transcription.algebraic`), "knots" (φ = 0 at
#: every knot and all defects: linearly dependent rows) or "once" (where the phase starts, and
#: implied final values left free: :mod:`~hybridopt.transcription.invariants`)
INVARIANTS = ("algebraic", "knots", "once")


class HybridTranscription:
    """The NLP of a mode sequence (variables, bounds, constraints, cost) and its inverse."""

    @classmethod
    def from_problem(cls, problem) -> HybridTranscription:
        """Return the multi-phase collocation NLP of a hybrid ``problem``."""
        return cls(problem.model, problem.phases, problem.scheme,
                   initial=problem.initial, final=problem.final, periodic=problem.periodic,
                   state_bounds=problem.state_bounds, input_bounds=problem.input_bounds,
                   constraints=problem.constraints, running=problem.running,
                   terminal=problem.terminal, T_symbol=problem.T_symbol,
                   time_weight=problem.time_weight, cycle=problem.cycle,
                   invariants=problem.invariants)

    @property
    def scheme_name(self) -> str:
        return self.scheme.name

    def __init__(
        self,
        model: HybridModel,
        phases: list[PhaseSpec],
        scheme: Scheme,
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
        cycle: Cycle | None = None,
        invariants: str = "algebraic",
    ):
        self.model = model
        self.phases = phases
        self.scheme = scheme
        self.initial, self.final, self.periodic = initial, final, periodic
        self.state_bounds, self.input_bounds = state_bounds, input_bounds
        self.constraints = constraints
        self.running, self.terminal, self.T_symbol = running, terminal, T_symbol
        self.time_weight = time_weight
        self.cycle = cycle
        self.nx, self.nu = model.nx, model.nu
        if invariants not in INVARIANTS:
            raise ValueError(f"invariants must be one of {INVARIANTS}, not {invariants!r}")
        self.invariant_rows = invariants
        self.invariants = Invariants(model)
        #: the algebraic rule's per-phase rows (invariants "algebraic"), and the Ipopt options
        #: the pipeline applies under the file's own (``solver:``)
        self.row_plan: list[PhaseRows] | None = None
        self.solver_defaults: dict[str, Any] = {}
        if invariants == "algebraic":
            self.row_plan = algebraic_plan(model, [ph.mode for ph in phases], [ph.knots for ph in phases],
                                           scheme.stride, self._fixed(initial), self._fixed(final),
                                           self.invariants)
            if not all(r.empty for r in self.row_plan):
                self.solver_defaults = dict(ALGEBRAIC_SOLVER_DEFAULTS)
        self._layout()
        self._build()

    # -- layout ------------------------------------------------------------------------------
    def _layout(self) -> None:
        s = self.scheme.stride
        offset = 0
        self.layouts: list[Layout] = []
        for ph in self.phases:
            M = ph.knots * s + 1
            xs = slice(offset, offset + self.nx * M)
            offset = xs.stop
            us = slice(offset, offset + self.nu * M)
            offset = us.stop
            T = None
            if ph.free:
                T = offset
                offset += 1
            self.layouts.append(Layout(xs, us, T, M))
        self.offset_index = {s: offset + k for k, s in enumerate(self.cycle.free if self.cycle else [])}
        offset += len(self.offset_index)
        self.n_variables = offset
        # fractions of the phase duration at each point, shared by all phases with equal meshes
        self._fractions = {}
        for ph in self.phases:
            key = (ph.knots, ph.mesh)
            if key not in self._fractions:
                if ph.mesh is None:
                    k = np.arange(ph.knots)[:, None] + self.scheme.tau[None, :-1]
                    self._fractions[key] = np.concatenate([k.ravel(), [ph.knots]]) / ph.knots
                else:
                    m = np.asarray(ph.mesh, float)
                    k = m[:-1, None] + np.diff(m)[:, None] * self.scheme.tau[None, :-1]
                    self._fractions[key] = np.concatenate([k.ravel(), [1.0]])

    def fractions(self, phase: PhaseSpec) -> np.ndarray:
        """Return each point's position in its phase as a fraction of the duration."""
        return self._fractions[(phase.knots, phase.mesh)]

    # -- building ----------------------------------------------------------------------------
    def _build(self) -> None:
        model = self.model
        w = ca.SX.sym("w", self.n_variables)
        lbw = np.full(self.n_variables, -np.inf)
        ubw = np.full(self.n_variables, np.inf)
        rows = Rows()
        add = rows.add

        xlo = np.array([self.state_bounds[n][0] for n in model.state_names])
        xhi = np.array([self.state_bounds[n][1] for n in model.state_names])
        ulo = np.array([self.input_bounds[n][0] for n in model.input_names])
        uhi = np.array([self.input_bounds[n][1] for n in model.input_names])

        Xs, Us = [], []
        t0 = ca.SX(0)
        phase_cost = ca.SX(0)
        #: per phase: its running cost (the NLP's cost is their sum, then ``cost_tail``)
        self.phase_costs: list[ca.SX] = []
        self._running_fns: dict[str, ca.Function] = {}  # per mode: named outputs take the mode's values
        #: per phase: the variables it owns (a range of w), its groups, and what makes two alike
        self.phase_blocks: list[PhaseBlock] = []
        for p, (ph, lay) in enumerate(zip(self.phases, self.layouts)):
            M = lay.points
            lbw[lay.x] = np.tile(xlo, M)
            ubw[lay.x] = np.tile(xhi, M)
            lbw[lay.u] = np.tile(ulo, M)
            ubw[lay.u] = np.tile(uhi, M)
            if lay.T is not None:
                lbw[lay.T], ubw[lay.T] = ph.duration_bounds()
            X, U, T = self._phase_symbols(p, w[lay.x.start:self._phase_end(p)])
            Xs.append(X)
            Us.append(U)
            first_call, first = len(rows.calls), rows.count
            self.phase_costs.append(self._phase_rows(p, add, X, U, T, t0))
            phase_cost = phase_cost + self.phase_costs[-1]
            prefix = f"phase {ph.index} ({ph.mode}) "
            key = (ph.mode, ph.knots, ph.mesh, None if lay.T is not None else float(ph.duration),
                   rows.signature(first_call, prefix))
            self.phase_blocks.append(PhaseBlock(lay.x.start, self._phase_end(p), first, rows.count, key))
            t0 = t0 + T

        # switches between consecutive phases
        for p in range(len(self.phases) - 1):
            a, b = self.phases[p].mode, self.phases[p + 1].mode
            xm, xp = Xs[p][:, -1], Xs[p + 1][:, 0]
            self._switch_rows(add, f"switch {p}->{p + 1}", a, b, xm, xp, Us[p + 1][:, 0],
                              [self.phases[p].knots], xp - model.jump_function(a, b)(xm))

        # a mechanical mode's contact holds (position, velocity) where the sequence starts,
        # unless the cycle closes through an impact (which establishes them, as every switch does)
        first_mode = self.phases[0].mode
        closing = (model.transitions[(self.phases[-1].mode, first_mode)]
                   if self.cycle is not None and self.cycle.jump else None)
        entry = None
        if closing is None or closing.holds != "all":
            entry = entry_rows(model, first_mode, self.initial, positions_only=closing is not None)
        if entry is not None:
            add(f"phase 0 ({first_mode}) contact holds", entry(Xs[0][:, 0]), 0.0, 0.0, [0])

        # boundary conditions: fixed values and bounds go on the variables themselves
        first, last = self.layouts[0], self.layouts[-1]
        for i, name in enumerate(model.state_names):
            if name in self.initial:
                lo, hi = self.initial[name]
                k = first.x.start + i
                lbw[k], ubw[k] = max(lbw[k], lo), min(ubw[k], hi)
            if name in self.final and not (self.invariant_rows == "once" and
                                           self._final_given(i, self.final[name])):
                lo, hi = self.final[name]
                k = last.x.start + self.nx * (last.points - 1) + i
                lbw[k], ubw[k] = max(lbw[k], lo), min(ubw[k], hi)
        if self.periodic:
            idx = [model.state_names.index(n) for n in self.periodic]
            off = np.array(list(self.periodic.values()))
            add("periodic", Xs[-1][idx, -1] - Xs[0][idx, 0], off, off, None, list(self.periodic))
        offsets = self._cycle_constraints(add, w, lbw, ubw, Xs, Us)

        T_total = t0
        #: the cost's terms after the phases' own, in the order they are added
        self.cost_tail: list[ca.SX] = []
        if self.terminal is not None:
            syms = self.cycle.offset_symbols() if self.cycle else []
            phi_T = ca.Function("Phi", [model.x, self.T_symbol, *syms],
                                [model.in_mode(self.terminal, self.phases[-1].mode)])
            self.cost_tail.append(phi_T(Xs[-1][:, -1], T_total, *offsets))
        if self.time_weight:
            self.cost_tail.append(self.time_weight * T_total)
        cost = phase_cost
        for term in self.cost_tail:
            cost = cost + term

        self.w = w
        self.f = cost
        self.g = rows.g()
        self.constraint_groups, self.constraint_index = rows.groups, rows.index
        self.lbw, self.ubw = lbw, ubw
        self.lbg, self.ubg = rows.lbg(), rows.ubg()
        self.n_constraints = self.g.numel()

    def _phase_end(self, p: int) -> int:
        """Return the index after phase ``p``'s last variable (its inputs, or its duration)."""
        lay = self.layouts[p]
        return lay.T + 1 if lay.T is not None else lay.u.stop

    def _phase_symbols(self, p: int, z: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Return phase ``p``'s states (nx × M), inputs (nu × M) and duration from ``z``, its
        variables in their order in w (states, inputs, then the duration when free)."""
        ph, lay = self.phases[p], self.layouts[p]
        M, o = lay.points, lay.x.start
        X = ca.reshape(z[lay.x.start - o:lay.x.stop - o], self.nx, M)
        U = ca.reshape(z[lay.u.start - o:lay.u.stop - o], self.nu, M)
        T = z[lay.T - o] if lay.T is not None else ca.SX(float(ph.duration))
        return X, U, T

    def _phase_rows(self, p: int, add, X: ca.SX, U: ca.SX, T: ca.SX, t0: ca.SX,
                    F: ca.SX | None = None, path: ca.SX | None = None) -> ca.SX:
        """Add phase ``p``'s own rows (defects, guards, path constraints) on its states ``X``,
        inputs ``U`` and duration ``T`` starting at time ``t0``; return its running cost.
        ``F``, ``path``: the dynamics' values at the points and the path constraints' at the
        knots, as given (symbols of a template), instead of computed from X and U."""
        model, scheme, s = self.model, self.scheme, self.scheme.stride
        ph, lay = self.phases[p], self.layouts[p]
        M, N = lay.points, ph.knots
        h = T / N if ph.mesh is None else ca.repmat(T * ca.DM(np.diff(ph.mesh)).T, self.nx, 1)
        hq = h if ph.mesh is None else h[0, :]  # the quadrature's interval lengths (1 × N)
        running_fn = None
        if self.running is not None:
            if ph.mode not in self._running_fns:
                self._running_fns[ph.mode] = ca.Function("L", [model.x, model.u, model.t],
                                                         [model.in_mode(self.running, ph.mode)])
            running_fn = self._running_fns[ph.mode]
        needs_t = running_fn is not None or bool(self.constraints) or bool(model.constraints)
        tpts = t0 + T * ca.DM(self.fractions(ph)).T if needs_t else None  # 1 × M

        # dynamics: one Function mapped over all points of the phase
        if F is None:
            F = model.mapped(model.dynamics_function(ph.mode), M)(X, U)
        names_x, intervals = list(model.state_names), np.arange(N)
        rows_p = self.row_plan[p] if self.row_plan else None
        for k, d in enumerate(scheme.defects(h, point_blocks(X, s, N), point_blocks(F, s, N))):
            keep = None
            if rows_p is not None and any(b == k for b, _, _ in rows_p.omit_defects):
                keep = np.ones((self.nx, N), bool)
                for _, i, j in (e for e in rows_p.omit_defects if e[0] == k):
                    keep[i, j] = False
            add(f"phase {ph.index} ({ph.mode}) defects[{k}]", d, 0.0, 0.0, intervals, names_x, keep)

        if scheme.first_input_free and self.nu:
            add(f"phase {ph.index} ({ph.mode}) first input", U[:, 0] - U[:, 1], 0.0, 0.0, [0],
                list(model.input_names))

        # guards at every knot
        knots = X[:, ::s]
        contact = model.modes[ph.mode].contact
        domain = set(model.domain_of(ph.mode))
        for gname in model.guards:
            if gname not in domain and gname not in contact:
                continue
            phi = model.mapped(model.guard_function(gname), N + 1)(knots)
            held = None
            if gname in contact:
                held = self.invariants.held(ph.mode, gname) if self.invariant_rows == "once" else \
                    HeldGuard(gname, 0, model.guard_function(gname))
            if held is not None and held.order > 0:
                for what, fn in ((gname, held.phi), (f"{gname} rate", held.rate)):
                    if fn is not None and not self._start_given(p, fn):
                        add(f"phase {ph.index} ({ph.mode}) guard {what} == 0 at the start", fn(X[:, 0]),
                            0.0, 0.0, [0])
            elif held is not None:
                keep = None
                if rows_p is not None and rows_p.omit_knots.get(gname):
                    keep = np.array([[k not in rows_p.omit_knots[gname] for k in range(N + 1)]])
                add(f"phase {ph.index} ({ph.mode}) guard {gname} == 0", phi, 0.0, 0.0, np.arange(N + 1),
                    keep=keep)
            else:
                add(f"phase {ph.index} ({ph.mode}) guard {gname} >= 0", phi, 0.0, np.inf,
                    np.arange(N + 1))

        for what, fn in (rows_p.start_rows if rows_p is not None else []):
            add(f"phase {ph.index} ({ph.mode}) guard {what} == 0 at the start", fn(X[:, 0]),
                0.0, 0.0, [0])

        # path constraints of the model and the file that apply in this mode
        cons = model.constraints_for(ph.mode, self.constraints)
        if cons:
            cf, lo, hi = model.path_function(cons)
            vals = cf.map(N + 1)(knots, U[:, ::s], tpts[:, ::s]) if path is None else path
            add(f"phase {ph.index} ({ph.mode}) path", vals, np.tile(lo, N + 1), np.tile(hi, N + 1),
                np.arange(N + 1), [c.label or "constraint" for c in cons])

        if running_fn is None:
            return ca.SX(0)
        Lv = running_fn.map(M)(X, U, tpts)
        return ca.sum2(scheme.quadrature(hq, point_blocks(Lv, s, N)))

    def _fixed(self, values: dict[str, tuple[float, float]]) -> dict[int, float]:
        """Return the fixed entries (lo == hi) of ``initial`` or ``final`` by state index."""
        return {i: values[n][0] for i, n in enumerate(self.model.state_names)
                if n in values and values[n][0] == values[n][1]}

    def _start_given(self, p: int, fn: ca.Function) -> bool:
        """Return whether ``fn(x) = 0`` where phase ``p`` starts follows from other rows or bounds."""
        return start_given(self.invariants, [ph.mode for ph in self.phases], p, fn, self._fixed(self.initial))

    def _final_given(self, i: int, bounds: tuple[float, float]) -> bool:
        """Return whether the last phase already pins state ``i`` at its fixed final value."""
        return final_given(self.invariants, [ph.mode for ph in self.phases], i, bounds,
                           self._fixed(self.initial))

    def _switch_rows(self, add, label: str, a: str, b: str, xm: ca.SX, xp: ca.SX, up: ca.SX,
                     end: list[int] | None = None, jump: ca.SX | None = None) -> None:
        """Add what the switch ``a -> b`` asks of x⁻ (the last point before it) and of x⁺, u⁺ (the
        first after): the guard φ(x⁻) = 0, the ``jump`` row x⁺ − g(x⁻) = 0 when given, the switch
        checks at x⁻ (e.g. several impacting contacts' distances) and, for a release, the released
        contacts' normal accelerations at (x⁺, u⁺) ≥ 0 (they must leave the ground)."""
        model = self.model
        tr = model.transitions[(a, b)]
        if tr.guard is not None:
            add(f"{label} guard {tr.guard}", model.guard_function(tr.guard)(xm), 0.0, 0.0, end)
        if jump is not None:
            add(f"{label} jump", jump, 0.0, 0.0, end, list(model.state_names))
        if tr.checks is not None:
            chk = ca.Function("chk", [model.x], [tr.checks])
            add(f"{label} checks", chk(xm), np.array(tr.checks_lo), np.array(tr.checks_hi), end)
        leaving = leaving_function(model, a, b)
        if leaving is not None:
            add(f"{label} release", leaving(xp, up), 0.0, np.inf, [0], list(tr.leaving_labels))

    def _cycle_constraints(self, add, w: ca.SX, lbw: np.ndarray, ubw: np.ndarray,
                           Xs: list[ca.SX], Us: list[ca.SX]) -> list[ca.SX]:
        """Add the long-form periodic rows (closing guard, ``g(x_T)[s] = x_0[s] + offset[s]``);
        return each listed state's offset (a variable or a number) for the terminal cost."""
        cycle = self.cycle
        if cycle is None:
            return []
        first, last = self.phases[0].mode, self.phases[-1].mode
        xT = Xs[-1][:, -1]
        if cycle.jump:  # its jump row is the periodic one below (g(x_T) against x_0 + offset)
            self._switch_rows(add, f"cycle {last}->{first}", last, first, xT, Xs[0][:, 0], Us[0][:, 0])
        post = closing_map(self.model, cycle, first, last)(xT)
        values: dict[str, ca.SX] = {}
        rows = []
        for s in cycle.symbols:
            if s in self.offset_index:
                k = self.offset_index[s]
                lbw[k], ubw[k] = cycle.offsets[s]
                values[s] = w[k]
            else:
                values[s] = ca.SX(float(cycle.offsets[s]))
        for s in cycle.states:
            i = self.model.state_names.index(s)
            rows.append(post[i] - Xs[0][i, 0] - values[s])
        offsets = list(values.values())
        if rows:
            add("periodic" + (" (through the jump)" if cycle.jump else ""), ca.vertcat(*rows), 0.0, 0.0)
        return offsets

    def offsets(self, w: np.ndarray) -> dict[str, float]:
        """Return the free periodic offsets held in an NLP vector, by state name."""
        w = np.asarray(w, float).ravel()
        return {s: float(w[k]) for s, k in self.offset_index.items()}

    # -- guesses -----------------------------------------------------------------------------
    def linear_guess(self) -> np.ndarray:
        """Return the spec's linear guess: states straight from initial to final, inputs mid-bounds."""
        durations = [ph.duration_guess() for ph in self.phases]
        total = sum(durations)
        x_start, x_end = np.zeros(self.nx), np.zeros(self.nx)
        for i, n in enumerate(self.model.state_names):
            a, b = _boundary_value(self.initial.get(n)), _boundary_value(self.final.get(n))
            if a is None and b is None:
                a = b = _midpoint(self.state_bounds[n])
            elif a is None:
                a = b
            elif b is None:
                b = a
            x_start[i], x_end[i] = a, b
        u_mid = np.array([_midpoint(self.input_bounds[n]) for n in self.model.input_names])
        trajs = []
        t0 = 0.0
        for ph, lay, T in zip(self.phases, self.layouts, durations):
            t = t0 + T * self.fractions(ph)
            frac = t / total if total > 0 else np.zeros_like(t)
            X = x_start[:, None] + (x_end - x_start)[:, None] * frac[None, :]
            U = np.tile(u_mid[:, None], (1, lay.points))
            trajs.append(PhaseTrajectory(ph.index, ph.mode, t, X, U, T, self.scheme.stride))
            t0 += T
        return self.pack(trajs)

    def pack(self, trajs: list[PhaseTrajectory]) -> np.ndarray:
        """Return the NLP vector holding per-phase arrays (clipped into the variable bounds)."""
        w = np.zeros(self.n_variables)
        for tr, lay in zip(trajs, self.layouts):
            w[lay.x] = np.asarray(tr.X, float).ravel(order="F")
            w[lay.u] = np.asarray(tr.U, float).ravel(order="F")
            if lay.T is not None:
                w[lay.T] = tr.duration
        if self.offset_index and trajs:
            # a free offset starts at what the guess itself implies, g(x_T)[s] − x_0[s]
            first, last = self.phases[0].mode, self.phases[-1].mode
            xT = np.asarray(trajs[-1].X, float)[:, -1]
            post = np.asarray(closing_map(self.model, self.cycle, first, last)(xT), float).ravel()
            x0 = np.asarray(trajs[0].X, float)[:, 0]
            for s, k in self.offset_index.items():
                i = self.model.state_names.index(s)
                w[k] = post[i] - x0[i]
        return np.clip(w, self.lbw, self.ubw)

    def unpack(self, w: np.ndarray) -> Phases:
        """Return per-phase arrays (and free periodic offsets) from an NLP vector (the inverse of
        :meth:`pack`)."""
        w = np.asarray(w, float).ravel()
        out = Phases(offsets=self.offsets(w))
        t0 = 0.0
        for ph, lay in zip(self.phases, self.layouts):
            M = lay.points
            X = w[lay.x].reshape((self.nx, M), order="F")
            U = w[lay.u].reshape((self.nu, M), order="F")
            T = float(w[lay.T]) if lay.T is not None else float(ph.duration)
            t = t0 + T * self.fractions(ph)
            out.append(PhaseTrajectory(ph.index, ph.mode, t, X, U, T, self.scheme.stride))
            t0 += T
        return out

    def guess_from_table(self, table: TableCSV, path: Path) -> np.ndarray:
        """Return the NLP start point interpolated from a solution table, phase by phase when
        it has as many phases as the problem (:mod:`~hybridopt.transcription.table_guess`)."""
        names = [*self.model.state_names, *self.model.input_names]
        return self.pack([self._trajectory(ph, V, dur) for ph, (V, dur) in
                          zip(self.phases, phase_samples(table, path, self.phases, self.fractions, names))])

    def with_knots(self, knots: list[int]) -> HybridTranscription:
        """Return the same problem on uniform meshes of ``knots`` intervals, phase by phase
        (the coarse grid of a coarse-to-fine start)."""
        phases = [replace(ph, knots=int(k), mesh=None) for ph, k in zip(self.phases, knots, strict=True)]
        return HybridTranscription(
            self.model, phases, self.scheme, initial=self.initial, final=self.final,
            periodic=self.periodic, state_bounds=self.state_bounds, input_bounds=self.input_bounds,
            constraints=self.constraints, running=self.running, terminal=self.terminal,
            T_symbol=self.T_symbol, time_weight=self.time_weight, cycle=self.cycle,
            invariants=self.invariant_rows)

    def guess_from_trajectory(self, trajs: Phases) -> np.ndarray:
        """Return the start point interpolated from another grid's solution of this problem:
        each phase's states and inputs linearly in normalized time through all of its points,
        its duration taken over (free offsets follow from the guess, as :meth:`pack` does)."""
        out = []
        for ph, src in zip(self.phases, trajs, strict=True):
            frac = (src.t - src.t[0]) / src.duration if src.duration > 0 else np.linspace(0, 1, len(src.t))
            V = np.vstack([src.X, src.U]) if self.nu else np.asarray(src.X)
            fine = self.fractions(ph)
            out.append(self._trajectory(ph, np.array([np.interp(fine, frac, v) for v in V]),
                                        float(src.duration)))
        return self.pack(out)

    def _trajectory(self, ph: PhaseSpec, V: np.ndarray, duration: float) -> PhaseTrajectory:
        return PhaseTrajectory(ph.index, ph.mode, duration * self.fractions(ph), V[:self.nx],
                               V[self.nx:], duration, self.scheme.stride)

    # -- the pipeline's view -----------------------------------------------------------------
    def nlp(self) -> NLP:
        return NLP(self.w, self.f, self.g, self.lbg, self.ubg, solver_form=self._solver_form)

    def _solver_form(self):
        """Return (once) the NLP with derivatives assembled from phase templates, or None."""
        if not hasattr(self, "_form"):
            self._form = solver_form(self)
        return self._form

    def residuals(self, trajs: Phases) -> dict[str, float]:
        return measure_hybrid(self.model, self.scheme, trajs, self.constraints, self.initial,
                              self.final, self.periodic, self.cycle, trajs.offsets).as_dict()

    def size_lines(self) -> list[str]:
        lines = [f"NLP       {self.n_variables} variables, {self.n_constraints} constraints"]
        kinds = len({b.key for b in self.phase_blocks})
        if kinds < len(self.phase_blocks):
            lines.append(f"          {len(self.phase_blocks)} phases of {kinds} kinds: derivatives "
                         "built once a kind")
        return lines

    def summary_fields(self, trajs: Phases) -> dict[str, Any]:
        out = {"phases": [{"phase": t.index, "mode": t.mode, "t0": float(t.t[0]),
                           "duration": t.duration, "knots": (len(t.t) - 1) // t.stride}
                          for t in trajs],
               "total_duration": float(sum(t.duration for t in trajs))}
        if trajs.offsets:
            out["periodic_offsets"] = trajs.offsets
        impacts = switch_outputs(self.model, trajs, closed=self.cycle is not None and self.cycle.jump)
        if impacts:
            out["impacts"] = impacts
        return out

    def phase_arrays(self, trajs: list[PhaseTrajectory]) -> list[PhaseArrays]:
        names_x, names_u = self.model.state_names, self.model.input_names
        out = []
        for t in trajs:
            k = t.knot_slice
            y = self.model.output_function(t.mode)
            extra = {}
            if y is not None:
                Y = np.asarray(y.map(t.X[:, k].shape[1])(t.X[:, k], t.U[:, k]), float)
                extra = {n: Y[i] for i, n in enumerate(self.model.outputs)}
            out.append(PhaseArrays(
                index=t.index, mode=t.mode, t=t.t[k],
                states={n: t.X[i, k] for i, n in enumerate(names_x)},
                inputs={n: t.U[i, k] for i, n in enumerate(names_u)},
                duration=t.duration, points_t=t.t, points_X=t.X, points_U=t.U, stride=t.stride,
                extra=extra))
        return out
