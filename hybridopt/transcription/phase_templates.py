"""The NLP's derivatives assembled from one template per kind of phase, for Ipopt.

CasADi differentiates an SX NLP as one expression graph: the gradient, the constraint Jacobian
and the Hessian of the Lagrangian cost time in proportion to the whole graph, although phases
that run the same mode over the same grid are the same function of their own variables. Here the
phase rows g_p(z_p) and running cost c_p(z_p), z_p = w[a_p:b_p], are differentiated once per
kind of phase (the transcription's :class:`~hybridopt.transcription.rows.PhaseBlock` key), and
the rest (switches, boundary and periodic rows, terminal cost: g_r(w), c_r(w)) as its own small
graph:

    ∇f = [∇c_1; …; ∇c_P; 0] + ∇c_r,        ∂g/∂w = [blkdiag(∂g_1/∂z_1, …, ∂g_P/∂z_P), 0; ∂g_r/∂w],
    ∇²L = blkdiag(∇²(σ c_p + λ_pᵀ g_p)) + ∇²(σ c_r + λ_rᵀ g_r)        (upper triangles).

Ipopt gets these as ``grad_f``, ``jac_g`` and ``hess_lag`` and an MX NLP that calls the same
templates, so per iteration it evaluates the same SX instructions as before (the templates are
SX Functions); only the differentiation and the Functions' construction are shared.

A phase whose rows or cost depend on its start time t0 = Σ_{q<p} T_q (a time-dependent cost
or constraint) has a template in y = [z_p; t0], and its derivatives reach the earlier phases'
free durations through the chain rule: with y = S_p w (+ the fixed durations),

    ∂g_p/∂w = (∂g_p/∂y) S_p,    ∇²L_p(w) = S_pᵀ ∇²L_p(y) S_p    (t0 is linear in w).

An NLP in which no two phases are alike keeps CasADi's own derivatives (nothing to share).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import casadi as ca

from hybridopt.transcription.point_derivatives import heavy, point_template
from hybridopt.transcription.rows import Rows


@dataclass
class SolverForm:
    """An NLP as Ipopt is given it: MX variables, cost and constraints, and its derivatives."""

    x: ca.MX
    f: ca.MX
    g: ca.MX
    #: nlpsol options: ``grad_f``, ``jac_g``, ``hess_lag``
    functions: dict[str, ca.Function]


@dataclass
class _Template:
    """A kind of phase's Functions of y = z (its variables) or, ``timed``, y = [z; t0]."""

    timed: bool  # its rows or cost depend on the phase's start time t0
    value: ca.Function  # y -> (c, g)
    gradient: ca.Function  # y -> (c, ∇c)
    jacobian: ca.Function  # y -> (g, ∂g/∂y)
    hessian: ca.Function  # y, σ, λ -> ∇²(σ c + λᵀ g): its upper triangle, whole when timed


def _template(tr: Any, p: int) -> _Template:
    """Return phase ``p``'s template (through its points where its dynamics are expensive)."""
    if heavy(tr, p):
        fns = point_template(tr, p)
        if fns is not None:
            return _Template(False, *fns)
    block = tr.phase_blocks[p]
    z = ca.SX.sym("z", block.stop - block.start)
    t0 = ca.SX.sym("t0")
    rows = Rows()  # the bounds and indices are the transcription's already; the rows are wanted
    X, U, T = tr._phase_symbols(p, z)
    c = tr._phase_rows(p, rows.add, X, U, T, t0)
    g = rows.g()
    if ca.depends_on(ca.vertcat(c, g), t0):
        # t0 = Σ_{q<p} T_q ties the rows to earlier phases' durations; the Hessian is mapped to
        # them whole (its t0 row lands left of the phase's own columns)
        return _Template(True, *_functions("phase", ca.vertcat(z, t0), c, g, upper=False))
    return _Template(False, *_functions("phase", z, c, g))


def _functions(name: str, y: ca.SX, c: ca.SX, g: ca.SX, *extra: ca.SX,
               upper: bool = True) -> list[ca.Function]:
    """Return the value, gradient, Jacobian and Hessian (``upper``: its upper triangle)
    Functions of cost ``c`` and rows ``g`` in ``y`` (``extra``: further inputs of the value and
    gradient, not differentiated)."""
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", g.numel())
    hess = ca.hessian(sigma * c + ca.dot(lam, g), y)[0]
    return [ca.Function(f"{name}_f", [y, *extra], [c, g]),
            ca.Function(f"{name}_df", [y, *extra], [c, ca.gradient(c, y)]),
            ca.Function(f"{name}_dg", [y], [g, ca.jacobian(g, y)]),
            ca.Function(f"{name}_h", [y, sigma, lam], [ca.triu(hess) if upper else hess])]


