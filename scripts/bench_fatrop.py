"""Benchmark: fatrop on a stage-wise form of hybridopt's multi-phase collocation NLP, against Ipopt.

The stage form of a HybridTranscription (issue 14, "Structure"): one stage per knot of every
phase, so stage k of phase p holds

    state   s = (x_k, u_k, T_p, c)         (T_p only when the duration is free; c: see below)
    control v = (x_{k,1}, u_{k,1}, …, x_{k,s}, u_{k,s})   the interval's further points
                                                          (its last one is knot k+1)
    dynamics s_{k+1} = (x_{k,s}, u_{k,s}, T_p, c)         explicit gap closing
    path    the scheme's defects of interval k in (s, v), guards and path constraints at knot k

and the last knot of phase p is a stage whose control is (u_{p+1,0}, T_{p+1}) and whose
dynamics is the jump map, s_{p+1,0} = (g(x_{p,N}), u_{p+1,0}, T_{p+1}, c); the switch guard is a
path row there. The cost is the same quadrature, split by interval. A contact guard φ that the
mode's dynamics keep at zero (φ and φ̇ = ∇φ·f linear in x, ∇φ̇·f ≡ 0, checked symbolically) is
held where the phase starts only (φ = 0, and φ̇ = 0 unless the jump into the phase zeroes it),
not at every knot; a row that depends on bound-fixed variables only is dropped. What couples
distant stages is carried as states with c_{k+1} = c_k: the first knot's
states that a periodic row compares with the last (tied to x_0 by a row of stage 0), the free
periodic offsets, and, when a cost or constraint reads the time (or the terminal cost the total
time T), the phase's start time t0 (t0 ← t0 + T_p at each switch). A non-uniform mesh is not in
stage form here and is reported as such.

Each problem is solved three ways from the same start point (the transcription's own guess):
Ipopt on hybridopt's NLP, Ipopt on the stage NLP, fatrop (``structure_detection: manual``) on
the stage NLP; the stage solutions are mapped back and hybridopt's objective and constraint
violation are evaluated there.

    python scripts/bench_fatrop.py [--configs configs/hopper.yaml,...] [--knots 20,80,160]
                                   [--repeat 3] [--stage-ipopt-repeat 1] [--every-knot] [--fatrop JSON]
                                   [--json out.json] [--table out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import yaml

import hybridopt
from hybridopt.solve.guess import initial_point
from hybridopt.transcription.hybrid import HybridTranscription
from hybridopt.transcription.mechanical import entry_rows
from hybridopt.transcription.periodic import closing_map

ROOT = Path(__file__).resolve().parent.parent


class NotStageWise(Exception):
    """The problem has a feature this stage form does not carry."""


@dataclass
class Stage:
    s: ca.SX  # state
    v: ca.SX  # control (may be empty)
    lbs: np.ndarray
    ubs: np.ndarray
    lbv: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ubv: np.ndarray = field(default_factory=lambda: np.zeros(0))
    F: ca.SX | None = None  # dynamics s_next = F(s, v)
    rows: list = field(default_factory=list)  # (expr, lo, hi)
    cost: ca.SX = field(default_factory=lambda: ca.SX(0))


def _rows(v: ca.SX, a: int, b: int) -> ca.SX:
    """Return entries a … b−1 of a column as a column (SX slicing of a 1 × 1 is not)."""
    return ca.vertcat(ca.SX(0, 1), *[v[i] for i in range(a, b)])


def _is_zero(e: ca.SX) -> bool:
    e = ca.simplify(e)
    return bool(e.is_zero()) if e.numel() == 1 else all(bool(e[i].is_zero()) for i in range(e.numel()))


def _switch_rows(model, trn, x: ca.SX) -> list[tuple]:
    """Rows of a switch at the pre-switch state ``x``: its guard at zero, its checks in bounds."""
    rows = []
    if trn.guard is not None:
        rows.append((model.guard_function(trn.guard)(x), 0.0, 0.0))
    if trn.checks is not None:
        chk = ca.Function("chk", [model.x], [trn.checks])
        rows.append((chk(x), np.array(trn.checks_lo), np.array(trn.checks_hi)))
    return rows


def _held_by_dynamics(model, guard: str, mode: str) -> ca.SX | None:
    """Return φ̇ = ∇φ·f when φ and φ̇ are linear in x and φ̈ ≡ 0 in ``mode`` (so every collocation
    scheme keeps φ at zero from φ = φ̇ = 0 at the start); None otherwise."""
    x = model.x
    phi = model.guards[guard]
    f = model.modes[mode].rhs
    J = ca.jacobian(phi, x)
    if not J.is_constant() or ca.depends_on(J, model.u):
        return None
    dphi = ca.simplify(ca.mtimes(J, f))
    J2 = ca.jacobian(dphi, ca.vertcat(x, model.u))
    if not J2.is_constant():
        return None
    if not _is_zero(ca.mtimes(ca.jacobian(dphi, x), f)) or ca.depends_on(dphi, model.u):
        return None
    return dphi


class StageNLP:
    """The stage form of a HybridTranscription (see the module docstring)."""

    def __init__(self, tr: HybridTranscription, every_knot: bool = False):
        """``every_knot``: hold each contact guard at every knot, as hybridopt's NLP does."""
        model, scheme = tr.model, tr.scheme
        if any(ph.mesh is not None for ph in tr.phases):
            raise NotStageWise("non-uniform mesh")
        self.tr = tr
        nx, nu, s = model.nx, model.nu, scheme.stride
        self.nx, self.nu, self.stride = nx, nu, s
        P = len(tr.phases)
        first_mode, last_mode = tr.phases[0].mode, tr.phases[-1].mode
        cycle = tr.cycle
        # what every stage carries unchanged (x_{k+1} = x_k rows): the first knot's states that
        # a periodic row compares with the last, the free periodic offsets, and the phase's
        # start time t0 when a cost or constraint needs the time
        if tr.periodic:
            tied = [model.state_names.index(n) for n in tr.periodic]
        elif cycle is not None:
            tied = [model.state_names.index(n) for n in cycle.states]
        else:
            tied = []
        free_offsets = list(tr.offset_index)
        t_dep = [tr.running] + [c.expr for c in model.constraints + tr.constraints]
        needs_t = any(e is not None and ca.depends_on(e, model.t) for e in t_dep) or bool(
            tr.time_weight) or (tr.terminal is not None and ca.depends_on(tr.terminal, tr.T_symbol))
        self.tied, self.free_offsets, self.needs_t = tied, free_offsets, needs_t
        nc = len(tied) + len(free_offsets) + int(needs_t)
        xlo = np.array([tr.state_bounds[n][0] for n in model.state_names])
        xhi = np.array([tr.state_bounds[n][1] for n in model.state_names])
        ulo = np.array([tr.input_bounds[n][0] for n in model.input_names])
        uhi = np.array([tr.input_bounds[n][1] for n in model.input_names])
        stages: list[Stage] = []
        self.index: list[tuple[int, int]] = []  # (phase, knot) of each stage
        for p, ph in enumerate(tr.phases):
            N = ph.knots
            f = model.dynamics_function(ph.mode)
            L = (ca.Function("L", [model.x, model.u, model.t], [model.in_mode(tr.running, ph.mode)])
                 if tr.running is not None else None)
            cons = model.constraints_for(ph.mode, tr.constraints)
            cf, clo, chi = model.path_function(cons) if cons else (None, None, None)
            contact = model.modes[ph.mode].contact
            domain = set(model.domain_of(ph.mode))
            held = {g: None if every_knot else _held_by_dynamics(model, g, ph.mode) for g in contact}
            entered = tr.model.transitions[(tr.phases[p - 1].mode, ph.mode)] if p > 0 else None
            for k in range(N + 1):
                xs = ca.SX.sym(f"x_{p}_{k}", nx)
                us = ca.SX.sym(f"u_{p}_{k}", nu)
                parts, lo, hi = [xs, us], [xlo, ulo], [xhi, uhi]
                if ph.free:
                    Ts = ca.SX.sym(f"T_{p}_{k}")
                    parts.append(Ts)
                    tlo, thi = ph.duration_bounds()
                    lo.append([tlo] if k == 0 else [-np.inf])
                    hi.append([thi] if k == 0 else [np.inf])
                    T = Ts
                else:
                    T = ca.SX(float(ph.duration))
                cs = ca.SX.sym(f"c_{p}_{k}", nc)
                parts.append(cs)
                lo.append(np.full(nc, -np.inf))
                hi.append(np.full(nc, np.inf))
                st = Stage(ca.vertcat(*parts), ca.SX(0, 1), np.concatenate(lo), np.concatenate(hi))
                t0 = cs[nc - 1] if needs_t else ca.SX(0)
                h = T / N
                # guards at the knot
                for gname in model.guards:
                    if gname not in domain and gname not in contact:
                        continue
                    phi = model.guard_function(gname)(xs)
                    if gname in contact:
                        d = held[gname]
                        if d is None:
                            st.rows.append((phi, 0.0, 0.0))
                        elif k == 0:
                            by_switch = (entered is not None and entered.guard == gname
                                         and _is_zero(ca.substitute(model.guards[gname], model.x,
                                                                    entered.jump) - model.guards[gname]))
                            if not by_switch:
                                st.rows.append((phi, 0.0, 0.0))
                            zeroed = entered is not None and _is_zero(ca.substitute(d, model.x, entered.jump))
                            if not zeroed:
                                st.rows.append((ca.substitute(d, model.x, xs), 0.0, 0.0))
                    else:
                        st.rows.append((phi, 0.0, np.inf))
                if cf is not None:
                    st.rows.append((cf(xs, us, t0 + T * k / N), clo, chi))
                if k < N:
                    pts = [ca.SX.sym(f"z_{p}_{k}_{j}", nx + nu) for j in range(1, s + 1)]
                    st.v = ca.vertcat(*pts)
                    # interior points keep the state and input bounds; the last is knot k+1's state
                    inf = np.full(nx + nu, np.inf)
                    st.lbv = np.concatenate([np.concatenate([xlo, ulo])] * (s - 1) + [-inf])
                    st.ubv = np.concatenate([np.concatenate([xhi, uhi])] * (s - 1) + [inf])
                    Xb = [xs] + [z[:nx] for z in pts]
                    Ub = [us] + [z[nx:] for z in pts]
                    Fb = [f(xj, uj) for xj, uj in zip(Xb, Ub)]
                    for dfc in scheme.defects(h, Xb, Fb):
                        st.rows.append((dfc, 0.0, 0.0))
                    if scheme.first_input_free and nu and k == 0:
                        st.rows.append((us - Ub[1], 0.0, 0.0))
                    st.F = ca.vertcat(pts[-1], T, cs) if ph.free else ca.vertcat(pts[-1], cs)
                    if L is not None:
                        Lb = [L(xj, uj, t0 + h * (k + tau))
                              for xj, uj, tau in zip(Xb, Ub, scheme.tau)]
                        st.cost = scheme.quadrature(h, Lb)
                elif p < P - 1:
                    nxt = tr.phases[p + 1]
                    a, b = ph.mode, nxt.mode
                    st.rows += _switch_rows(model, model.transitions[(a, b)], xs)
                    un = ca.SX.sym(f"u_{p + 1}_0", nu)
                    vparts = [un]
                    if nxt.free:
                        vparts.append(ca.SX.sym(f"T_{p + 1}"))
                    st.v = ca.vertcat(*vparts)
                    st.lbv, st.ubv = np.full(st.v.numel(), -np.inf), np.full(st.v.numel(), np.inf)
                    c_next = ca.vertcat(_rows(cs, 0, nc - 1), t0 + T) if needs_t else cs
                    st.F = ca.vertcat(model.jump_function(a, b)(xs), st.v, c_next)
                stages.append(st)
                self.index.append((p, k))
        # boundary conditions on the first and last stage states
        for i, name in enumerate(model.state_names):
            if name in tr.initial:
                lo, hi = tr.initial[name]
                stages[0].lbs[i] = max(stages[0].lbs[i], lo)
                stages[0].ubs[i] = min(stages[0].ubs[i], hi)
            if name in tr.final:
                lo, hi = tr.final[name]
                stages[-1].lbs[i] = max(stages[-1].lbs[i], lo)
                stages[-1].ubs[i] = min(stages[-1].ubs[i], hi)
        first, last = stages[0], stages[-1]
        nT0 = nx + nu + int(tr.phases[0].free)
        if needs_t:  # the first phase starts at t = 0
            first.lbs[nT0 + nc - 1] = first.ubs[nT0 + nc - 1] = 0.0
        # the carried first-knot states: c = x_0[tied] where the sequence starts
        x0c = _rows(first.s, nT0, nT0 + len(tied))
        if tied:
            first.rows.append((x0c - first.s[tied], 0.0, 0.0))
        xT = last.s[:nx]
        nTl = nx + nu + int(tr.phases[-1].free)
        cl = _rows(last.s, nTl, nTl + nc)
        x0c_last = _rows(cl, 0, len(tied))
        offsets_last = {n: cl[len(tied) + j] for j, n in enumerate(free_offsets)}
        closing = None
        if tr.periodic:
            off = np.array(list(tr.periodic.values()))
            last.rows.append((xT[tied] - x0c_last, off, off))
        if cycle is not None:
            for j, n in enumerate(free_offsets):  # a free offset's bounds, where it is carried from
                first.lbs[nT0 + len(tied) + j], first.ubs[nT0 + len(tied) + j] = cycle.offsets[n]
            if cycle.jump:
                closing = model.transitions[(last_mode, first_mode)]
                last.rows += _switch_rows(model, closing, xT)
            post = closing_map(model, cycle, first_mode, last_mode)(xT)
            values = {n: offsets_last[n] if n in offsets_last else ca.SX(float(cycle.offsets[n]))
                      for n in cycle.symbols}
            rows = [post[i] - x0c_last[j] - values[n] for j, (i, n) in enumerate(zip(tied, cycle.states))]
            if rows:
                last.rows.append((ca.vertcat(*rows), 0.0, 0.0))
        T_total = ca.SX(0)
        if needs_t:
            T_last = last.s[nx + nu] if tr.phases[-1].free else ca.SX(float(tr.phases[-1].duration))
            T_total = cl[nc - 1] + T_last
        if tr.terminal is not None:
            syms = cycle.offset_symbols() if cycle else []
            phi_T = ca.Function("Phi", [model.x, tr.T_symbol, *syms],
                                [model.in_mode(tr.terminal, last_mode)])
            last.cost = last.cost + phi_T(xT, T_total, *[values[n] for n in cycle.symbols] if cycle else [])
        if tr.time_weight:
            last.cost = last.cost + tr.time_weight * T_total
        if closing is None or closing.holds != "all":
            entry = entry_rows(model, first_mode, tr.initial, positions_only=closing is not None)
            if entry is not None:
                first.rows.insert(0, (entry(first.s[:nx]), 0.0, 0.0))
        self.nc = nc
        self.stages = stages
        self._assemble()

    def _assemble(self) -> None:
        w, lbw, ubw, g, lbg, ubg, eq = [], [], [], [], [], [], []
        nxs, nus, ngs = [], [], []
        fixed: set = set()
        stages = self.stages
        for k, st in enumerate(stages):
            w += [st.s, st.v]
            lbw += [st.lbs, st.lbv]
            ubw += [st.ubs, st.ubv]
            fixed_k = [st.s[i] for i in range(st.s.numel()) if st.lbs[i] == st.ubs[i]]
            fixed.update(str(e) for e in fixed_k)
            nxs.append(st.s.numel())
            nus.append(st.v.numel())
            if st.F is not None:
                r = stages[k + 1].s - st.F
                g.append(r)
                lbg.append(np.zeros(r.numel()))
                ubg.append(np.zeros(r.numel()))
                eq += [True] * r.numel()
            n = 0
            for expr, lo, hi in st.rows:
                expr = ca.vec(expr)
                if k == 0 and all(str(v) in fixed for v in ca.symvar(expr)):
                    continue  # a row on bound-fixed variables only
                m = expr.numel()
                lo = np.broadcast_to(np.asarray(lo, float), (m,))
                hi = np.broadcast_to(np.asarray(hi, float), (m,))
                g.append(expr)
                lbg.append(lo)
                ubg.append(hi)
                eq += list(lo == hi)
                n += m
            ngs.append(n)
        self.w = ca.vertcat(*w)
        self.f = ca.sum1(ca.vertcat(*[st.cost for st in stages]))
        self.g = ca.vertcat(*g)
        self.lbw, self.ubw = np.concatenate(lbw), np.concatenate(ubw)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.equality = [bool(e) for e in eq]
        self.nxs, self.nus, self.ngs = nxs, nus, ngs
        self.N = len(stages) - 1

    # -- mapping between hybridopt's vector and the stage vector -----------------------------------
    def from_hybrid(self, w_h: np.ndarray) -> np.ndarray:
        trajs = self.tr.unpack(w_h)
        s, out = self.stride, []
        carry = [trajs[0].X[self.tied, 0], [trajs.offsets[n] for n in self.free_offsets]]
        for p, k in self.index:
            t = trajs[p]
            ph = self.tr.phases[p]
            out += [t.X[:, k * s], t.U[:, k * s]]
            if ph.free:
                out.append([t.duration])
            out += carry + ([[t.t[0]]] if self.needs_t else [])
            if k < ph.knots:
                for j in range(1, s + 1):
                    out += [t.X[:, k * s + j], t.U[:, k * s + j]]
            elif p + 1 < len(trajs):
                out.append(trajs[p + 1].U[:, 0])
                if self.tr.phases[p + 1].free:
                    out.append([trajs[p + 1].duration])
        return np.concatenate([np.asarray(o, float).ravel() for o in out])

    def to_hybrid(self, w_s: np.ndarray) -> np.ndarray:
        tr, s, nx, nu = self.tr, self.stride, self.nx, self.nu
        w_s = np.asarray(w_s, float).ravel()
        X = {p: np.zeros((nx, ph.knots * s + 1)) for p, ph in enumerate(tr.phases)}
        U = {p: np.zeros((nu, ph.knots * s + 1)) for p, ph in enumerate(tr.phases)}
        T = {p: float(ph.duration_guess()) for p, ph in enumerate(tr.phases)}
        o = 0
        n0 = nx + nu + int(tr.phases[0].free) + len(self.tied)
        offsets = {n: float(w_s[n0 + j]) for j, n in enumerate(self.free_offsets)}
        for (p, k), st in zip(self.index, self.stages):
            ph = tr.phases[p]
            X[p][:, k * s] = w_s[o:o + nx]
            U[p][:, k * s] = w_s[o + nx:o + nx + nu]
            T[p] = float(w_s[o + nx + nu]) if ph.free else float(ph.duration)
            o += st.s.numel()
            if k < ph.knots:
                for j in range(1, s + 1):
                    if j < s:
                        X[p][:, k * s + j] = w_s[o:o + nx]
                        U[p][:, k * s + j] = w_s[o + nx:o + nx + nu]
                    o += nx + nu
            else:
                o += st.v.numel()
        w = np.zeros(tr.n_variables)  # tr.pack without its clipping into the bounds
        for p, lay in enumerate(tr.layouts):
            w[lay.x] = X[p].ravel(order="F")
            w[lay.u] = U[p].ravel(order="F")
            if lay.T is not None:
                w[lay.T] = T[p]
        for n, k in tr.offset_index.items():
            w[k] = offsets[n]
        return w

    def nlp(self) -> dict:
        return {"x": self.w, "f": self.f, "g": self.g}

    def fatrop_options(self) -> dict:
        return {"structure_detection": "manual", "nx": self.nxs, "nu": self.nus, "ng": self.ngs,
                "N": self.N, "equality": self.equality}


# -- the benchmark ------------------------------------------------------------------------------------
def violation(tr: HybridTranscription, w: np.ndarray) -> float:
    gf = ca.Function("g", [tr.w], [tr.g])
    g = np.asarray(gf(w)).ravel()
    v = np.maximum(tr.lbg - g, 0) + np.maximum(g - tr.ubg, 0)
    vb = np.maximum(tr.lbw - w, 0) + np.maximum(w - tr.ubw, 0)
    return float(max(v.max(initial=0), vb.max(initial=0)))


def objective(tr: HybridTranscription, w: np.ndarray) -> float:
    return float(ca.Function("f", [tr.w], [tr.f])(w))


def solve(name: str, nlp: dict, opts: dict, x0, lbx, ubx, lbg, ubg) -> dict:
    t0 = time.perf_counter()
    S = ca.nlpsol("s", name, nlp, opts)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        sol = S(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        err = None
    except RuntimeError as exc:
        sol, err = None, str(exc).strip().splitlines()[-1]
    wall = time.perf_counter() - t0
    st = S.stats()
    out = {"status": str(st.get("return_status", st.get("unified_return_status", "?"))),
           "success": bool(st.get("success", False)) and sol is not None,
           "iterations": int(st.get("iter_count", -1)), "solve_s": wall, "build_s": build}
    if err:
        out["error"] = err
    if sol is not None:
        out["w"] = np.asarray(sol["x"]).ravel()
        out["objective"] = float(sol["f"])
    return out


IPOPT = {"ipopt": {"sb": "yes", "print_level": 0, "max_iter": 3000}, "print_time": False}


def fatrop_opts(sn: StageNLP, extra: dict | None = None) -> dict:
    return {**sn.fatrop_options(), "print_time": False,
            "fatrop": {"print_level": 0, "max_iter": 3000, **(extra or {})}}


def bench(path: Path, knots: int | None, repeat: int, fatrop_extra: dict | None = None,
          stage_ipopt_repeat: int | None = None, every_knot: bool = False) -> dict:
    data = yaml.safe_load(path.read_text())
    data.pop("output", None)
    if knots is not None:
        data.setdefault("transcription", {})["knots"] = knots
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / path.name
        f.write_text(yaml.safe_dump(data))
        problem = hybridopt.load(f, out=str(Path(tmp) / "out"))
        tr = problem.transcribe()
        w0 = initial_point(problem, tr)
    user = dict(problem.solver or {})
    row = {"config": str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path),
           "knots": knots or tr.phases[0].knots, "phases": len(tr.phases), "n_hybrid": tr.n_variables,
           "m_hybrid": tr.n_constraints}
    try:
        sn = StageNLP(tr, every_knot)
    except NotStageWise as exc:
        row["not_stage_wise"] = str(exc)
        return row
    ws0 = sn.from_hybrid(w0)
    assert np.allclose(sn.to_hybrid(ws0), w0), "stage mapping is not the inverse"
    row.update(n_stage=int(sn.w.numel()), m_stage=int(sn.g.numel()), stages=sn.N + 1)
    runs = {
        "ipopt/hybrid": lambda: solve("ipopt", tr.nlp().as_dict(),
                                      {**IPOPT, "ipopt": {**IPOPT["ipopt"], **user}},
                                      w0, tr.lbw, tr.ubw, tr.lbg, tr.ubg),
        "ipopt/stage": lambda: solve("ipopt", sn.nlp(), {**IPOPT, "ipopt": {**IPOPT["ipopt"], **user}},
                                     ws0, sn.lbw, sn.ubw, sn.lbg, sn.ubg),
        "fatrop/stage": lambda: solve("fatrop", sn.nlp(), fatrop_opts(sn, fatrop_extra),
                                      ws0, sn.lbw, sn.ubw, sn.lbg, sn.ubg),
    }
    # paired runs: the solvers take turns, so a change of the machine's load hits all of them
    done: dict[str, list] = {key: [] for key in runs}
    for i in range(repeat):
        for key, fn in runs.items():
            if key == "ipopt/stage" and stage_ipopt_repeat is not None and i >= stage_ipopt_repeat:
                continue
            done[key].append(fn())
    row["load_average"] = os.getloadavg()
    for key, results in done.items():
        r = results[0]
        entry = {k: r[k] for k in ("status", "success", "iterations", "build_s") if k in r}
        entry["solve_s"] = statistics.median(x["solve_s"] for x in results)
        entry["solve_s_all"] = [round(x["solve_s"], 4) for x in results]
        entry["build_plus_solve_s"] = entry["build_s"] + entry["solve_s"]
        if "error" in r:
            entry["error"] = r["error"]
        if "w" in r:
            wh = r["w"] if key == "ipopt/hybrid" else sn.to_hybrid(r["w"])
            entry["objective"] = r["objective"]
            entry["hybrid_objective"] = objective(tr, wh)
            entry["hybrid_violation"] = violation(tr, wh)
        row[key] = entry
    return row