def _start_time(tr: Any, x: ca.MX, p: int) -> ca.MX:
    """Return phase ``p``'s start time t0 = Σ_{q<p} T_q, added up as the transcription does."""
    t0 = ca.MX(0)
    for q in range(p):
        T = tr.layouts[q].T
        t0 = t0 + (x[T] if T is not None else float(tr.phases[q].duration))
    return t0


def _embedding(tr: Any, p: int) -> ca.DM:
    """Return S_p, y_p = S_p w + (fixed durations), for a timed phase ``p``: its variables, then
    the free durations of the phases before it."""
    b = tr.phase_blocks[p]
    n = b.stop - b.start
    rows, cols = list(range(n)), list(range(b.start, b.stop))
    for q in range(p):
        if tr.layouts[q].T is not None:
            rows.append(n)
            cols.append(tr.layouts[q].T)
    return ca.DM(ca.Sparsity.triplet(n + 1, tr.n_variables, rows, cols), 1.0)


def solver_form(tr: Any) -> SolverForm | None:
    """Return ``tr``'s NLP with derivatives assembled from phase templates, or None when that
    shares nothing or does not apply (see the module's docstring)."""
    if os.environ.get("HYBRIDOPT_TEMPLATES", "1") == "0":  # benchmarks: CasADi's own, to compare
        return None
    blocks = tr.phase_blocks
    keys = [b.key for b in blocks]
    if len(set(keys)) == len(keys) and not any(heavy(tr, p) for p in range(len(blocks))):
        return None  # nothing shared, nothing differentiated at the points
    nw, ng = tr.n_variables, tr.n_constraints
    end, R = blocks[-1].stop, blocks[-1].end
    tiled = all(a.stop == b.start and a.end == b.first for a, b in zip(blocks, blocks[1:]))
    if not tiled or blocks[0].start != 0 or blocks[0].first != 0:
        return None  # the assembly below takes the phases' variables and rows to come first
    templates: dict[tuple, _Template] = {}
    for p, key in enumerate(keys):
        if key not in templates:
            templates[key] = _template(tr, p)
    s = ca.SX.sym("s")  # the sum of the phases' costs, to which the rest's terms are added
    f_tail = s
    for term in tr.cost_tail:
        f_tail = f_tail + term
    rest = _Template(False, *_functions("rest", tr.w, f_tail, tr.g[R:], s))

    x, p = ca.MX.sym("x", nw), ca.MX.sym("p", 0)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    timed = any(t.timed for t in templates.values())
    costs, gs, costs_d, grads, gs_d, jacs, hessians = [], [], [], [], [], [], []
    spread = ca.MX(nw, nw)  # the timed phases' Hessians, mapped to w whole
    for i, b in enumerate(blocks):
        t = templates[b.key]
        lam = lam_g[b.first:b.end]
        y = ca.vertcat(x[b.start:b.stop], _start_time(tr, x, i)) if t.timed else x[b.start:b.stop]
        c, g = t.value(y)
        costs.append(c)
        gs.append(g)
        c, dc = t.gradient(y)
        costs_d.append(c)
        g1, dg = t.jacobian(y)
        gs_d.append(g1)
        h = t.hessian(y, lam_f, lam)
        if t.timed:  # its rows reach the earlier durations: placed over all of w
            S = _embedding(tr, i)
            grads.append(ca.mtimes(S.T, dc))
            jacs.append(ca.mtimes(dg, S))
            spread = spread + ca.mtimes(S.T, ca.mtimes(h, S))
            hessians.append(ca.MX(b.stop - b.start, b.stop - b.start))
            continue
        if timed:  # beside a timed phase's, this one's placed over all of w too
            n = dg.size1()
            dc = ca.vertcat(ca.MX(b.start, 1), dc, ca.MX(nw - b.stop, 1))
            dg = ca.horzcat(ca.MX(n, b.start), dg, ca.MX(n, nw - b.stop))
        grads.append(dc)
        jacs.append(dg)
        hessians.append(h)
    f, g_r = rest.value(x, _sum(costs))
    f1, dc_r = rest.gradient(x, _sum(costs_d))
    g_r1, dg_r = rest.jacobian(x)
    pad = nw - end
    g = ca.vertcat(*gs, g_r)
    hess = ca.diagcat(*hessians, ca.MX(pad, pad)) + rest.hessian(x, lam_f, lam_g[R:])
    if timed:
        grad = _sum(grads) + dc_r
        jac = ca.vertcat(*jacs, dg_r)
        hess = hess + ca.triu(spread)
    else:
        grad = ca.vertcat(*grads, ca.MX(pad, 1)) + dc_r
        jac = ca.vertcat(ca.diagcat(*jacs, ca.MX(0, pad)), dg_r)
    functions = {
        "grad_f": ca.Function("grad_f", [x, p], [f1, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("jac_g", [x, p], [ca.vertcat(*gs_d, g_r1), jac], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("hess_lag", [x, p, lam_f, lam_g], [hess],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }
    return SolverForm(x, f, g, functions)


def _sum(terms: list[ca.MX]) -> ca.MX:
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out