def table(rows: list[dict]) -> list[str]:
    """Return markdown rows: config, knots, stages, then per solver status, iterations, build s,
    median solve s and the objective of its answer in hybridopt's NLP (and that NLP's violation)."""
    out = ["| config | knots | stages | solver | status | iterations | build s | solve s (runs) "
           "| objective in hybridopt's NLP | violation |", "|" + "---|" * 10]
    for r in rows:
        if "not_stage_wise" in r:
            out.append(f"| {r['config']} | {r['knots']} | – | – | not in stage form: {r['not_stage_wise']} "
                       "| | | | | |")
            continue
        for key in ("ipopt/hybrid", "ipopt/stage", "fatrop/stage"):
            e = r[key]
            runs = ", ".join(f"{x:.3g}" for x in e["solve_s_all"])
            obj = f"{e['hybrid_objective']:.13g}" if "hybrid_objective" in e else e.get("error", "–")
            viol = f"{e['hybrid_violation']:.1e}" if "hybrid_violation" in e else "–"
            out.append(f"| {r['config']} | {r['knots']} | {r['stages']} | {key} | {e['status']} "
                       f"| {e['iterations']} | {e['build_s']:.2f} | {e['solve_s']:.3g} ({runs}) "
                       f"| {obj} | {viol} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", default="configs/hopper.yaml")
    ap.add_argument("--knots", default="20,80,160", help="knots a phase; 'file' keeps the file's")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fatrop", default="", help="extra fatrop options, JSON")
    ap.add_argument("--stage-ipopt-repeat", type=int, help="repeats of Ipopt on the stage NLP")
    ap.add_argument("--every-knot", action="store_true",
                    help="hold contact guards at every knot (hybridopt's redundant rows)")
    ap.add_argument("--json")
    ap.add_argument("--table", help="print the markdown table of an earlier --json file and stop")
    a = ap.parse_args()
    if a.table:
        print("\n".join(table(json.loads(Path(a.table).read_text()))))
        return
    extra = json.loads(a.fatrop) if a.fatrop else None
    rows = []
    print(f"load average at start: {os.getloadavg()}")
    for c in a.configs.split(","):
        for k in a.knots.split(","):
            row = bench(ROOT / c, None if k == "file" else int(k), a.repeat, extra, a.stage_ipopt_repeat,
                        a.every_knot)
            rows.append(row)
            print(json.dumps(row, default=float))
    print(f"load average at end: {os.getloadavg()}")
    print("\n".join(table(rows)))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
